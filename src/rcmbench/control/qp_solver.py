"""The thin layer over daqp shared by the QP controllers.

daqp solves ``min 1/2 x'Hx + f'x  s.t.  l <= x <= u (simple bounds),  bl <= A x <= bu``; rows
flagged 5 in ``sense`` are equalities. Costs in the paper are written ``x'Wx`` (no 1/2): the
factor 2 is applied here so weights mean what the paper says. The arrays daqp takes are built
by one compiled call (:func:`daqp_arrays`); daqp itself is called from Python.
"""

from __future__ import annotations

from functools import lru_cache

import daqp
import numpy as np

from rcmbench.control.linalg import all_finite
from rcmbench.jit import kernel

EQUALITY = 5


@kernel
def daqp_arrays(H, f, lb, ub, A_eq, b_eq, A_in, l_in, u_in):
    """``(2H, f, [A_eq; A_in], [ub; b_eq; u_in], [lb; b_eq; l_in])``: daqp's problem for
    ``min x'Hx + f'x`` (paper scaling) s.t. the box, ``A_eq x = b_eq``, ``l_in <= A_in x <= u_in``."""
    A = np.concatenate((A_eq, A_in))
    upper = np.concatenate((ub, b_eq, u_in))
    lower = np.concatenate((lb, b_eq, l_in))
    return 2.0 * H, f.copy(), A, upper, lower


def daqp_solve(H2, f, A, upper, lower, m_eq: int) -> tuple[np.ndarray | None, int]:
    """daqp on arrays from :func:`daqp_arrays` with the first ``m_eq`` general rows equalities.

    Returns ``(x, exitflag)``; ``x`` is None unless daqp reports an optimal solution (flag 1)."""
    n = H2.shape[0]
    x, _, flag, _ = daqp.solve(H2, f, A, upper, lower, _sense(n, m_eq, A.shape[0] - m_eq))
    if flag != 1 or not all_finite(x):
        return None, int(flag)
    return x, int(flag)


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
    none_A, none_b = _EMPTY[n], _EMPTY_B
    A_eq, b_eq = (none_A, none_b) if A_eq is None else (A_eq, b_eq)
    A_in, l_in, u_in = (none_A, none_b, none_b) if A_in is None else (A_in, l_in, u_in)
    arrays = daqp_arrays(_f64(H), _f64(f), _f64(lb), _f64(ub), _f64(A_eq), _f64(b_eq), _f64(A_in), _f64(l_in), _f64(u_in))
    return daqp_solve(*arrays, A_eq.shape[0])


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


class _Empty(dict):
    def __missing__(self, n):
        self[n] = np.zeros((0, n))
        return self[n]


_EMPTY = _Empty()
_EMPTY_B = np.zeros(0)


@lru_cache(maxsize=64)
def _sense(n: int, m_eq: int, m_in: int) -> np.ndarray:
    """daqp constraint types: n simple bounds, m_eq equalities, m_in inequalities."""
    return np.concatenate((np.zeros(n, dtype=np.intc), np.full(m_eq, EQUALITY, dtype=np.intc), np.zeros(m_in, dtype=np.intc)))
