"""Excitation trajectories: finite Fourier series optimised for the regressor's condition number.

Joint i follows (Swevers et al.'s parametrisation, wf = 2 pi / period)

    qd_i(t) = sum_l a_il cos(l wf t) + b_il sin(l wf t),        l = 1 .. H
    q_i(t)  = q0_i + sum_l (a_il sin(l wf t) - b_il cos(l wf t)) / (l wf) + sum_l b_il / (l wf)

so q(0) = q0 and, with the linear conditions sum_l a_il = 0 and sum_l l b_il = 0, the
trajectory starts and ends every period at rest (qd = qdd = 0): a robot can enter it from a hold.
Bounds hold for every t, not only at samples: |q_i - c_i| <= sum_l |(a, b)_il| / (l wf) about
the series' centre c_i = q0_i + sum_l b_il / (l wf), and |qd_i| <= sum_l |(a, b)_il|. Efforts
(the prior model's, with friction) are checked on the evaluation grid with a margin for what the
prior does not know.

The objective is cond(D_r W_b D_c) on the grid: W_b the base regressor, rows scaled by the
drive limits and columns by the prior's parameter sizes, so a well-conditioned trajectory
excites every base parameter relative to its expected size. Its gradient is exact: with
sigma_1, sigma_b the extreme singular values and (u, v) their vectors, d sigma = u^T dW v, and
u^T W(z_k) v is differentiated in z_k = (q, qd, qdd) of each sample by CasADi's reverse mode.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.files import MAX_CSV_BYTES, read_text
from smcgen.derive.plant import PARAMS_PER_BODY, inverse_dynamics_function
from smcgen.derive.regressor import PARAMS_PER_JOINT, Regressor
from smcgen.derive.robot import RobotModel

from .base import BaseParameters, joint_ranges
from .estimate import scales, typical_length

POSITION_MARGIN = 0.05  # of each joint's range, kept free at both ends
VELOCITY_SHARE = 0.8  # of the velocity limit
TORQUE_SHARE = 0.6  # of the drive limit, by the prior model (the true robot is heavier)


@dataclass(frozen=True)
class FourierTrajectory:
    """The series of the module docstring; `table` gives what the closed loop reads."""

    q0: np.ndarray  # (n,)
    a: np.ndarray  # (n, H)
    b: np.ndarray  # (n, H)
    period: float
    periods: int = 1
    names: tuple[str, ...] = field(default=())

    @property
    def joints(self) -> tuple[int, ...]:  # every joint is exercised
        return tuple(range(self.q0.size))

    @property
    def labels(self) -> tuple[str, ...]:
        return self.names

    @property
    def harmonics(self) -> np.ndarray:
        return np.arange(1, self.a.shape[1] + 1)

    @property
    def duration(self) -> float:
        return self.period * self.periods

    @property
    def start(self) -> np.ndarray:
        return self.q0.copy()

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """q, qd, qdd, qddd at times t, each (N, n)."""
        w = 2 * np.pi / self.period * self.harmonics  # (H,)
        x = np.outer(np.asarray(t, dtype=float), w)  # (N, H)
        s, c = np.sin(x), np.cos(x)
        a, b = self.a, self.b
        q = self.q0 + (s @ (a / w).T) - (c @ (b / w).T) + (b / w).sum(axis=1)
        qd = c @ a.T + s @ b.T
        qdd = -s @ (a * w).T + c @ (b * w).T
        qddd = -c @ (a * w**2).T - s @ (b * w**2).T
        return q, qd, qdd, qddd

    def table(self, td: float, steps: int) -> np.ndarray:
        """(steps, 4, n) at t = k td; held at the start posture after the last period."""
        t = np.arange(steps) * td
        out = np.stack(self.evaluate(np.minimum(t, self.duration)), axis=1)
        after = t > self.duration
        out[after, 1:] = 0.0
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(centre, position half-range, velocity bound) valid for every t."""
        w = 2 * np.pi / self.period * self.harmonics
        amp = np.hypot(self.a, self.b)
        return self.q0 + (self.b / w).sum(axis=1), (amp / w).sum(axis=1), amp.sum(axis=1)


class _Problem:
    """The optimisation's pieces for one model: the grid, scalings and CasADi gradients."""

    def __init__(self, model: RobotModel, base: BaseParameters, regressor: Regressor,
                 prior: np.ndarray, harmonics: int, period: float, grid: int) -> None:
        self.model, self.base, self.reg = model, base, regressor
        self.n, self.H, self.period = model.n, harmonics, period
        self.t = np.arange(grid) * period / grid
        self.prior = prior
        self.tau_max = model.tau_max
        self.row_scale = 1.0 / self.tau_max
        self.col_scale = scales(prior, model.n, typical_length(model))[list(base.base)]
        self._id = inverse_dynamics_function(model)
        self._grad = self._gradient_function()
        self._tau = self._torque_function()

    def _gradient_function(self) -> ca.Function:
        """g(z, u, v) = d/dz u^T Y_rigid(z) v at one sample z = (q, qd, qdd): since the
        rigid-body efforts are linear in theta, Y_rigid(z) v is the inverse dynamics at
        theta = v, and reverse mode gives the gradient for the cost of a few passes."""
        n = self.n
        q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
        u, vv = ca.SX.sym("u", n), ca.SX.sym("v", PARAMS_PER_BODY * n)
        tau = self._id(q, qd, qdd, vv)
        z = ca.vertcat(q, qd, qdd)
        return ca.Function("g", [z, u, vv], [ca.gradient(ca.dot(u, tau), z)])

    def _torque_function(self) -> ca.Function:
        """The prior's rigid-body efforts at z = (q, qd, qdd) and their Jacobian in z."""
        n = self.n
        q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
        th = self.prior.reshape(n, PARAMS_PER_JOINT)[:, :PARAMS_PER_BODY].ravel()
        tau = self._id(q, qd, qdd, ca.DM(th))
        z = ca.vertcat(q, qd, qdd)
        return ca.Function("tau", [z], [tau, ca.jacobian(tau, z)])

    # x = [a (n H), b (n H), q0 (n)]
    def split(self, x: np.ndarray) -> FourierTrajectory:
        n, H = self.n, self.H
        return FourierTrajectory(q0=x[2 * n * H:], a=x[:n * H].reshape(n, H),
                                 b=x[n * H:2 * n * H].reshape(n, H), period=self.period)

    def sensitivities(self) -> np.ndarray:
        """(grid, 3n, len(x)): d(q, qd, qdd)(t_k) / dx, constant (the series is linear in x)."""
        n, H = self.n, self.H
        w = 2 * np.pi / self.period * np.arange(1, H + 1)
        x = np.outer(self.t, w)
        s, c = np.sin(x), np.cos(x)
        out = np.zeros((self.t.size, 3 * n, 2 * n * H + n))
        for i in range(n):
            ia, ib = slice(i * H, (i + 1) * H), slice(n * H + i * H, n * H + (i + 1) * H)
            out[:, i, ia] = s / w
            out[:, i, ib] = -c / w + 1 / w
            out[:, i, 2 * n * H + i] = 1.0
            out[:, n + i, ia], out[:, n + i, ib] = c, s
            out[:, 2 * n + i, ia], out[:, 2 * n + i, ib] = -s * w, c * w
        return out

    def scaled_regressor(self, traj: FourierTrajectory) -> tuple[np.ndarray, ...]:
        q, qd, qdd, _ = traj.evaluate(self.t)
        Y = self.reg(q, qd, qdd)
        Wb = self.base.columns(Y) * self.row_scale[None, :, None] * self.col_scale
        return Wb, q, qd, qdd

    def condition(self, x: np.ndarray, S: np.ndarray) -> tuple[float, np.ndarray]:
        """cond of the scaled base regressor on the grid, and its gradient in x."""
        Wb, q, qd, qdd = self.scaled_regressor(self.split(x))
        N, n, b = Wb.shape
        U, sv, Vt = np.linalg.svd(Wb.reshape(N * n, b), full_matrices=False)
        z = np.concatenate([q, qd, qdd], axis=1).T  # (3n, N)
        grads = []
        for r in (0, b - 1):  # d sigma_r = u_r^T D_r dY_b D_c v_r
            full = np.zeros(len(self.base.names))
            full[list(self.base.base)] = Vt[r] * self.col_scale
            th = full.reshape(n, PARAMS_PER_JOINT)
            u = U[:, r].reshape(N, n) * self.row_scale
            g = np.asarray(self._grad.map(N)(z, u.T, np.tile(
                th[:, :PARAMS_PER_BODY].reshape(-1, 1), (1, N)))).T  # (N, 3n)
            g[:, n:2 * n] += u * th[:, PARAMS_PER_BODY]  # viscous: d/dqd (fv qd)
            grads.append(np.einsum("kz,kzx->x", g, S))  # Coulomb's sign: no derivative
        cond = sv[0] / sv[-1]
        return float(cond), (grads[0] * sv[-1] - sv[0] * grads[1]) / sv[-1] ** 2

    def torque_margin(self, x: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TORQUE_SHARE tau_max - |tau(t_k)| >= 0 for the prior model, and its Jacobian."""
        traj = self.split(x)
        q, qd, qdd, _ = traj.evaluate(self.t)
        N = q.shape[0]
        z = np.concatenate([q, qd, qdd], axis=1)
        tau, J = self._tau.map(N)(z.T)
        tau = np.asarray(tau).T  # (N, n)
        J = np.asarray(J).reshape(self.n, N, 3 * self.n).transpose(1, 0, 2)  # (N, n, 3n)
        th = self.prior.reshape(self.n, PARAMS_PER_JOINT)
        tau = tau + th[:, 11] * qd + th[:, 12] * np.sign(qd)
        J[:, :, self.n:2 * self.n] += np.eye(self.n)[None] * th[:, 11][None, :, None]
        dtau = np.einsum("knz,kzx->knx", J, S)
        sign = np.sign(tau)
        margin = TORQUE_SHARE * self.tau_max[None, :] - np.abs(tau)
        return margin.ravel(), (-sign[:, :, None] * dtau).reshape(-1, x.size)


CENTRES = 400  # random postures tried when the middle of the ranges is too heavy to hold


def gravity_centre(prob: _Problem, lo: np.ndarray, hi: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
    """The excitation's centre: the middle of the joint ranges, unless holding the arm there
    takes more than TORQUE_SHARE of a drive (Talos's arm, whose middle holds it out sideways);
    then the posture within the ranges with the least gravity load relative to the drive
    limits (the lightest of CENTRES drawn, polished by L-BFGS-B)."""
    middle = 0.5 * (lo + hi)
    candidates = np.vstack([middle, rng.uniform(lo, hi, (CENTRES, lo.size))])
    n = lo.size
    z = np.concatenate([candidates, np.zeros((candidates.shape[0], 2 * n))], axis=1)
    tau = np.asarray(prob._tau.map(z.shape[0])(z.T)[0]).T  # (candidates, n)
    load = np.max(np.abs(tau) / prob.tau_max[None, :], axis=1)
    if load[0] <= 0.5 * TORQUE_SHARE:
        return middle
    from scipy.optimize import minimize

    def cost(q: np.ndarray) -> tuple[float, np.ndarray]:  # sum of squared loads, gradient
        t, J = prob._tau(np.concatenate([q, np.zeros(2 * n)]))
        r = np.asarray(t).ravel() / prob.tau_max
        return float(r @ r), 2 * (r / prob.tau_max) @ np.asarray(J)[:, :n]

    best = middle
    for k in np.argsort(load)[:4]:  # polish the lightest few within the ranges
        q = minimize(cost, candidates[k], jac=True, method="L-BFGS-B",
                     bounds=list(zip(lo, hi, strict=True)), options={"maxiter": 100}).x
        if cost(q)[0] < cost(best)[0]:
            best = q
    return best


@dataclass(frozen=True)
class _Box:
    """The bounds of the module docstring on the series of `x` (a, b, q0): each joint's centre
    within its range less POSITION_MARGIN by its radius, its speed within VELOCITY_SHARE of the
    limit. `margins` >= 0 is the SLSQP constraint; `jacobian` its derivative in x."""

    lo: np.ndarray  # the range less the margin, per joint
    hi: np.ndarray
    vmax: np.ndarray
    w: np.ndarray  # the harmonics' angular frequencies (H,)

    def pack(self, a: np.ndarray, b: np.ndarray, q0: np.ndarray) -> np.ndarray:
        return np.concatenate([a.ravel(), b.ravel(), q0])

    def at(self, a: np.ndarray, b: np.ndarray, centre: np.ndarray) -> np.ndarray:
        """x of the series (a, b) whose centre is `centre`."""
        return self.pack(a, b, centre - (b / self.w).sum(axis=1))

    def margins(self, prob: _Problem, x: np.ndarray) -> np.ndarray:
        c, r, v = prob.split(x).bounds()
        return np.concatenate([c - r - self.lo, self.hi - c - r, VELOCITY_SHARE * self.vmax - v])

    def jacobian(self, prob: _Problem, x: np.ndarray) -> np.ndarray:
        t = prob.split(x)
        n, H, w = t.a.shape[0], self.w.size, self.w
        nH = n * H
        amp = np.hypot(t.a, t.b)
        amp = np.where(amp > 1e-12, amp, 1e-12)
        J = np.zeros((3 * n, x.size))
        for i in range(n):
            ia, ib = slice(i * H, (i + 1) * H), slice(nH + i * H, nH + (i + 1) * H)
            dr_a, dr_b = t.a[i] / amp[i] / w, t.b[i] / amp[i] / w
            dc_b = 1 / w
            J[i, ia], J[i, ib], J[i, 2 * nH + i] = -dr_a, dc_b - dr_b, 1.0
            J[n + i, ia], J[n + i, ib], J[n + i, 2 * nH + i] = -dr_a, -dc_b - dr_b, -1.0
            J[2 * n + i, ia], J[2 * n + i, ib] = -t.a[i] / amp[i], -t.b[i] / amp[i]
        return J

    def repair(self, prob: _Problem, S: np.ndarray, x: np.ndarray) -> np.ndarray | None:
        """SLSQP may stop (iteration limit) slightly outside the box: shrink each joint's
        amplitudes into it, recentre, and shrink all while the efforts exceed their share."""
        half = 0.5 * (self.hi - self.lo)
        t = prob.split(x)
        c, r, v = t.bounds()
        k = np.minimum(1.0, np.minimum(half / np.maximum(r, 1e-300),
                                       VELOCITY_SHARE * self.vmax / np.maximum(v, 1e-300)))
        a, b = t.a * k[:, None], t.b * k[:, None]
        r = r * k
        c = np.clip(c, self.lo + r, self.hi - r)
        for _ in range(40):
            y = self.at(a, b, c)
            if self.margins(prob, y).min() >= -1e-12 and prob.torque_margin(y, S)[0].min() >= 0:
                return y
            a, b = 0.95 * a, 0.95 * b
        return None


def _check_movable(model: RobotModel, prior: np.ndarray) -> None:
    """Refuse a joint whose own friction takes the effort share the excitation may use."""
    for joint, fc in zip(model.joints, prior.reshape(model.n, PARAMS_PER_JOINT)[:, 12],
                         strict=True):
        if fc >= TORQUE_SHARE * joint.tau_max:  # Talos's URDF: friction 1 N m, effort 1 N m
            raise ModelError(model.path, f"joints.{joint.name}.friction", f"Coulomb friction "
                             f"{fc:g} {joint.motion.effort_unit} takes {fc / joint.tau_max:.0%} "
                             f"of the drive limit {joint.tau_max:g}: by the model's own numbers "
                             f"the joint cannot move within {TORQUE_SHARE:.0%} of it (check the "
                             "friction and the torque_limit)")


def _feasible_start(model: RobotModel, prob: _Problem, S: np.ndarray, box: _Box,
                    period: float, seed: int) -> np.ndarray:
    """Random coefficients meeting the rest conditions, scaled into the box about the posture
    gravity loads least, then shrunk until the prior's efforts fit too."""
    n, H, w = model.n, box.w.size, box.w
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, H))
    a -= a.mean(axis=1, keepdims=True)
    b = rng.standard_normal((n, H))
    b -= np.outer((b @ np.arange(1, H + 1)) / np.sum(np.arange(1, H + 1) ** 2), np.arange(1, H + 1))
    half = 0.5 * (box.hi - box.lo)
    pos = (np.hypot(a, b) / w).sum(axis=1)
    vel = np.hypot(a, b).sum(axis=1)
    k = np.minimum(0.5 * half / pos, 0.5 * VELOCITY_SHARE * box.vmax / vel)
    a, b = a * k[:, None], b * k[:, None]
    centre = gravity_centre(prob, box.lo, box.hi, np.random.default_rng([seed, 1]))
    for _ in range(20):
        x0 = box.at(a, b, centre)
        if prob.torque_margin(x0, S)[0].min() >= 0:
            return x0
        a, b = 0.7 * a, 0.7 * b
    if prob.torque_margin(box.at(0 * a, 0 * b, centre), S)[0].min() < 0:
        raise ModelError(model.path, "torque_limit", "no excitation found within the drive "
                         f"limits at {TORQUE_SHARE:.0%}: holding the arm against gravity "
                         f"alone exceeds them in every posture tried ({CENTRES} within the "
                         "joint ranges)")
    raise ModelError(model.path, "--period", f"no excitation found within the drive limits "
                     f"at {TORQUE_SHARE:.0%}: at a {period:g} s period even small motions "
                     "need more effort than the drives give (try a longer --period or "
                     "fewer --harmonics)")


def _at_rest(n: int, H: int, size: int) -> np.ndarray:
    """The rest conditions as rows of a linear equality: sum_l a_il = 0, sum_l l b_il = 0."""
    rest = np.zeros((2 * n, size))
    for i in range(n):
        rest[i, i * H:(i + 1) * H] = 1.0
        rest[n + i, n * H + i * H:n * H + (i + 1) * H] = np.arange(1, H + 1)
    return rest


def optimise(model: RobotModel, base: BaseParameters, regressor: Regressor, prior: np.ndarray,
             harmonics: int = 5, period: float = 10.0, periods: int = 2, grid: int | None = None,
             iterations: int = 60, seed: int = 0) -> tuple[FourierTrajectory, float, float]:
    """(trajectory, condition number at the start, at the end): SLSQP from a random feasible
    start, bounds by the module docstring."""
    from scipy.optimize import minimize

    H = harmonics
    prob = _Problem(model, base, regressor, prior, H, period, grid or 12 * H + 8)
    S = prob.sensitivities()
    lo, hi = joint_ranges(model)
    span = hi - lo
    box = _Box(lo + POSITION_MARGIN * span, hi - POSITION_MARGIN * span, model.qd_max,
               2 * np.pi / period * np.arange(1, H + 1))
    if np.any(np.isfinite(lo) & (box.lo >= box.hi)):
        raise ModelError(model.path, "position_limits", "a joint's range leaves no room to move")
    _check_movable(model, prior)
    x0 = _feasible_start(model, prob, S, box, period, seed)
    rest = _at_rest(model.n, H, x0.size)
    cons = [
        {"type": "eq", "fun": lambda x: rest @ x, "jac": lambda x: rest},
        {"type": "ineq", "fun": lambda x: box.margins(prob, x),
         "jac": lambda x: box.jacobian(prob, x)},
        {"type": "ineq", "fun": lambda x: prob.torque_margin(x, S)[0],
         "jac": lambda x: prob.torque_margin(x, S)[1]},
    ]

    def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
        c, g = prob.condition(x, S)
        return np.log(c), g / c  # log: the same optimum, better scaled steps

    res = minimize(objective, x0, jac=True, method="SLSQP", constraints=cons,
                   options={"maxiter": iterations, "ftol": 1e-6})
    x = box.repair(prob, S, res.x)
    if x is None:  # the optimiser ended where no shrinking helps: keep the feasible start
        x = x0
    traj = prob.split(x)
    traj = FourierTrajectory(q0=traj.q0, a=traj.a, b=traj.b, period=period, periods=periods,
                             names=tuple(j.name for j in model.joints))
    return traj, float(prob.condition(x0, S)[0]), float(prob.condition(x, S)[0])


def write_trajectory(traj: FourierTrajectory, td: float, path: Path) -> None:
    """t, q_*, qd_*, qdd_*, qddd_* at the controller's sample time over the whole duration."""
    from smcgen.fileio.atomic import replacing

    steps = round(traj.duration / td) + 1
    table = traj.table(td, steps)
    header = ["t"] + [f"{p}_{nm}" for p in ("q", "qd", "qdd", "qddd") for nm in traj.names]
    with replacing(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for k in range(steps):
            w.writerow([f"{k * td:.9g}"] + [f"{v:.12g}" for v in table[k].ravel()])


@dataclass(frozen=True)
class TableTrajectory:
    """A trajectory read back from a CSV (what `smcgen excite` writes), for the closed loop."""

    t: np.ndarray
    values: np.ndarray  # (N, 4, n)
    names: tuple[str, ...]

    @property
    def start(self) -> np.ndarray:
        return self.values[0, 0].copy()

    @property
    def joints(self) -> tuple[int, ...]:
        return tuple(range(len(self.names)))

    @property
    def labels(self) -> tuple[str, ...]:
        return self.names

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def table(self, td: float, steps: int) -> np.ndarray:
        t = np.arange(steps) * td
        out = np.empty((steps, 4, self.values.shape[2]))
        for p in range(4):
            for i in range(self.values.shape[2]):
                out[:, p, i] = np.interp(t, self.t, self.values[:, p, i])
        out[t > self.t[-1], 1:] = 0.0
        return out

def read_trajectory(path: str | Path, model: RobotModel) -> TableTrajectory:
    file = str(path)
    rows = list(csv.reader(read_text(file, MAX_CSV_BYTES, "a trajectory").splitlines()))
    names = tuple(j.name for j in model.joints)
    header = ["t"] + [f"{p}_{nm}" for p in ("q", "qd", "qdd", "qddd") for nm in names]
    if not rows or [h.strip() for h in rows[0]] != header:
        raise ModelError(file, "header", f"expected the {len(header)} columns smcgen excite "
                         f"writes for {model.name} (t, q_*, qd_*, qdd_*, qddd_*)")
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
    except ValueError:
        raise ModelError(file, "(rows)", "a value is not a number") from None
    if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != len(header) or \
            not np.all(np.isfinite(data)):
        raise ModelError(file, "(rows)", "rows of the wrong length, non-finite values, or fewer "
                         "than two rows")
    return TableTrajectory(t=data[:, 0], values=data[:, 1:].reshape(-1, 4, model.n), names=names)
