"""The identification regressor: joint efforts as a linear map of the inertial parameters.

The equations of motion are linear in the standard parameters of each body in its joint frame
(derive/plant.py: m, m c, I about the frame origin, armature) and in the friction coefficients,

    tau = Y(q, qd, qdd) theta + Fv qd + Fc sign(qd),

so Y is the Jacobian of the plant's own inverse dynamics M(q, theta) qdd + C qd + G with respect
to theta: exact (no term of Y depends on theta, checked when the function is made) and built
from the same recursions the simulator integrates. The friction columns are diagonal and cheap,
so they are added in numpy by `friction_columns`.

Per joint the full parameter vector is `PARAMETER_NAMES` (13 numbers): the 11 of the plant and
the viscous and Coulomb coefficients.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .plant import PARAMETER_NAMES as BODY_PARAMETERS
from .plant import PARAMS_PER_BODY, inverse_dynamics_function
from .robot import RobotModel

PARAMETER_NAMES = (*BODY_PARAMETERS, "fv", "fc")
PARAMS_PER_JOINT = len(PARAMETER_NAMES)


def rigid_body_regressor(model: RobotModel) -> ca.Function:
    """Y(q, qd, qdd): (n, 11 n), tau_rigid = Y theta with theta as in derive/plant.py."""
    n = model.n
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    theta = ca.SX.sym("theta", PARAMS_PER_BODY * n)
    Y = ca.jacobian(inverse_dynamics_function(model)(q, qd, qdd, theta), theta)
    if ca.depends_on(Y, theta):  # would mean the dynamics were not linear in theta
        raise AssertionError("the regressor depends on the parameters")
    return ca.Function("regressor", [q, qd, qdd], [ca.densify(Y)], ["q", "qd", "qdd"], ["Y"])


def coulomb_column(qd: np.ndarray, smoothing: float = 0.0) -> np.ndarray:
    """sign(qd), or tanh(qd / smoothing) when a smoothing velocity is given (the simulator's
    friction). The tanh is libm's scalar long-double one rounded to double: numpy's float64
    tanh has one SIMD routine per CPU feature level, and they differ in the last bit, which
    identification would carry into the model it writes."""
    return (np.tanh((qd / smoothing).astype(np.longdouble)).astype(float) if smoothing > 0
            else np.sign(qd))


def friction_columns(qd: np.ndarray, smoothing: float = 0.0,
                     coulomb: np.ndarray | None = None) -> np.ndarray:
    """(N, n, 2n): the viscous and Coulomb columns of N samples; the Coulomb one
    `coulomb_column`'s unless given (identify/data.py filters it like the efforts)."""
    N, n = qd.shape
    coulomb = coulomb_column(qd, smoothing) if coulomb is None else coulomb
    out = np.zeros((N, n, 2 * n))
    idx = np.arange(n)
    out[:, idx, 2 * idx] = qd
    out[:, idx, 2 * idx + 1] = coulomb
    return out


class Regressor:
    """The full regressor of a model, evaluated on many samples at once."""

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.n = model.n
        self._f = rigid_body_regressor(model)

    @property
    def names(self) -> list[str]:
        """One name per column, `<parameter>_<joint number from 1>`."""
        return [f"{p}_{i + 1}" for i in range(self.n) for p in PARAMETER_NAMES]

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 smoothing: float = 0.0, coulomb: np.ndarray | None = None) -> np.ndarray:
        """(N, n, 13 n) for (N, n) samples; columns ordered joint by joint as `names`
        (`coulomb`: the Coulomb columns' values, if not sign or tanh of qd)."""
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
        N, n = q.shape
        rigid = np.asarray(self._f.map(N)(q.T, qd.T, qdd.T))  # (n, 11 n N)
        rigid = rigid.reshape(n, N, n, PARAMS_PER_BODY).transpose(1, 0, 2, 3)
        fric = friction_columns(qd, smoothing, coulomb).reshape(N, n, n, 2)
        return np.concatenate([rigid, fric], axis=3).reshape(N, n, PARAMS_PER_JOINT * n)


def full_parameters(theta: np.ndarray, viscous: np.ndarray, coulomb: np.ndarray) -> np.ndarray:
    """The 13 n vector of `Regressor` from the plant's (n, 11) theta and the friction."""
    return np.column_stack([theta, viscous, coulomb]).ravel()
