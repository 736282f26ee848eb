"""Estimation: weighted least squares on the base parameters, then a physically consistent model.

1. Ordinary least squares on W_b beta = tau gives each joint's residual standard deviation
   sigma_j; the rows of joint j are then weighted by 1/sigma_j (Gautier's weighted least
   squares) and solved again. Parameter standard deviations come from the weighted problem,
   sigma_beta = sqrt(diag((W^T G^2 W)^-1) s^2) with s^2 the weighted residual variance.
2. The data fix beta, not the full parameters, and an unconstrained beta may belong to no real
   body. The full vector is chosen by one convex problem (an SDP, solved by Clarabel through
   cvxpy):

       min ||R (P theta - beta_wls)||^2  +  mu sum_i w_i ((theta_i - prior_i) / scale_i)^2
       s.t. every body's pseudo-inertia [[tr(I)/2 1 - I, h], [h^T, m]] >= delta 1,
            armature, viscous and Coulomb coefficients >= 0,

   where R is the triangular factor of the weighted base regressor (so the first term is the
   data misfit in standard deviations). The pseudo-inertia condition is Wensing's: positive
   mass, inertia about the COM positive definite and its principal moments satisfying the
   triangle inequality, with the margin delta so that the written file passes the model
   reader's checks. The second term is a tie-breaker (mu = 1e-6): parameters that head a base
   column may move freely; the others (regrouped, or with no effect at all) are held to the
   prior 10^4 times harder, so they keep their prior values unless consistency needs them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from smcgen.derive.kinematics import build_chain
from smcgen.derive.model import RobotModel
from smcgen.derive.regressor import PARAMETER_NAMES, PARAMS_PER_JOINT, Regressor

from .base import BaseParameters
from .data import Samples

CONDITION_LIMIT = 1e4  # of the column-scaled weighted base regressor
MU = 1e-6
HOLD = 1e4  # how much harder a non-base parameter is held to its prior
MARGIN = 1e-6  # delta, relative to the body's prior pseudo-inertia


@dataclass(frozen=True)
class Estimate:
    base: BaseParameters
    beta: np.ndarray  # weighted least squares
    beta_std: np.ndarray
    sigma_joint: np.ndarray  # OLS residual standard deviation per joint (the weights)
    condition: float  # of the column-scaled weighted base regressor
    theta: np.ndarray  # full, physically consistent
    prior: np.ndarray
    scale: np.ndarray  # a typical size per full parameter (`scales`)
    rows: int  # samples used per joint

    @property
    def beta_consistent(self) -> np.ndarray:
        return self.base.project(self.theta)

    def status(self, tol: float = 1e-6) -> list[str]:
        """Per full parameter: 'identified' (heads a base column), 'prior' (kept), or 'moved'
        (not identifiable by itself, changed for physical consistency)."""
        heads = set(self.base.base)
        out = []
        for i, (t, p, s) in enumerate(zip(self.theta, self.prior, self.scale, strict=True)):
            if i in heads:
                out.append("identified")
            else:  # a solver-accuracy move (relative to the parameter's size) is no move
                out.append("prior" if abs(t - p) <= tol * s else "moved")
        return out


def stacked(samples: Samples, regressor: Regressor, base: BaseParameters,
            smoothing: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(W_b, y): the base regressor (N, n, b) and the efforts (N, n) of the samples."""
    Y = regressor(samples.q, samples.qd, samples.qdd, smoothing)
    return base.columns(Y), samples.tau


def weighted_least_squares(Wb: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, ...]:
    """(beta, std, sigma per joint, condition number, R, c) from (N, n, b) and (N, n)."""
    N, n, b = Wb.shape
    A, rhs = Wb.reshape(N * n, b), y.reshape(N * n)
    beta0, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    resid = (y - np.einsum("knb,b->kn", Wb, beta0))
    dof = max(N - b / n, 1.0)
    sigma = np.sqrt(np.sum(resid**2, axis=0) / dof)
    sigma = np.maximum(sigma, 1e-12 * max(float(np.abs(y).max()), 1e-300))
    G = 1.0 / sigma
    Aw = (Wb * G[None, :, None]).reshape(N * n, b)
    rw = (y * G[None, :]).reshape(N * n)
    norms = np.linalg.norm(Aw, axis=0)
    scaled = Aw / np.where(norms > 0, norms, 1.0)
    s = np.linalg.svd(scaled, compute_uv=False)
    condition = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    Q, R = np.linalg.qr(Aw)
    c = Q.T @ rw
    beta = np.linalg.solve(R, c)
    s2 = float(np.sum((Aw @ beta - rw) ** 2) / max(N * n - b, 1))
    Rinv = np.linalg.inv(R)
    std = np.sqrt(np.sum(Rinv**2, axis=1) * s2)
    return beta, std, sigma, condition, R / np.sqrt(s2), c / np.sqrt(s2)


def typical_length(model: RobotModel) -> float:
    """A typical link length (m) for parameter scales: the chain's extent over n."""
    chain = build_chain(model)
    total = sum(float(np.linalg.norm(p.p)) for p in chain.placements)
    total += sum(float(np.linalg.norm(b.p)) for b in chain.to_link)
    return max(total / model.n, 0.05)


def scales(prior: np.ndarray, n: int, length: float) -> np.ndarray:
    """A typical size per full parameter, to measure moves from the prior in."""
    th = prior.reshape(n, PARAMS_PER_JOINT)
    mass = max(float(th[:, 0].max()), 1e-3)
    out = np.empty_like(th)
    for i in range(n):
        m = max(th[i, 0], 1e-3 * mass)
        out[i, 0] = m
        out[i, 1:4] = m * length
        out[i, 4:10] = m * length**2
        out[i, 10] = max(th[i, 10], 1e-3 * m * length**2)
        out[i, 11] = max(th[i, 11], 1e-3)
        out[i, 12] = max(th[i, 12], 1e-3)
    return out.ravel()


def pseudo_inertia(t) -> list[list]:
    """[[tr(I)/2 - I, h], [h^T, m]] of one body's 13 parameters (numpy or cvxpy entries)."""
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = (t[k] for k in range(10))
    half = (ixx + iyy + izz) / 2
    return [[half - ixx, -ixy, -ixz, hx], [-ixy, half - iyy, -iyz, hy],
            [-ixz, -iyz, half - izz, hz], [hx, hy, hz, m]]


def consistent_parameters(base: BaseParameters, R: np.ndarray, c: np.ndarray,
                          prior: np.ndarray, n: int, length: float) -> np.ndarray:
    """The full parameters nearest the data's beta that a real body can have (module doc)."""
    import cvxpy as cp

    theta = cp.Variable(prior.size)
    P = base.matrix
    s = scales(prior, n, length)
    weight = np.full(prior.size, HOLD)
    weight[list(base.base)] = 1.0
    cons = []
    for i in range(n):
        t = theta[PARAMS_PER_JOINT * i:PARAMS_PER_JOINT * (i + 1)]
        J = pseudo_inertia(t)
        Jp = np.array(pseudo_inertia(prior[PARAMS_PER_JOINT * i:]), dtype=float)
        delta = MARGIN * max(float(np.linalg.eigvalsh(Jp).max()), 1e-12)
        S = cp.Variable((4, 4), PSD=True)
        cons += [S[r, k] == J[r][k] - (delta if r == k else 0.0)
                 for r in range(4) for k in range(r, 4)]
        cons += [t[10] >= 0, t[11] >= 0, t[12] >= 0]
    misfit = cp.sum_squares(R @ (P @ theta) - c)
    hold = cp.sum_squares(cp.multiply(np.sqrt(MU * weight) / s, theta - prior))
    problem = cp.Problem(cp.Minimize(misfit + hold), cons)
    problem.solve(solver=cp.CLARABEL)
    if problem.status not in ("optimal", "optimal_inaccurate") or theta.value is None:
        raise ArithmeticError(f"the consistency problem ended '{problem.status}'")
    return np.asarray(theta.value, dtype=float)


def identify(samples: Samples, regressor: Regressor, base: BaseParameters, prior: np.ndarray,
             length: float, smoothing: float = 0.0) -> Estimate:
    Wb, y = stacked(samples, regressor, base, smoothing)
    beta, std, sigma, condition, R, c = weighted_least_squares(Wb, y)
    theta = consistent_parameters(base, R, c, prior, regressor.n, length)
    return Estimate(base=base, beta=beta, beta_std=std, sigma_joint=sigma, condition=condition,
                    theta=theta, prior=prior, scale=scales(prior, regressor.n, length),
                    rows=samples.q.shape[0])


def parameter_label(name: str) -> str:
    """`Ixx_3` -> 'Ixx of joint 3' (names from derive/regressor.py)."""
    p, j = name.rsplit("_", 1)
    assert p in PARAMETER_NAMES
    return f"{p} of joint {j}"
