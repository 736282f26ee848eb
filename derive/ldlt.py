"""An unrolled LDL^T factorisation of a symmetric positive definite matrix, for the free
acceleration f = M0^-1 (-C0 qd - G0), its derivative (derive/dynamics.py) and the plant's
forward dynamics (derive/plant.py): never an explicit inverse, and the factors are shared by
every solve with the same matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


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
