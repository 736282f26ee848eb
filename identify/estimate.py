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
   Each move is measured in the parameter's prior size (3.), which gives an armature or a
   friction the prior leaves at 0 the size of the inertia its joint moves and of the drive
   limit. In `scales`' 1e-3 floors instead, Z1's true armature of 0.87 kg m^2, regrouped
   under a link's inertia, cost 10^7 where the whole misfit is 10^3: the fit halved a base
   parameter the data fix to 2 % (held-out error 28 % of the prior's, not 3 %).
3. A direction of the base parameters the motion barely excites is held at the prior rather
   than refused (a real arm's best excitation often leaves a few: a UR5's reaches a condition
   number of 8e4). The prior is a stated Gaussian one: each base parameter is trusted to
   PRIOR_SPREAD of its typical size (the `prior_sizes` of the full parameters it regroups, summed
   with its coefficients), so the misfit above gains
       sum_k ((beta_k - beta_prior_k) / (PRIOR_SPREAD size_k))^2,
   (rows under R's in the consistency problem). Where the data see a direction well (on
   ETS-MARSE, every one) the term changes nothing measurable; where they do not, it holds the
   direction near the prior instead of letting noise decide. `held_directions` names every
   direction the data determine less than HELD_SHARE of, how much of it the data decided and
   how far, in prior standard deviations, they moved it.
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

WELL_CONDITIONED = 1e4  # of the column-scaled weighted base regressor: above, say what is held
PRIOR_SPREAD = 0.5  # a base parameter's prior standard deviation, of its typical size
DRIVE_SHARE = 0.05  # friction's size where the prior has none, of the drive limit
HELD_SHARE = 0.9  # a direction the data decide less than this share of is reported as held
MU = 1e-6
HOLD = 1e4  # how much harder a non-base parameter is held to its prior
MARGIN = 1e-6  # delta, relative to the trace of the body's prior pseudo-inertia


@dataclass(frozen=True)
class HeldDirection:
    """A direction of the base parameters the data barely see (module docstring, 3.)."""

    share: float  # of the direction the data decide, e / (1 + e) (e: data over prior information)
    moved: float  # identified minus prior along it, in prior standard deviations
    least_squares: float  # the same for the data alone (weighted least squares)
    terms: tuple[tuple[int, float], ...]  # (base index, component), largest first

    def describe(self, expressions: list[str]) -> str:
        combo = " ".join(f"{'-' if c < 0 else '+'} {abs(c):.2f} [{expressions[k]}]"
                         for k, c in self.terms).lstrip("+ ")
        return (f"{combo}: the data decide {self.share:.0%} of it and moved it "
                f"{self.moved:+.2g} prior standard deviations (least squares alone: "
                f"{self.least_squares:+.2g})")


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
    held: tuple[HeldDirection, ...] = ()  # weakest first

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
    return base.columns(samples.regressor(regressor, smoothing)), samples.tau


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
    # The condition number of the column-scaled weighted regressor: the square root of that of
    # its scaled Gram matrix (columns of R scaled to unit norm have the same singular values).
    norms = np.sqrt(np.sum(R**2, axis=0))
    sv = np.linalg.svd((R / np.where(norms > 0, norms, 1.0)).astype(float), compute_uv=False)
    condition = float(f"{sv[0] / sv[-1]:.6g}") if sv[-1] > 0 else float("inf")
    # What the data know: the rows of joint j carry 1 / f_j of a sample's information each,
    # f_j the residual's correlation time in samples (`correlation_factor`), so the standard
    # deviations, the prior's weight and the consistent fit's misfit are those of the
    # independent samples the recording holds, not of its rows.
    weighted = (resid * G[None, :]).astype(float)
    f = np.array([correlation_factor(weighted[:, j]) for j in range(n)], dtype=ld)
    Ri, _, _ = normal_factor((Wb.astype(ld) * (G / np.sqrt(f))[None, :, None]).reshape(N * n, b),
                             rw)
    Ri = Ri / np.sqrt(ld(s2))
    Rinv = np.stack([back_substitute(Ri, e) for e in np.eye(b, dtype=ld)], axis=1)
    std = np.sqrt(np.sum(Rinv**2, axis=1))
    return (beta.astype(float), std.astype(float), sigma.astype(float), condition,
            Ri.astype(float), (Ri @ beta).astype(float))


def correlation_factor(r: np.ndarray) -> float:
    """How many rows one independent sample of the residual r spans: 1 + 2 sum_k rho_k, the
    autocorrelations summed by Geyer's initial positive sequence (pairs rho_2m + rho_2m+1 while
    they are positive), at least 1. White noise gives 1; the wearer's 0.35 Hz disturbance in
    rows at 40 Hz, tens. In extended precision with numpy's own loops (no FFT, no BLAS)."""
    x = r.astype(np.longdouble) - np.mean(r.astype(np.longdouble))
    N = x.size
    var = np.dot(x, x)
    if not var > 0 or N < 4:
        return 1.0
    total = np.longdouble(-1.0)
    for m in range(N // 2 - 1):
        pair = (np.dot(x[:N - 2 * m], x[2 * m:]) + np.dot(x[:N - 2 * m - 1], x[2 * m + 1:])) / var
        if not pair > 0:
            break
        total += 2 * pair
    return float(max(total, 1.0))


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
                        prior: np.ndarray, sizes: np.ndarray,
                        spread: np.ndarray) -> Problem:
    """The problem of the module docstring, its data in extended precision (consistency.py):
    the data's misfit ||R P theta - c||^2, the prior's ||(P theta - P prior) / spread||^2
    (3.) and the tie-breaker, each full parameter's move measured in its `prior_sizes`."""
    ld = np.longdouble
    P = base.matrix.astype(ld)
    L = R.astype(ld) @ P
    Q = P / spread.astype(ld)[:, None]  # the prior's rows
    q = Q @ prior.astype(ld)
    n = prior.size // PARAMS_PER_JOINT
    weight = np.full(prior.size, HOLD)
    weight[list(base.base)] = 1.0
    D2 = (MU * weight / sizes**2).astype(ld)
    H = 2 * (L.T @ L + Q.T @ Q + np.diag(D2))
    g = -2 * (L.T @ c.astype(ld) + Q.T @ q + D2 * prior.astype(ld))
    const = c.astype(ld) @ c.astype(ld) + q @ q + D2 @ prior.astype(ld) ** 2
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
                          prior: np.ndarray, sizes: np.ndarray,
                          spread: np.ndarray) -> np.ndarray:
    """The full parameters nearest the data's beta that a real body can have (module doc),
    the same bits on every CPU (consistency.py)."""
    problem = consistency_problem(base, R, c, prior, sizes, spread)
    start = feasible_start(problem, prior, sizes)
    try:
        return problem.solve(start)
    except NotConverged as exc:
        raise ArithmeticError(f"the consistency problem: {exc}") from None


def own_inertia(regressor: Regressor, prior: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Per joint, the median over the postures q (N, n) of the prior's M0[i, i]: the inertia
    the joint's own drive moves."""
    n, P = regressor.n, q.shape[0]
    qdd = np.tile(np.vstack([np.eye(n), np.zeros((1, n))]), (P, 1))  # unit accelerations, then 0
    Y = regressor(np.repeat(q, n + 1, axis=0), np.zeros((P * (n + 1), n)), qdd)  # one call
    tau = (Y @ prior).reshape(P, n + 1, n)
    inertia = np.diagonal(tau[:, :n] - tau[:, n:], axis1=1, axis2=2)  # gravity removed
    return np.median(inertia, axis=0)


def prior_sizes(model: RobotModel, prior: np.ndarray, length: float,
                inertia: np.ndarray) -> np.ndarray:
    """The typical size of each full parameter the prior's spread is a share of: masses as
    `scales`; inertias and first moments by the body's own (below); an armature the prior
    leaves at 0 (a URDF has none) by the inertia its joint already moves (`own_inertia`):
    holding an unknown one near 0 errs on the side the time-delay estimate survives (it turns
    unstable where the controller's inertia exceeds twice the robot's; an underestimate only
    slows it), and a real drive's armature, large, is plainly seen in the data; friction the
    prior leaves at 0 by DRIVE_SHARE of the drive limit (Coulomb) and of the limit over the
    velocity limit (viscous), where `scales`' 1e-3 floors would hold it at 0."""
    out = scales(prior, model.n, length).reshape(model.n, PARAMS_PER_JOINT).copy()
    th = prior.reshape(model.n, PARAMS_PER_JOINT)
    # a body's own inertia (half the trace of its joint-frame tensor, m r^2 with r its radius
    # of gyration) and m r for its first moments, not the chain's m l^2: a wrist's is 1e-3 of
    # it, and a prior that loose let the data's noise make it ten times heavier
    own = np.maximum(0.5 * (th[:, 4] + th[:, 7] + th[:, 9]), 1e-3 * out[:, 4])
    out[:, 4:10] = own[:, None]
    out[:, 1:4] = np.sqrt(out[:, 0] * own)[:, None]
    tau = np.where(np.isfinite(model.tau_max), model.tau_max, 0.0)
    qd = np.where(np.isfinite(model.qd_max) & (model.qd_max > 0), model.qd_max, 1.0)
    out[:, 10] = np.maximum(th[:, 10], np.maximum(inertia, 1e-12 * out[:, 4]))
    out[:, 11] = np.maximum(np.maximum(th[:, 11], DRIVE_SHARE * tau / qd), out[:, 11])
    out[:, 12] = np.maximum(np.maximum(th[:, 12], DRIVE_SHARE * tau), out[:, 12])
    return out.ravel()


def prior_spread(base: BaseParameters, sizes: np.ndarray) -> np.ndarray:
    """Each base parameter's prior standard deviation (module docstring, 3.)."""
    return PRIOR_SPREAD * (np.abs(base.matrix) @ sizes)


def data_prior_sizes(regressor: Regressor, prior: np.ndarray, length: float,
                     postures: np.ndarray) -> np.ndarray:
    """`prior_sizes` for data at these postures (N, n)."""
    inertia = own_inertia(regressor, prior, postures)
    return prior_sizes(regressor.model, prior, length, inertia)


def data_prior_spread(regressor: Regressor, base: BaseParameters, prior: np.ndarray,
                      length: float, postures: np.ndarray) -> np.ndarray:
    """Each base parameter's prior standard deviation for data at these postures (N, n)."""
    return prior_spread(base, data_prior_sizes(regressor, prior, length, postures))


def held_directions(R: np.ndarray, spread: np.ndarray, beta_prior: np.ndarray,
                    beta_wls: np.ndarray, beta_final: np.ndarray,
                    terms: int = 3) -> tuple[HeldDirection, ...]:
    """The directions the data decide less than HELD_SHARE of: the eigenvectors of the data's
    information in prior standard deviations, S R^T R S (S = diag(spread)), whose eigenvalue e
    gives the share e / (1 + e). Only reported (rounded): nothing written depends on it."""
    F = (R * spread[None, :]).T @ (R * spread[None, :])
    e, V = np.linalg.eigh(F)
    out = []
    for k in np.argsort(e):
        share = float(e[k] / (1 + e[k])) if e[k] > 0 else 0.0
        if not share < HELD_SHARE:
            break
        v = V[:, k] * np.sign(V[np.argmax(np.abs(V[:, k])), k])
        top = np.argsort(-np.abs(v))[:terms]
        prior_at, wls_at, final_at = (float(v @ (b / spread))
                                      for b in (beta_prior, beta_wls, beta_final))
        out.append(HeldDirection(
            share=float(f"{share:.3g}"), moved=float(f"{final_at - prior_at:.3g}"),
            least_squares=float(f"{wls_at - prior_at:.3g}"),
            terms=tuple((int(i), float(f"{v[i]:.3g}")) for i in top if abs(v[i]) >= 0.05)))
    return tuple(out)


def identify(samples: Samples, regressor: Regressor, base: BaseParameters, prior: np.ndarray,
             length: float, smoothing: float = 0.0) -> Estimate:
    """Weighted least squares, the prior's rows (module docstring, 3.), then the physically
    consistent fit."""
    Wb, y = stacked(samples, regressor, base, smoothing)
    beta, std, sigma, condition, R, c = weighted_least_squares(Wb, y)
    scale = scales(prior, regressor.n, length)
    postures = samples.q[np.linspace(0, samples.q.shape[0] - 1, 9).astype(int)]
    sizes = data_prior_sizes(regressor, prior, length, postures)
    spread = prior_spread(base, sizes)
    beta_prior = base.project(prior)
    theta = consistent_parameters(base, R, c, prior, sizes, spread)
    held = held_directions(R, spread, beta_prior, beta, base.project(theta))
    return Estimate(base=base, beta=beta, beta_std=std, sigma_joint=sigma, condition=condition,
                    theta=theta, prior=prior, scale=scale, rows=samples.q.shape[0], held=held)


def parameter_label(name: str) -> str:
    """`Ixx_3` -> 'Ixx of joint 3' (names from derive/regressor.py)."""
    p, j = name.rsplit("_", 1)
    assert p in PARAMETER_NAMES
    return f"{p} of joint {j}"
