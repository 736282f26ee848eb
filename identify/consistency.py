"""The physically consistent fit, solved in extended precision so its digits do not depend on
the BLAS, its thread count or the CPU.

The problem (identify/estimate.py's module docstring) is a convex quadratic over seven 4x4
linear matrix inequalities and a few bounds:

    min  f(theta) = 1/2 theta^T H theta + g^T theta
    s.t. X_i(theta) = J_i(theta) - delta_i 1 > 0  (each body's pseudo-inertia, Wensing's test),
         armature, viscous and Coulomb coefficients > 0.

An SDP solver such as Clarabel solves it, but through LAPACK: on one machine the identified
armatures differed in the fourth digit between OpenBLAS's Haswell and SkylakeX kernels at
default tolerances, and in the seventh at 1e-12. So smcgen solves it with a log-barrier Newton
method (Boyd & Vandenberghe, ch. 11) whose every operation is numpy's long-double arithmetic
(identify/extended.py: its own loops, never BLAS): the same bits on every x86-64 CPU. The
barrier's duality gap at the end is `GAP` in the objective's units (the
misfit in standard deviations squared), and Clarabel's solution is used only as a cross-check
(tests/test_identify.py).
"""

from __future__ import annotations

import numpy as np

from .extended import LD, cholesky, cholesky_solve

GAP = 1e-10  # final m / t: the objective within this of its optimum (units: std^2)
GROWTH = 16.0  # t multiplied per outer iteration
FLOOR_FALL = 2.0  # a full step's least fall of the decrement before it counts as rounding
MAX_NEWTON = 200  # per outer iteration; a well-posed problem takes 5-20
SHIFTS = (1e-18, 1e-16, 1e-14, 1e-12, 1e-10, 1e-8)  # of the unit diagonal, tried in turn


class NotConverged(ArithmeticError):
    """The barrier method could not reach `GAP` (the data or prior are degenerate)."""


class Problem:
    """The quadratic, the bodies' matrix inequalities and the positive parameters."""

    def __init__(self, H: np.ndarray, g: np.ndarray, const: float,
                 bodies: list[tuple[np.ndarray, ...]], positive: list[int]) -> None:
        """f = 1/2 theta^T H theta + g^T theta + const: H (p, p), g (p,); per body (indices
        of its 10 inertial parameters, the (10, 4, 4) matrices A_a with X = sum_a theta_a A_a -
        delta 1, delta); the indices that must be > 0."""
        self.H, self.g, self.const = H.astype(LD), g.astype(LD), LD(const)
        self.bodies = [(idx, A.astype(LD), LD(delta)) for idx, A, delta in bodies]
        self.positive = np.array(positive, dtype=int)
        self.m = 4 * len(bodies) + len(positive)  # the barrier's degree

    def _X(self, theta: np.ndarray, body: tuple) -> np.ndarray:
        idx, A, delta = body
        return np.einsum("a,aij->ij", theta[idx], A) - delta * np.eye(4, dtype=LD)

    def feasible_body(self, theta: np.ndarray, idx: np.ndarray) -> bool:
        body = next(b for b in self.bodies if b[0][0] == idx[0])
        return cholesky(self._X(theta.astype(LD), body)) is not None

    def feasible(self, theta: np.ndarray) -> bool:
        return bool(np.all(theta[self.positive] > 0)) and all(
            cholesky(self._X(theta, b)) is not None for b in self.bodies)

    def barrier(self, theta: np.ndarray) -> LD:
        """-sum log det X_i - sum log theta_k (theta feasible)."""
        out = -np.sum(np.log(theta[self.positive]))
        for b in self.bodies:
            L = cholesky(self._X(theta, b))
            assert L is not None
            out -= 2 * np.sum(np.log(np.diag(L)))
        return out

    def objective(self, theta: np.ndarray) -> LD:
        return LD(0.5) * theta @ (self.H @ theta) + self.g @ theta + self.const

    def newton(self, theta: np.ndarray, t: LD) -> tuple[np.ndarray, LD]:
        """The Newton step of t f + barrier at theta, and the gradient's product with it."""
        grad = t * (self.H @ theta + self.g)
        hess = t * self.H.copy()
        pos = self.positive
        grad[pos] -= 1 / theta[pos]
        hess[pos, pos] += 1 / theta[pos] ** 2
        for b in self.bodies:
            idx, A, _ = b
            L = cholesky(self._X(theta, b))
            assert L is not None
            Xinv = np.stack([cholesky_solve(L, e) for e in np.eye(4, dtype=LD)], axis=1)
            Y = np.einsum("ij,ajk->aik", Xinv, A)  # X^-1 A_a
            grad[idx] -= np.einsum("aii->a", Y)
            hess[np.ix_(idx, idx)] += np.einsum("aij,bji->ab", Y, Y)
        # Scaled to a unit diagonal first: the parameters span five orders of magnitude. Where
        # the data leave directions almost free (a recording filtered at hundreds of Hz, or
        # repeated), t H's condition can pass 1/eps of long double and rounding makes the
        # scaled matrix indefinite: a shift of its diagonal, the smallest that factors, keeps
        # the step a descent direction (damped Newton; convergence is still judged by m / t).
        s = 1 / np.sqrt(np.diag(hess))
        scaled = hess * s[:, None] * s[None, :]
        L = cholesky(scaled)
        for shift in SHIFTS:
            if L is not None:
                break
            L = cholesky(scaled + LD(shift) * np.eye(scaled.shape[0], dtype=LD))
        if L is None:
            raise NotConverged("the Newton system is not positive definite")
        step = -s * cholesky_solve(L, grad * s)
        return step, grad @ step

    def solve(self, start: np.ndarray) -> np.ndarray:
        """The barrier method from a strictly feasible `start`: centring by damped Newton steps
        (t f + barrier is self-concordant, so the step 1 / (1 + lambda) stays feasible and
        needs no line search, whose comparisons of values of size t f would be rounding at
        large t), then full steps once lambda < 1/4, until the decrement stops falling."""
        theta = start.astype(LD)
        if not self.feasible(theta):
            raise NotConverged("the starting point is not strictly feasible")
        t = LD(self.m) / (abs(self.objective(theta)) + 1)
        while True:
            best = None
            for _ in range(MAX_NEWTON):
                step, slope = self.newton(theta, t)
                lam2 = max(-slope, LD(0))
                # A full step (lambda < 1/4) of a self-concordant function leaves at most
                # (lambda / (1 - lambda))^2 <= 0.44 lambda, so lambda^2 falls at least 5-fold:
                # one that falls less than FLOOR_FALL-fold is the Newton system's rounding, not
                # progress (it crept 0.0162 -> 0.0161 over 200 steps on efforts recorded in
                # another unit), and centring has gone as far as this precision allows.
                if lam2 <= LD(1e-24) or (best is not None and lam2 * FLOOR_FALL >= best):
                    break  # converged, or at the rounding floor of the Newton system
                lam = np.sqrt(lam2)
                s = LD(1) if lam < LD(0.25) else 1 / (1 + lam)
                if s == 1:
                    best = lam2
                trial = theta + s * step
                while not self.feasible(trial):  # only through rounding near a boundary
                    s /= 2
                    if s < LD(1e-12):
                        raise NotConverged(f"no feasible Newton step at t = {float(t):.3g}")
                    trial = theta + s * step
                theta = trial
            else:
                raise NotConverged(f"Newton did not converge at t = {float(t):.3g}")
            if self.m / t <= GAP:
                return theta.astype(float)
            t *= LD(GROWTH)
