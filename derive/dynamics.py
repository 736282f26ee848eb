"""Closed-form rigid-body dynamics as CasADi SX graphs, chosen by cost.

Formulations (docs/design.md lists the measured costs):
- M0 by the composite-rigid-body recursion (CRBA), not as the Jacobian of an inverse-dynamics pass.
- G0, C0 qd and the RNEA by the recursive Newton-Euler algorithm in joint frames.
- f = M0^-1 (-(C0 qd + G0)) by an unrolled LDL^T solve, never by an explicit inverse.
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

from dataclasses import dataclass

import casadi as ca

from .kernels import KERNELS
from .kinematics import (
    Chain,
    JointVars,
    build_chain,
    forward_kinematics,
    joint_offsets,
    joint_rotations,
    tool_jacobian,
)
from .robot import RobotModel

_Z = ca.DM([0.0, 0.0, 1.0])


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def _skew(v: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]),
                      ca.horzcat(-v[1], v[0], 0))


def rnea(chain: Chain, v: JointVars, qd: ca.SX, qdd: ca.SX, gravity: bool = True) -> ca.SX:
    """Joint efforts tau = M0 qdd + C0 qd + G0 (armature included), Newton-Euler in joint frames:
    a torque about z for a revolute joint, a force along z for a prismatic one."""
    n = qd.numel()
    Rs = joint_rotations(chain, v)
    ps = joint_offsets(chain, v)
    w = ca.SX.zeros(3)
    wd = ca.SX.zeros(3)
    # The base accelerates upwards at -g: gravity acts on every body without a separate term.
    a = -ca.DM(chain.gravity) if gravity else ca.SX.zeros(3)
    forces, moments = [], []
    for i in range(n):
        Et = Rs[i].T
        p = ps[i]
        a = ca.mtimes(Et, a + _cross(wd, p) + _cross(w, _cross(w, p)))
        w_in = ca.mtimes(Et, w)
        if chain.prismatic[i]:  # Coriolis 2 w x (qd z) and the sliding acceleration
            a = a + 2 * _cross(w_in, qd[i] * _Z) + qdd[i] * _Z
            w = w_in
            wd = ca.mtimes(Et, wd)
        else:
            w = w_in + qd[i] * _Z
            wd = ca.mtimes(Et, wd) + qdd[i] * _Z + _cross(w_in, qd[i] * _Z)
        c = ca.DM(chain.com[i])
        Ic = ca.DM(chain.inertia[i])
        ac = a + _cross(wd, c) + _cross(w, _cross(w, c))
        F = chain.mass[i] * ac
        forces.append(F)
        moments.append(ca.mtimes(Ic, wd) + _cross(w, ca.mtimes(Ic, w)) + _cross(c, F))
    tau = [None] * n
    f = ca.SX.zeros(3)
    m = ca.SX.zeros(3)
    for i in reversed(range(n)):
        if i + 1 < n:
            Rc = Rs[i + 1]
            pc = ps[i + 1]
            f_c = ca.mtimes(Rc, f)
            m = moments[i] + ca.mtimes(Rc, m) + _cross(pc, f_c)
            f = forces[i] + f_c
        else:
            f, m = forces[i], moments[i]
        tau[i] = (f[2] if chain.prismatic[i] else m[2]) + chain.armature[i] * qdd[i]
    return ca.vertcat(*tau)


def crba(chain: Chain, v: JointVars) -> ca.SX:
    """Joint-space inertia M0(q) by composite bodies (mass, first moment, inertia about origin)."""
    n = v.c.numel()
    # Rotational inertia about the joint-frame origin (parallel axes, exact in the chain).
    return composite_inertia(chain, v, [ca.SX(chain.mass[i]) for i in range(n)],
                             [ca.SX(ca.DM(chain.first_moment[i])) for i in range(n)],
                             [ca.SX(ca.DM(chain.inertia_origin[i])) for i in range(n)],
                             list(chain.armature))


def composite_inertia(chain: Chain, v: JointVars, mass: list, h: list, inertia: list,
                      armature: list) -> ca.SX:
    """The composite-body recursion for M(q) from each body's mass, first moment m c and
    inertia about its joint-frame origin, in joint-frame axes (constants for the model's
    kernels, symbols for the simulator's plant, derive/plant.py); armature on the diagonal."""
    n = v.c.numel()
    Rs = joint_rotations(chain, v)
    ps = joint_offsets(chain, v)
    mass, h, inertia = list(mass), list(h), list(inertia)
    for j in reversed(range(1, n)):
        R = Rs[j]
        p = ps[j]
        hr = ca.mtimes(R, h[j])
        Sp, Sh = _skew(p), _skew(hr)
        inertia[j - 1] = (inertia[j - 1] + ca.mtimes([R, inertia[j], R.T])
                          - mass[j] * ca.mtimes(Sp, Sp) - ca.mtimes(Sp, Sh) - ca.mtimes(Sh, Sp))
        h[j - 1] = h[j - 1] + mass[j] * p + hr
        mass[j - 1] = mass[j - 1] + mass[j]
    M = ca.SX.zeros(n, n)
    # Column i: the spatial force composite body i needs for a unit acceleration of joint i
    # (a unit rotation about z, or a unit translation along z), carried down the chain.
    for i in range(n):
        if chain.prismatic[i]:
            force = mass[i] * _Z
            moment = _cross(h[i], _Z)
        else:
            moment = ca.mtimes(inertia[i], _Z)
            force = _cross(_Z, h[i])
        M[i, i] = (force if chain.prismatic[i] else moment)[2] + armature[i]
        for j in reversed(range(i)):
            R = Rs[j + 1]
            p = ps[j + 1]
            force = ca.mtimes(R, force)
            moment = ca.mtimes(R, moment) + _cross(p, force)
            M[i, j] = (force if chain.prismatic[j] else moment)[2]
            M[j, i] = M[i, j]
    return M


@dataclass(frozen=True)
class LDLT:
    """Unrolled M = L D L^T (L unit lower triangular); shared by every solve with the same M."""

    L: list[list[ca.SX]]
    d: list[ca.SX]
    dinv: list[ca.SX]

    @staticmethod
    def factor(M: ca.SX) -> LDLT:
        n = M.shape[0]
        L = [[ca.SX(0)] * n for _ in range(n)]
        d: list[ca.SX] = [ca.SX(0)] * n
        dinv: list[ca.SX] = [ca.SX(0)] * n
        for j in range(n):
            s = M[j, j]
            for k in range(j):
                s = s - L[j][k] * L[j][k] * d[k]
            d[j] = s
            dinv[j] = 1 / s
            for i in range(j + 1, n):
                s = M[i, j]
                for k in range(j):
                    s = s - L[i][k] * L[j][k] * d[k]
                L[i][j] = s * dinv[j]
        return LDLT(L, d, dinv)

    def solve(self, b: ca.SX) -> ca.SX:
        n = len(self.d)
        y = [b[i] for i in range(n)]
        for i in range(n):
            for k in range(i):
                y[i] = y[i] - self.L[i][k] * y[k]
        x = [y[i] * self.dinv[i] for i in range(n)]
        for i in reversed(range(n)):
            for k in range(i + 1, n):
                x[i] = x[i] - self.L[k][i] * x[k]
        return ca.vertcat(*x)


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
        self._cache: dict[str, ca.SX] = {}

    @property
    def symbols(self) -> dict[str, ca.SX]:
        return {"q": self.q, "qd": self.qd, "qdd": self.qdd}

    def _rnea(self, qd: ca.SX, qdd: ca.SX, gravity: bool = True) -> ca.SX:
        return rnea(self.chain, self.vars, qd, qdd, gravity)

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
        if name in self._cache:
            return self._cache[name]
        qd = self.qd
        n = self.model.n
        zero = ca.SX.zeros(n)
        if name == "M0":
            out = crba(self.chain, self.vars)
        elif name == "G0":
            out = self._rnea(zero, zero)
        elif name == "C0qd":
            out = self._rnea(qd, zero, gravity=False)
        elif name == "dM0dt":
            out = self.d_dt(self.expr("M0"))
        elif name == "C0":
            out = 0.5 * ca.jacobian(self.expr("C0qd"), qd)
        elif name == "dC0dt":
            out = self.d_dt(self.expr("C0"), along_qdd=True)
        elif name == "dG0dt":
            out = self.d_dt(self.expr("G0"))
        elif name == "f":
            out = self._free_accel(self.expr("M0"))[1]
        elif name == "dfdt":
            factors, f = self._free_accel(self.expr("M0"))
            out = self._dfdt(factors, f)
        elif name == "fk":
            out = ca.vertcat(*[ca.reshape(T, 16, 1)
                               for T in forward_kinematics(self.chain, self.vars)])
        elif name == "J_tool":
            names = self.model.frame_names
            index = names.index(self.model.tool_frame)
            pose = forward_kinematics(self.chain, self.vars)[index]
            parent = index if index < n else self.model.frames[index - n].parent
            out = ca.reshape(tool_jacobian(self.chain, self.vars, pose, parent), 6 * n, 1)
        elif name == "ctrl_dyn":
            M = self.expr("M0")
            factors, f = self._free_accel(M)
            out = ca.vertcat(ca.reshape(M, n * n, 1), self._dfdt(factors, f))
        else:
            raise KeyError(name)
        self._cache[name] = out
        return out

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
