"""The model's kernels as closed-form CasADi SX graphs, each formulation chosen by cost.

Formulations (docs/design.md lists the measured costs):
- M0 by the composite-rigid-body recursion (derive/crba.py), not as the Jacobian of an
  inverse-dynamics pass.
- G0, C0 qd and the RNEA by the recursive Newton-Euler algorithm in joint frames
  (derive/rnea.py), the model's bodies folded in as constants.
- f = M0^-1 (-(C0 qd + G0)) by an unrolled LDL^T solve (derive/ldlt.py), never by an explicit
  inverse.
- df/dt = -M0^-1 [d/dt RNEA(q, qd, a)] at a = f held fixed: one forward-mode pass along
  (qd, qdd) that reuses the LDL^T factors. Expanding gives
  M0 df/dt = -(d/dt)(C0 qd + G0) - (dM0/dt) f, the formula of docs/design.md.
- C0, the Christoffel matrix, from one Jacobian of the RNEA: C0 qd = sum_jk c_ijk qd_j qd_k with
  Christoffel symbols c_ijk symmetric in j and k, so d(C0 qd)/d(qd) = 2 C0 exactly (2,220 flops
  for ETS-MARSE, against 2,711 for 1/2 (dM0/dt + J - J^T) with J = d(M0 qd)/dq), and
  dM0/dt = C0 + C0^T holds by construction.

Every expression is built over c = cos(q) and s = sin(q) as symbols of their own, and derivatives
with respect to q go through them (dc = -s dq, ds = c dq). Differentiating sin(q) directly would
create a fresh cos(q) node per use (SX does not share them), and C compilers may not merge libm
calls (errno): the kernels would call sin/cos four times as often. c and s are replaced by
cos(q), sin(q) once, when a Function is made.
"""

from __future__ import annotations

import casadi as ca

from .crba import crba
from .kernels import KERNELS
from .kinematics import JointVars, build_chain, forward_kinematics, tool_jacobian
from .ldlt import LDLT
from .rnea import known_bodies, newton_euler
from .robot import RobotModel

# The kernels and how each is made: derive/kernels.py.


class Dynamics:
    """Symbolic dynamics of one model; `functions()` gives a casadi.Function per quantity."""

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.chain = build_chain(model)
        n = model.n
        self.q = ca.SX.sym("q", n)
        self.qd = ca.SX.sym("qd", n)
        self.qdd = ca.SX.sym("qdd", n)
        self.c = ca.SX.sym("c", n)  # cos(q)
        self.s = ca.SX.sym("s", n)  # sin(q)
        self.vars = JointVars(self.c, self.s, self.q)
        self._bodies = known_bodies(self.chain)
        self._cache: dict[str, ca.SX] = {}

    @property
    def symbols(self) -> dict[str, ca.SX]:
        return {"q": self.q, "qd": self.qd, "qdd": self.qdd}

    def _rnea(self, qd: ca.SX, qdd: ca.SX, gravity: bool = True) -> ca.SX:
        """tau = M0 qdd + C0 qd + G0, armature included (G0 and C0 qd at zeros)."""
        return newton_euler(self.chain, self.vars, qd, qdd, self._bodies,
                            list(self.chain.armature), gravity)

    def d_dt(self, expr: ca.SX, along_qdd: bool = False) -> ca.SX:
        """Time derivative along q' = qd (and qd' = qdd if along_qdd), through c and s (q itself
        appears only for prismatic joints)."""
        x = [self.c, self.s, self.q] + ([self.qd] if along_qdd else [])
        dx = [-self.s * self.qd, self.c * self.qd, self.qd] + ([self.qdd] if along_qdd else [])
        return ca.jtimes(expr, ca.vertcat(*x), ca.vertcat(*dx))

    def _free_accel(self, M: ca.SX) -> tuple[LDLT, ca.SX]:
        zero = ca.SX.zeros(self.model.n)
        factors = LDLT.factor(M)
        return factors, factors.solve(-self._rnea(self.qd, zero))

    def _dfdt(self, factors: LDLT, f: ca.SX) -> ca.SX:
        # Directional derivative of RNEA(q, qd, a) along (qd, qdd) with a a free symbol, then a = f.
        a = ca.SX.sym("a", self.model.n)
        drnea = ca.substitute(self.d_dt(self._rnea(self.qd, a), along_qdd=True), a, f)
        return factors.solve(-drnea)

    def expr(self, name: str) -> ca.SX:
        """The kernel's expression in (c, s, q, qd, qdd), as its registry entry builds it."""
        if name not in self._cache:
            self._cache[name] = KERNELS[name].build(self)
        return self._cache[name]

    # What the registry's entries build from (derive/kernels.py: one `build` per kernel).
    def inertia(self) -> ca.SX:
        return crba(self.chain, self.vars)

    def gravity(self) -> ca.SX:
        zero = ca.SX.zeros(self.model.n)
        return self._rnea(zero, zero)

    def coriolis_torque(self) -> ca.SX:
        return self._rnea(self.qd, ca.SX.zeros(self.model.n), gravity=False)

    def coriolis(self) -> ca.SX:
        """C0 = 1/2 d(C0 qd)/d(qd): Christoffel-consistent."""
        return 0.5 * ca.jacobian(self.expr("C0qd"), self.qd)

    def free_acceleration(self) -> ca.SX:
        return self._free_accel(self.expr("M0"))[1]

    def free_acceleration_rate(self) -> ca.SX:
        factors, f = self._free_accel(self.expr("M0"))
        return self._dfdt(factors, f)

    def poses(self) -> ca.SX:
        return ca.vertcat(*[ca.reshape(T, 16, 1)
                            for T in forward_kinematics(self.chain, self.vars)])

    def tool_jacobian(self) -> ca.SX:
        n = self.model.n
        names = self.model.frame_names
        index = names.index(self.model.tool_frame)
        pose = forward_kinematics(self.chain, self.vars)[index]
        parent = index if index < n else self.model.frames[index - n].parent
        return ca.reshape(tool_jacobian(self.chain, self.vars, pose, parent), 6 * n, 1)

    def controller_dynamics(self) -> ca.SX:
        """M0, then df/dt from the same factors of it."""
        n = self.model.n
        M = self.expr("M0")
        factors, f = self._free_accel(M)
        return ca.vertcat(ca.reshape(M, n * n, 1), self._dfdt(factors, f))

    def function(self, name: str) -> ca.Function:
        inputs = KERNELS[name].inputs
        syms = self.symbols
        expr = ca.substitute(self.expr(name), ca.vertcat(self.c, self.s),
                             ca.vertcat(ca.cos(self.q), ca.sin(self.q)))
        return ca.Function(name, [syms[s] for s in inputs], [ca.densify(expr)],
                           list(inputs), ["out"])

    def functions(self) -> dict[str, ca.Function]:
        return {name: self.function(name) for name in KERNELS}

    def column_function(self, name: str) -> ca.Function:
        """Column e of a matrix of column form (derive/kernels.py) as a Function of (c, s,
        <inputs>, e): with e the j-th unit vector it is column j. C0 e = 1/2 d(C0 qd)/d(qd) e
        is one forward-mode pass of the RNEA (O(n) operations, against O(n^2) for the whole
        matrix), so a kernel that loops over the columns grows with n like the recursion rather
        than like the expanded matrix.
        cos(q) and sin(q) stay inputs, computed once by the caller for every column."""
        e = ca.SX.sym("e", self.model.n)
        column = 0.5 * ca.jtimes(self.expr("C0qd"), self.qd, e)
        if name == "dC0dt":
            column = self.d_dt(column, along_qdd=True)
        elif name != "C0":
            raise KeyError(name)
        inputs = ("c", "s", *KERNELS[name].inputs, "e")
        syms = {**self.symbols, "c": self.c, "s": self.s, "e": e}
        return ca.Function(f"{name}_column", [syms[a] for a in inputs], [ca.densify(column)],
                           list(inputs), ["out"])
