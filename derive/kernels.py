"""The kernel registry: every quantity the project derives, one C kernel each, described once.

A `KernelSpec` says what a kernel takes, what it returns and how its C is made. The derivation
(derive/dynamics.py) builds the expressions of the `expression` and `column` kernels, the C back
end composes the `composed` ones from the kernels they call (codegen/c/compose.py), the layout
file records inputs and sizes (codegen/c/layout.py), the bindings load what a folder holds, and
verify/checks.py holds one Pinocchio reference per name (a test fails on a kernel without one).
Order matters: it is the order of the generated files, the header and the layout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

FORMS = ("expression", "column", "composed")
SHAPES = ("matrix", "vector", "poses", "jacobian", "matrix_vector")


@dataclass(frozen=True)
class KernelSpec:
    name: str
    inputs: tuple[str, ...]  # of q, qd, qdd
    doc: str  # the generated header's one line
    shape: str  # SHAPES: n x n, n, 4 x 4 per frame, 6 x n, n x n then n
    # its expression in (c, s, q, qd, qdd), from a derive.dynamics.Dynamics (typed Any: the
    # registry is what Dynamics reads, so it may not import it back)
    build: Callable[[Any], Any]
    form: str = "expression"  # FORMS: printed straight-line, a loop over one column's kernel,
    # or composed from `calls`
    calls: tuple[str, ...] = ()  # a composed kernel's callees, in the order it takes them
    note: str = ""  # how a composed kernel is made, for the header

    def size(self, n: int, frames: int) -> int:
        """The output's length for n joints and `frames` poses."""
        return {"matrix": n * n, "vector": n, "poses": 16 * frames, "jacobian": 6 * n,
                "matrix_vector": n * n + n}[self.shape]


_SPECS = (
    KernelSpec("M0", ("q",), "joint-space inertia M0(q), n x n, armature on the diagonal",
               "matrix", lambda d: d.inertia()),
    KernelSpec("C0", ("q", "qd"), "Coriolis/centrifugal matrix C0(q, qd), Christoffel-consistent",
               "matrix", lambda d: d.coriolis(), form="column"),
    KernelSpec("G0", ("q",), "gravity torque G0(q)", "vector", lambda d: d.gravity()),
    KernelSpec("C0qd", ("q", "qd"), "Coriolis/centrifugal torque C0(q, qd) qd", "vector",
               lambda d: d.coriolis_torque()),
    KernelSpec("dM0dt", ("q", "qd"), "dM0/dt = C0 + C0^T", "matrix",
               lambda d: d.d_dt(d.expr("M0")), form="composed", calls=("C0",),
               note="C0 + C0^T"),
    KernelSpec("dC0dt", ("q", "qd", "qdd"), "dC0/dt along (qd, qdd)", "matrix",
               lambda d: d.d_dt(d.expr("C0"), along_qdd=True), form="column"),
    KernelSpec("dG0dt", ("q", "qd"), "dG0/dt along qd", "vector",
               lambda d: d.d_dt(d.expr("G0"))),
    KernelSpec("f", ("q", "qd"), "free acceleration f = M0^-1 (-C0 qd - G0)", "vector",
               lambda d: d.free_acceleration(), form="composed", calls=("M0", "C0qd", "G0"),
               note="M0, C0qd, G0 and an LDL^T solve"),
    # df/dt needs M0's factors anyway, so it is a view of the fused controller kernel (M0, then
    # df/dt) rather than a second copy of the same code.
    KernelSpec("dfdt", ("q", "qd", "qdd"), "df/dt along (qd, qdd)", "vector",
               lambda d: d.free_acceleration_rate(), form="composed", calls=("ctrl_dyn",),
               note="a view of ctrl_dyn"),
    KernelSpec("fk", ("q",), "base-frame poses of the link frames, then of the extra frames: "
                             "column-major 4x4 blocks", "poses", lambda d: d.poses()),
    KernelSpec("J_tool", ("q",), "6 x n Jacobian of the tool frame: linear then angular "
                                 "velocity, base axes, at the frame's origin", "jacobian",
               lambda d: d.tool_jacobian()),
    KernelSpec("ctrl_dyn", ("q", "qd", "qdd"), "M0 (n x n) then df/dt (n) in one pass, for the "
                                               "controller", "matrix_vector",
               lambda d: d.controller_dynamics()),
)
KERNELS: dict[str, KernelSpec] = {k.name: k for k in _SPECS}


def of_form(form: str) -> tuple[str, ...]:
    """The kernels made one way, in registry order."""
    return tuple(k.name for k in _SPECS if k.form == form)
