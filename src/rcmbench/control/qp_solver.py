"""The thin layer over daqp shared by the QP controllers.

daqp solves ``min 1/2 x'Hx + f'x  s.t.  l <= x <= u (simple bounds),  bl <= A x <= bu``; rows
flagged 5 in ``sense`` are equalities. Costs in the paper are written ``x'Wx`` (no 1/2): the
factor 2 is applied here so weights mean what the paper says.
"""

from __future__ import annotations

from functools import lru_cache

import daqp
import numpy as np

EQUALITY = 5


def solve_box_qp(
    H: np.ndarray,
    f: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    A_eq: np.ndarray | None = None,
    b_eq: np.ndarray | None = None,
    A_in: np.ndarray | None = None,
    l_in: np.ndarray | None = None,
    u_in: np.ndarray | None = None,
) -> tuple[np.ndarray | None, int]:
    """``min x'Hx + f'x`` (paper scaling) s.t. box, ``A_eq x = b_eq``, ``l_in <= A_in x <= u_in``.

    Returns ``(x, exitflag)``; ``x`` is None unless daqp reports an optimal solution (flag 1).
    """
    n = H.shape[0]
    m_eq = 0 if A_eq is None else A_eq.shape[0]
    m_in = 0 if A_in is None else A_in.shape[0]
    blocks = [b for b, m in ((A_eq, m_eq), (A_in, m_in)) if m]
    A = (blocks[0] if len(blocks) == 1 else np.vstack(blocks)) if blocks else _EMPTY[n]
    upper = np.concatenate([ub] + ([b_eq] if m_eq else []) + ([u_in] if m_in else []))
    lower = np.concatenate([lb] + ([b_eq] if m_eq else []) + ([l_in] if m_in else []))
    x, _, flag, _ = daqp.solve(
        2.0 * H,
        np.ascontiguousarray(f, dtype=float),
        np.ascontiguousarray(A),
        upper,
        lower,
        _sense(n, m_eq, m_in),
    )
    x = np.asarray(x, dtype=float)
    if flag != 1 or not np.isfinite(x).all():
        return None, int(flag)
    return x, int(flag)


class _Empty(dict):
    def __missing__(self, n):
        self[n] = np.zeros((0, n))
        return self[n]


_EMPTY = _Empty()


@lru_cache(maxsize=64)
def _sense(n: int, m_eq: int, m_in: int) -> np.ndarray:
    """daqp constraint types: n simple bounds, m_eq equalities, m_in inequalities."""
    return np.concatenate((np.zeros(n, dtype=np.intc), np.full(m_eq, EQUALITY, dtype=np.intc), np.zeros(m_in, dtype=np.intc)))


def least_squares_terms(J: np.ndarray, b: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``||J x - b||^2_W = x'(J'WJ)x - 2 (J'Wb)'x + const``: returns ``(J'WJ, -2 J'Wb)``."""
    JW = J.T * w
    return JW @ J, -2.0 * (JW @ b)
