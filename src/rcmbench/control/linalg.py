"""The pseudoinverse every law in rcmbench uses."""

from __future__ import annotations

import numpy as np

PINV_RCOND = 1e-10  # singular values below this fraction of the largest count as zero


def pinv(A: np.ndarray) -> np.ndarray:
    """Moore-Penrose pseudoinverse with a numerical-rank cut-off ``PINV_RCOND`` (no damping).

    The same operations as ``np.linalg.pinv(A, rcond=PINV_RCOND)`` for a real 2-D array, without
    its generic-shape overhead: the results are identical.
    """
    if A.size == 0:
        return np.zeros((A.shape[1], A.shape[0]))
    u, s, vt = np.linalg.svd(A, full_matrices=False)
    large = s > PINV_RCOND * s.max()
    s = np.divide(1, s, where=large, out=s)
    s[~large] = 0
    return vt.T @ (s[:, None] * u.T)
