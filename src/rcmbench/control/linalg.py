"""The linear algebra the bundled laws' Python forms use (plain numpy: the engine's independent
reference, and what a plug-in law may build on).

Products go through BLAS (``np.dot``) and decompositions through ``np.linalg`` (LAPACK); the helpers
are whole-array numpy operations (they were element loops for numba, which compiled them).
"""

from __future__ import annotations

import numpy as np


PINV_RCOND = 1e-10  # singular values below this fraction of the largest count as zero


def pinv(A):
    """Moore-Penrose pseudoinverse with a numerical-rank cut-off ``PINV_RCOND`` (no damping):
    ``np.linalg.pinv(A, rcond=PINV_RCOND)``, singular values below the cut-off treated as zero
    (NaN for a non-finite A)."""
    m, n = A.shape
    if m == 0 or n == 0:
        return np.zeros((n, m))
    if not all_finite(A):  # LAPACK's SVD raises on NaN; a non-finite problem gives a non-finite command
        return np.full((n, m), np.nan)
    # np.linalg.pinv's own steps for one real matrix, without its generic-shape overhead (half its 40 us on
    # 6 x 6): the same operations in the same order, so the same result to the bit
    u, s, vt = np.linalg.svd(A, full_matrices=False)
    large = s > PINV_RCOND * s.max()
    s = np.divide(1.0, s, where=large, out=s)
    s[~large] = 0.0
    return np.ascontiguousarray(np.matmul(vt.T, s[:, None] * u.T))


def add_diagonal(H, d):
    """``H + np.diag(d)``, written into H (a temporary of the caller's) and returned: every entry
    gets ``H_ij + D_ij``, zeros added off the diagonal as numpy does (-0.0 becomes +0.0)."""
    H += np.diag(d)
    return H


def add_identity(H, c):
    """``H + c * np.eye(n)`` for a finite c > 0 (``c * 0.0`` is +0.0, added off the diagonal),
    written into H (a temporary of the caller's) and returned."""
    H += c * np.eye(*H.shape)
    return H


def identity_minus(M):
    """``np.eye(n) - M`` for a square M, written into M (a temporary of the caller's) and returned."""
    return np.subtract(np.eye(M.shape[0]), M, out=M)


def all_finite(x):
    """Every entry finite (no NaN, no inf)."""
    return bool(np.isfinite(x).all())


def any_nonzero(x):
    """Some entry of x is not zero (a posture task is on)."""
    return bool(np.any(x))


def minus_weighted(f, w, u):
    """``f - 2 diag(w) u``, written into f (a temporary of the caller's): the linear term a
    preferred velocity adds to a cost ``(x - u)' W (x - u)``."""
    f -= 2.0 * w * u
    return f


def least_squares_terms(J, b, w):
    """``||J x - b||^2_W = x'(J'WJ)x - 2 (J'Wb)'x + const``: returns ``(J'WJ, -2 J'Wb)``."""
    JW = weighted_transpose(J, w)
    f = np.dot(JW, b)
    f *= -2.0
    return np.dot(JW, J), f


def weighted_transpose(J, w):
    """``J' diag(w)``, as a column-major (transposed) view (no copy)."""
    return (J * w.reshape(-1, 1)).T


def singular_values(A):
    """Singular values of A, largest first (``np.linalg.svd``; NaN for a non-finite A)."""
    k = min(A.shape)
    if k == 0:
        return np.empty(0)
    if not all_finite(A):
        return np.full(k, np.nan)
    return np.linalg.svd(np.ascontiguousarray(A), False)[1]
