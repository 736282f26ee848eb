"""Linear algebra in x87 extended precision that never calls BLAS or LAPACK.

Everything identification writes (the regrouping coefficients, the base parameters, the
physically consistent model) is computed here, so its bits do not depend on the OpenBLAS kernel
this CPU selects, its thread count, or numpy's SIMD level: numpy's long-double products and sums
are its own scalar loops, and the factorisations below fix the order of every operation. (A
LAPACK QR or least squares does depend on them: with one or two OpenBLAS threads, or the
Prescott kernel, identified masses differed in the 6th digit.) The 64-bit mantissa (eps 5.4e-20)
also pays for the squared condition number of the normal equations.
"""

from __future__ import annotations

import numpy as np

LD = np.longdouble


def cholesky(A: np.ndarray) -> np.ndarray | None:
    """Lower-triangular L with L L^T = A in A's precision, or None if A is not positive
    definite (numerically)."""
    n = A.shape[0]
    L = np.zeros_like(A)
    for j in range(n):
        d = A[j, j] - np.dot(L[j, :j], L[j, :j])
        if not d > 0:
            return None
        L[j, j] = np.sqrt(d)
        L[j + 1:, j] = (A[j + 1:, j] - L[j + 1:, :j] @ L[j, :j]) / L[j, j]
    return L


def forward_substitute(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """y with L y = b, L lower triangular."""
    y = np.zeros_like(b)
    for i in range(b.shape[0]):
        y[i] = (b[i] - np.dot(L[i, :i], y[:i])) / L[i, i]
    return y


def back_substitute(U: np.ndarray, c: np.ndarray) -> np.ndarray:
    """x with U x = c, U upper triangular."""
    x = np.zeros_like(c)
    for i in range(c.shape[0] - 1, -1, -1):
        x[i] = (c[i] - np.dot(U[i, i + 1:], x[i + 1:])) / U[i, i]
    return x


def cholesky_solve(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with L L^T x = b."""
    return back_substitute(L.T, forward_substitute(L, b))


def normal_factor(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, LD]:
    """(R, c, y^T y) with R^T R = A^T A and R^T c = A^T y (R upper triangular), so that the
    least-squares solution of A x = y is R^-1 c and its residual is y^T y - c^T c. Raises
    ArithmeticError if A's columns are dependent."""
    A = A.astype(LD)
    y = y.astype(LD)
    L = cholesky(A.T @ A)
    if L is None:
        raise ArithmeticError("the base regressor is rank deficient on these data")
    c = forward_substitute(L, A.T @ y)
    return L.T, c, np.dot(y, y)


def least_squares(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X minimising ||A X - B|| column by column, returned as floats (A of full column rank)."""
    A = A.astype(LD)
    L = cholesky(A.T @ A)
    if L is None:
        raise ArithmeticError("the columns are dependent")
    rhs = A.T @ B.astype(LD)
    return np.stack([cholesky_solve(L, rhs[:, k]) for k in range(rhs.shape[1])],
                    axis=1).astype(float)

