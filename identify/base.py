"""Base parameters: the identifiable combinations of the full parameter vector.

Data never determine all 13 n parameters: some columns of the regressor vanish identically
(link 1's inertia about axes other than its joint's) and others are linear combinations of
earlier ones (a body's mass acts on the joints before it only through its parent's first
moment and inertia). With W the regressor stacked over random states, the base set is found by
an unpivoted Householder QR in the fixed column order (joint 1 first, within a joint the order
of derive/regressor.py): column j is kept when the norm of what is left of it after projection
on the kept columns, |R_jj|, exceeds 1e-8 of its own norm. That greedy choice is then checked
against the numerical rank of the column-scaled W by SVD (the rank-revealing decomposition); a
mismatch is an error, not a guess. The dependent columns are W_d = W_b K (least squares in
extended precision, identify/extended.py, residual checked), so

    tau = W theta = W_b (theta_b + K theta_d) = W_b beta.

K depends on the geometry only. Its entries are printed exactly where a short form reproduces
the float to 1e-12: the model's decimal lengths give decimal products such as d_e^2 = 0.0784,
and a fraction with a denominator up to 1000 is written as one.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from smcgen.derive.regressor import Regressor
from smcgen.derive.robot import RobotModel

from .extended import least_squares

COLUMN_TOL = 1e-8  # relative: what is left of a dependent column is ~1e-15 of it


@dataclass(frozen=True)
class BaseParameters:
    names: tuple[str, ...]  # every full parameter
    base: tuple[int, ...]  # full indices of the kept columns, one per base parameter
    dependent: tuple[int, ...]  # full indices regrouped into the base ones
    zero: tuple[int, ...]  # full indices that do not act on the efforts at all
    K: np.ndarray  # (len(base), len(dependent)): beta = theta[base] + K theta[dependent]

    @property
    def size(self) -> int:
        return len(self.base)

    @property
    def matrix(self) -> np.ndarray:
        """P with beta = P theta."""
        P = np.zeros((len(self.base), len(self.names)))
        P[np.arange(len(self.base)), list(self.base)] = 1.0
        if self.dependent:
            P[:, list(self.dependent)] = self.K
        return P

    def project(self, theta: np.ndarray) -> np.ndarray:
        return self.matrix @ theta

    def columns(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor W_b from the full one (any leading shape)."""
        return Y[..., list(self.base)]

    def expressions(self) -> list[str]:
        """`beta_k = theta + c theta' + ...`, one line per base parameter."""
        out = []
        for k, j in enumerate(self.base):
            terms = [self.names[j]]
            for col, d in enumerate(self.dependent):
                c = self.K[k, col]
                if abs(c) > 1e-12:
                    text = exact_number(abs(c))
                    sign = "-" if c < 0 else "+"
                    terms.append(f"{sign} {self.names[d]}" if text == "1"
                                 else f"{sign} {text} {self.names[d]}")
            out.append(" ".join(terms))
        return out


def exact_number(x: float) -> str:
    """x as written exactly where a short form reproduces it to 1e-12: a decimal of at most 12
    significant digits (the model's lengths and their products), else a fraction with a
    denominator up to 1000; otherwise 12 significant digits, which is then rounded."""
    frac = Fraction(x).limit_denominator(1000)
    d = frac.denominator
    while d % 2 == 0:
        d //= 2
    while d % 5 == 0:
        d //= 5
    if d != 1 and abs(float(frac) - x) <= 1e-12 * max(1.0, abs(x)):
        return f"{frac.numerator}/{frac.denominator}"
    return f"{x:.12g}"


def joint_ranges(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Position limits, +-pi where a joint has none (a continuous joint)."""
    lo, hi = model.q_min, model.q_max
    return np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)


def random_states(model: RobotModel, samples: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Positions uniform within the joint ranges, velocities and accelerations uniform in ±2
    (never zero: sign(qd) must be defined)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(*joint_ranges(model), (samples, model.n))
    qd = rng.uniform(0.1, 2.0, (samples, model.n)) * rng.choice([-1.0, 1.0], (samples, model.n))
    qdd = rng.uniform(-2.0, 2.0, (samples, model.n))
    return q, qd, qdd


def base_parameters(model: RobotModel, regressor: Regressor | None = None,
                    samples: int | None = None) -> BaseParameters:
    regressor = regressor or Regressor(model)
    samples = samples or 30 * model.n
    W = regressor(*random_states(model, samples)).reshape(samples * model.n, -1)
    norms = np.linalg.norm(W, axis=0)
    zero = np.flatnonzero(norms <= 1e-12 * norms.max())
    live = np.flatnonzero(norms > 1e-12 * norms.max())
    scaled = W[:, live] / norms[live]
    R = np.linalg.qr(scaled, mode="r")
    keep = np.abs(np.diag(R)) > COLUMN_TOL
    rank = int(np.linalg.matrix_rank(scaled, tol=COLUMN_TOL * np.sqrt(scaled.shape[0])))
    if int(keep.sum()) != rank:
        raise ArithmeticError(f"{model.name}: the greedy base set ({int(keep.sum())} columns) "
                              f"disagrees with the regressor's rank ({rank})")
    base, dep = live[keep], live[~keep]
    K = np.zeros((base.size, dep.size))
    if dep.size:
        K = least_squares(W[:, base], W[:, dep])  # no LAPACK: K reaches the written model
        residual = np.linalg.norm(W[:, base] @ K - W[:, dep]) / np.linalg.norm(W[:, dep])
        if residual > 1e-9:
            raise ArithmeticError(f"{model.name}: dependent columns not reproduced ({residual:g})")
        K[np.abs(K) < 1e-12 * max(1.0, np.abs(K).max())] = 0.0
    return BaseParameters(names=tuple(regressor.names), base=tuple(int(i) for i in base),
                          dependent=tuple(int(i) for i in dep),
                          zero=tuple(int(i) for i in zero), K=K)
