"""The thin layer over daqp shared by the QP controllers.

daqp solves ``min 1/2 x'Hx + f'x  s.t.  l <= x <= u (simple bounds),  bl <= A x <= bu``; rows
flagged 5 in ``sense`` are equalities. Costs in the paper are written ``x'Wx`` (no 1/2): the
factor 2 is applied here so weights mean what the paper says.
"""

from __future__ import annotations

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
    rows, upper, lower, sense = [], [ub], [lb], [np.zeros(n, dtype=np.intc)]
    if A_eq is not None and A_eq.shape[0]:
        rows.append(A_eq)
        upper.append(b_eq)
        lower.append(b_eq)
        sense.append(np.full(A_eq.shape[0], EQUALITY, dtype=np.intc))
    if A_in is not None and A_in.shape[0]:
        rows.append(A_in)
        upper.append(u_in)
        lower.append(l_in)
        sense.append(np.zeros(A_in.shape[0], dtype=np.intc))
    A = np.ascontiguousarray(np.vstack(rows)) if rows else np.zeros((0, n))
    x, _, flag, _ = daqp.solve(
        np.ascontiguousarray(2.0 * H),
        np.ascontiguousarray(f, dtype=float),
        A,
        np.ascontiguousarray(np.concatenate(upper), dtype=float),
        np.ascontiguousarray(np.concatenate(lower), dtype=float),
        np.concatenate(sense).astype(np.intc),
    )
    x = np.asarray(x, dtype=float)
    if flag != 1 or not np.all(np.isfinite(x)):
        return None, int(flag)
    return x, int(flag)


def least_squares_terms(J: np.ndarray, b: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``||J x - b||^2_W = x'(J'WJ)x - 2 (J'Wb)'x + const``: returns ``(J'WJ, -2 J'Wb)``."""
    JW = J.T * w
    return JW @ J, -2.0 * (JW @ b)
