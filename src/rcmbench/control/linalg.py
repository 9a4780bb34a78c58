"""The pseudoinverse every law in rcmbench uses."""

from __future__ import annotations

import numpy as np

PINV_RCOND = 1e-10  # singular values below this fraction of the largest count as zero


def pinv(A: np.ndarray) -> np.ndarray:
    """Moore-Penrose pseudoinverse with a numerical-rank cut-off ``PINV_RCOND`` (no damping)."""
    return np.linalg.pinv(A, rcond=PINV_RCOND)
