"""The simulator's true plant: forward dynamics with the inertial parameters as inputs.

The closed loop runs against a robot the controller does not know (other masses, the wearer's
arm attached), and a campaign draws a new one per run, so the plant cannot have its inertias
folded in as constants the way the controller's kernels do. The equations of motion are linear
in the standard parameters of each body in its joint frame,

    theta_i = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, armature)

(I about the joint-frame origin), so with theta an input the same recursions stay small:
M(q, theta) by the composite-body recursion (CRBA) and the bias b(q, qd, theta) = C qd + G by
Newton-Euler in the first-moment form (F = m a + wd x h + w x (w x h), N = I wd + w x I w +
h x a), the kernels' own recursions (derive/crba.py, derive/rnea.py) visited with bodies
whose parameters are symbols, then qdd = M^-1 (u - b) by the unrolled LDL^T (derive/ldlt.py).
The kinematics (the placements, exact) are the model's: only inertia is uncertain in the world.
"""

from __future__ import annotations

import casadi as ca

from .crba import composite_inertia
from .kinematics import Chain, JointVars, build_chain
from .ldlt import LDLT
from .rnea import ParametricBody, newton_euler
from .robot import RobotModel

PARAMS_PER_BODY = 11
PARAMETER_NAMES = ("m", "hx", "hy", "hz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz", "armature")


def _body(theta: ca.SX, i: int) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    t = theta[PARAMS_PER_BODY * i:PARAMS_PER_BODY * (i + 1)]
    inertia = ca.vertcat(ca.horzcat(t[4], t[5], t[6]), ca.horzcat(t[5], t[7], t[8]),
                         ca.horzcat(t[6], t[8], t[9]))
    return t[0], t[1:4], inertia, t[10]


def bodies(theta: ca.SX, n: int) -> list[ParametricBody]:
    return [ParametricBody(*_body(theta, i)[:3]) for i in range(n)]


def bias(chain: Chain, v: JointVars, qd: ca.SX, theta: ca.SX) -> ca.SX:
    """C(q, qd) qd + G(q): Newton-Euler at zero joint acceleration, first-moment form."""
    n = qd.numel()
    return newton_euler(chain, v, qd, ca.SX.zeros(n), bodies(theta, n))


def inertia_matrix(chain: Chain, v: JointVars, theta: ca.SX) -> ca.SX:
    """M(q, theta) by the composite-body recursion of the kernels, armature on the diagonal."""
    bodies = [_body(theta, i) for i in range(v.c.numel())]
    return composite_inertia(chain, v, *([b[k] for b in bodies] for k in range(4)))


def _parametric(model: RobotModel, name: str, third: str, output: str, build) -> ca.Function:
    """A Function of (q, qd, <third>, theta) whose output `build(chain, v, qd, x, theta)` is
    built over c = cos(q), s = sin(q) as symbols (dynamics.py says why) and substituted once."""
    chain = build_chain(model)
    n = model.n
    q, qd, x = (ca.SX.sym(sym, n) for sym in ("q", "qd", third))
    theta = ca.SX.sym("theta", PARAMS_PER_BODY * n)
    c, s = ca.SX.sym("c", n), ca.SX.sym("s", n)
    out = build(chain, JointVars(c, s, q), qd, x, theta)
    out = ca.substitute(out, ca.vertcat(c, s), ca.vertcat(ca.cos(q), ca.sin(q)))
    return ca.Function(name, [q, qd, x, theta], [ca.densify(out)],
                       ["q", "qd", third, "theta"], [output])


def plant_function(model: RobotModel) -> ca.Function:
    """plant(q, qd, u, theta) -> qdd = M(q, theta)^-1 (u - C qd - G), u the net joint effort."""

    def qdd(chain: Chain, v: JointVars, qd: ca.SX, u: ca.SX, theta: ca.SX) -> ca.SX:
        return LDLT.factor(inertia_matrix(chain, v, theta)).solve(u - bias(chain, v, qd, theta))

    return _parametric(model, "plant", "u", "qdd", qdd)


def inverse_dynamics_function(model: RobotModel) -> ca.Function:
    """id(q, qd, qdd, theta) -> M(q, theta) qdd + C qd + G: the plant the other way round,
    linear in theta (identification's regressor is its Jacobian, derive/regressor.py)."""

    def tau(chain: Chain, v: JointVars, qd: ca.SX, qdd: ca.SX, theta: ca.SX) -> ca.SX:
        return ca.mtimes(inertia_matrix(chain, v, theta), qdd) + bias(chain, v, qd, theta)

    return _parametric(model, "inverse_dynamics", "qdd", "tau", tau)
