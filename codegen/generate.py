"""Emit `generated/<robot>/` from a model: which kernels a profile or a list stands for (with
what the controller and each composed kernel call), rendered by the back end (codegen/c/).

Deterministic by construction: no timestamps, no absolute paths, sorted iteration, and every
number printed by `numbers.py` from exact or plain IEEE arithmetic (never BLAS/LAPACK/libm).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from smcgen.derive.errors import ModelError
from smcgen.derive.kernels import KERNELS
from smcgen.derive.robot import RobotModel
from smcgen.laws import Law, LawError, law_set

from .c.backend import CBackend
from .generated import Generated
from .numbers import UnprintableNumber

BACKEND = CBackend()  # the one back end: C99 with a C++ (Eigen) header

# Kernel profiles (`smcgen generate --kernels`). The controller calls G0 (at init), the fused
# ctrl_dyn (M0 then df/dt) every step when a rate law is in the set, and what its laws call;
# everything else is for analysis, verification and other tools.
PROFILES = ("controller", "all")


def controller_kernels(model: RobotModel) -> tuple[str, ...]:
    """What the controller of `model`'s law set calls, in registry order (none without one)."""
    if model.controller is None:
        return ()
    laws = law_set(model.controller.laws)
    check_law_kernels(laws)
    wanted = {"G0"} | {k for law in laws for k in law.kernels}
    if any(law.kind == "rate" for law in laws):
        wanted.add("ctrl_dyn")
    return tuple(k for k in KERNELS if k in wanted)


def check_law_kernels(laws: Sequence[Law]) -> None:
    """Each kernel a law declares it calls is one smcgen generates (derive/kernels.py): an
    unknown name would otherwise be dropped and the law's C fail to link."""
    for law in laws:
        unknown = [k for k in law.kernels if k not in KERNELS]
        if unknown:
            raise LawError(f"{law.folder}: kernels: {unknown[0]!r} is not a kernel ("
                           f"{', '.join(KERNELS)})")


def _profile(model: RobotModel, name: str) -> tuple[str, ...]:
    return tuple(KERNELS) if name == "all" else controller_kernels(model)


def select_kernels(model: RobotModel, kernels: str | Sequence[str] = "all") -> tuple[str, ...]:
    """The kernels a profile name or a list of kernel names stands for, in registry order,
    with what the controller needs (when the model has one) and what a view reads."""
    if kernels == "controller" and model.controller is None:
        raise ModelError(model.path, "controller", "--kernels controller: the model has no "
                         "[controller] section (a dynamics-only model)")
    if isinstance(kernels, str):
        names = (_profile(model, kernels) if kernels in PROFILES
                 else tuple(k.strip() for k in kernels.split(",") if k.strip()))
    else:
        names = tuple(kernels)
    unknown = [k for k in names if k not in KERNELS]
    if unknown or not names:
        raise ModelError("--kernels", "(option)", f"unknown kernel {', '.join(unknown) or '(none)'}"
                         f": give controller, all, or a comma-separated list of "
                         f"{', '.join(KERNELS)}")
    wanted: set[str] = set()
    todo = [*names, *controller_kernels(model)]
    while todo:  # what a kernel calls, and what that calls
        k = todo.pop()
        if k not in wanted:
            wanted.add(k)
            todo.extend(KERNELS[k].calls)
    return tuple(k for k in KERNELS if k in wanted)


def generate(model: RobotModel, progress: Callable[[str], None] | None = None,
             kernels: str | Sequence[str] = "all") -> Generated:
    """The files of generated/<robot>/ for a kernel profile (`select_kernels`), in memory. A
    constant the float build cannot hold is a `ModelError` of the model file."""
    selected = select_kernels(model, kernels)
    c = model.controller
    profile = next((p for p in PROFILES if (p == "all" or c is not None)
                    and select_kernels(model, p) == selected), ",".join(selected))
    try:
        return BACKEND.render(model, selected, profile, progress)
    except UnprintableNumber as exc:
        raise ModelError(model.path, "(generated code)", str(exc)) from None
