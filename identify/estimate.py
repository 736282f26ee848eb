"""Estimation: weighted least squares on the base parameters, then a physically consistent model.

1. Ordinary least squares on W_b beta = tau gives each joint's residual standard deviation
   sigma_j; the rows of joint j are then weighted by 1/sigma_j (Gautier's weighted least
   squares) and solved again. Parameter standard deviations come from the weighted problem,
   sigma_beta = sqrt(diag((W^T G^2 W)^-1) s^2) with s^2 the weighted residual variance.
2. The data fix beta, not the full parameters, and an unconstrained beta may belong to no real
   body. The full vector is chosen by one convex problem (an SDP, solved in extended precision
   by identify/consistency.py, so that its digits are the same on every CPU):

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
from smcgen.derive.regressor import PARAMETER_NAMES, PARAMS_PER_JOINT, Regressor
from smcgen.derive.robot import RobotModel

from .base import BaseParameters
from .consistency import NotConverged, Problem
from .data import Samples
from .extended import back_substitute, normal_factor

CONDITION_LIMIT = 1e4  # of the column-scaled weighted base regressor
MU = 1e-6
HOLD = 1e4  # how much harder a non-base parameter is held to its prior
MARGIN = 1e-6  # delta, relative to the trace of the body's prior pseudo-inertia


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
    """(beta, std, sigma per joint, condition number, R, c) from (N, n, b) and (N, n); every
    figure that reaches the written model from deterministic extended-precision arithmetic
    (identify/extended.py), the condition number rounded to 6 digits (it is only reported)."""
    N, n, b = Wb.shape
    ld = np.longdouble
    R0, c0, _ = normal_factor(Wb.reshape(N * n, b), y.reshape(N * n))
    beta0 = back_substitute(R0, c0)
    resid = y.astype(ld) - np.einsum("knb,b->kn", Wb.astype(ld), beta0)
    dof = max(N - b / n, 1.0)
    sigma = np.sqrt(np.sum(resid**2, axis=0) / ld(dof))
    sigma = np.maximum(sigma, ld(1e-12) * max(ld(np.abs(y).max()), ld(1e-300)))
    G = 1.0 / sigma
    Aw = (Wb.astype(ld) * G[None, :, None]).reshape(N * n, b)
    rw = (y.astype(ld) * G[None, :]).reshape(N * n)
    R, c, rr = normal_factor(Aw, rw)
    beta = back_substitute(R, c)
    # ||Aw beta - rw||^2 = rw^T rw - c^T c at the solution
    s2 = max(float(rr - np.dot(c, c)), 0.0) / max(N * n - b, 1)
    s2 = s2 if s2 > 0 else float(np.finfo(float).tiny)
    Rinv = np.stack([back_substitute(R, e) for e in np.eye(b, dtype=ld)], axis=1)
    std = np.sqrt(np.sum(Rinv**2, axis=1) * ld(s2))
    # The condition number of the column-scaled weighted regressor: the square root of that of
    # its scaled Gram matrix (columns of R scaled to unit norm have the same singular values).
    norms = np.sqrt(np.sum(R**2, axis=0))
    sv = np.linalg.svd((R / np.where(norms > 0, norms, 1.0)).astype(float), compute_uv=False)
    condition = float(f"{sv[0] / sv[-1]:.6g}") if sv[-1] > 0 else float("inf")
    scale = np.sqrt(ld(s2))
    return (beta.astype(float), std.astype(float), sigma.astype(float), condition,
            (R / scale).astype(float), (c / scale).astype(float))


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
    """[[tr(I)/2 - I, h], [h^T, m]] of one body's 13 parameters (numpy, sympy or cvxpy entries)."""
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = (t[k] for k in range(10))
    half = (ixx + iyy + izz) / 2
    return [[half - ixx, -ixy, -ixz, hx], [-ixy, half - iyy, -iyz, hy],
            [-ixz, -iyz, half - izz, hz], [hx, hy, hz, m]]


def consistency_problem(base: BaseParameters, R: np.ndarray, c: np.ndarray,
                        prior: np.ndarray, n: int, length: float) -> Problem:
    """The problem of the module docstring, its data in extended precision (consistency.py)."""
    ld = np.longdouble
    L = R.astype(ld) @ base.matrix.astype(ld)
    s = scales(prior, n, length)
    weight = np.full(prior.size, HOLD)
    weight[list(base.base)] = 1.0
    D2 = (MU * weight / s**2).astype(ld)
    H = 2 * (L.T @ L + np.diag(D2))
    g = -2 * (L.T @ c.astype(ld) + D2 * prior.astype(ld))
    const = c.astype(ld) @ c.astype(ld) + D2 @ prior.astype(ld) ** 2
    unit = np.eye(10)
    A = np.array([pseudo_inertia(unit[a]) for a in range(10)], dtype=float)  # J is linear
    bodies, positive = [], []
    for i in range(n):
        k = PARAMS_PER_JOINT * i
        Jp = np.array(pseudo_inertia(prior[k:]), dtype=float)
        delta = MARGIN * max(float(np.trace(Jp)), 1e-12)  # trace, not an eigenvalue: no LAPACK
        bodies.append((np.arange(k, k + 10), A, delta))
        positive += [k + 10, k + 11, k + 12]
    return Problem(H, g, const, bodies, positive)


def feasible_start(problem: Problem, prior: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The prior, with positive parameters at 0 moved to 1 % of their scale and a body whose
    pseudo-inertia is not strictly feasible replaced by a sphere of its mass."""
    x = prior.copy()
    for k in problem.positive:
        if not x[k] > 0:
            x[k] = 0.01 * scale[k]
    for idx, _A, _delta in problem.bodies:
        if not problem.feasible_body(x, idx):
            k = idx[0]
            m = max(x[k], scale[k])
            x[idx] = [m, 0, 0, 0, 0.1 * scale[k + 4], 0, 0, 0.1 * scale[k + 4], 0,
                      0.1 * scale[k + 4]]
    return x


def consistent_parameters(base: BaseParameters, R: np.ndarray, c: np.ndarray,
                          prior: np.ndarray, n: int, length: float) -> np.ndarray:
    """The full parameters nearest the data's beta that a real body can have (module doc),
    the same bits on every CPU (consistency.py)."""
    problem = consistency_problem(base, R, c, prior, n, length)
    start = feasible_start(problem, prior, scales(prior, n, length))
    try:
        return problem.solve(start)
    except NotConverged as exc:
        raise ArithmeticError(f"the consistency problem: {exc}") from None


def identify(samples: Samples, regressor: Regressor, base: BaseParameters, prior: np.ndarray,
             length: float, smoothing: float = 0.0,
             max_condition: float = CONDITION_LIMIT) -> Estimate:
    """Weighted least squares, then (if the data are exciting enough to be worth it: the
    caller refuses the estimate otherwise) the physically consistent fit."""
    Wb, y = stacked(samples, regressor, base, smoothing)
    beta, std, sigma, condition, R, c = weighted_least_squares(Wb, y)
    theta = (consistent_parameters(base, R, c, prior, regressor.n, length)
             if condition < max_condition else prior.copy())
    return Estimate(base=base, beta=beta, beta_std=std, sigma_joint=sigma, condition=condition,
                    theta=theta, prior=prior, scale=scales(prior, regressor.n, length),
                    rows=samples.q.shape[0])


def parameter_label(name: str) -> str:
    """`Ixx_3` -> 'Ixx of joint 3' (names from derive/regressor.py)."""
    p, j = name.rsplit("_", 1)
    assert p in PARAMETER_NAMES
    return f"{p} of joint {j}"
