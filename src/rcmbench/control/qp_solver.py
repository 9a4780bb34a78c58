"""daqp, through its Python API (``daqp.solve``): the QP solver of the bundled laws' Python forms.

daqp solves ``min 1/2 x'Hx + f'x  s.t.  l <= x <= u (simple bounds),  bl <= A x <= bu``; rows
flagged 5 in ``sense`` are equalities. Costs in the paper are written ``x'Wx`` (no 1/2): the
factor 2 is applied here so weights mean what the paper says. The engine calls daqp's C API
(``daqp_quadprog``, cpp/src/qp.cpp) with the same default settings; these Python forms are the
independent reference its QP laws are tested against.
"""

from __future__ import annotations

import numpy as np

from rcmbench.control.linalg import any_nonzero, least_squares_terms, minus_weighted

EQUALITY = 5


def solve_qp(H2, f, A, upper, lower, m_eq):
    """daqp on ``min 1/2 x'H2 x + f'x`` s.t. the first ``n`` rows of upper/lower as simple bounds
    and ``lower[n:] <= A x <= upper[n:]``, the first ``m_eq`` of those rows equalities.

    Returns ``(x, exitflag)``; x is NaN unless daqp reports an optimal solution (flag 1) with
    finite entries."""
    import daqp

    n, m = H2.shape[0], upper.size
    sense = np.zeros(m, dtype=np.intc)
    sense[m - A.shape[0] : m - A.shape[0] + m_eq] = EQUALITY
    x, _, flag, _ = daqp.solve(np.ascontiguousarray(H2, dtype=float), np.ascontiguousarray(f, dtype=float),
                               np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(upper, dtype=float),
                               np.ascontiguousarray(lower, dtype=float), sense)
    x = np.array(x, dtype=float).reshape(n)
    if flag != 1 or not np.isfinite(x).all():
        x[:] = np.nan
    return x, int(flag)


def daqp_arrays(H, f, lb, ub, A_eq, b_eq, A_in, l_in, u_in):
    """``(2H, f, [A_eq; A_in], [ub; b_eq; u_in], [lb; b_eq; l_in])``: daqp's problem for
    ``min x'Hx + f'x`` (paper scaling) s.t. the box, ``A_eq x = b_eq``, ``l_in <= A_in x <= u_in``."""
    n = H.shape[0]
    H2 = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            H2[i, j] = 2.0 * H[i, j]
    A, upper, lower = daqp_rows(lb, ub, A_eq, b_eq, b_eq, A_in, l_in, u_in)
    return H2, f.copy(), A, upper, lower


def daqp_rows(lb, ub, A1, l1, u1, A2, l2, u2):
    """daqp's constraint arrays for the box ``lb <= x <= ub`` and the rows ``l1 <= A1 x <= u1``,
    ``l2 <= A2 x <= u2`` (equalities: the same vector as both bounds; either block may have no
    rows): ``(A, upper, lower) = ([A1; A2], [ub; u1; u2], [lb; l1; l2])``."""
    n, m1, m2 = lb.size, A1.shape[0], A2.shape[0]
    A = np.empty((m1 + m2, n))
    upper = np.empty(n + m1 + m2)
    lower = np.empty(n + m1 + m2)
    for i in range(n):
        upper[i], lower[i] = ub[i], lb[i]
    for i in range(m1):
        for j in range(n):
            A[i, j] = A1[i, j]
        upper[n + i], lower[n + i] = u1[i], l1[i]
    for i in range(m2):
        for j in range(n):
            A[m1 + i, j] = A2[i, j]
        upper[n + m1 + i], lower[n + m1 + i] = u2[i], l2[i]
    return A, upper, lower


def doubled_plus_diagonal(H, d):
    """``2 (H + diag(d))`` written into H (a temporary of the caller's): the paper's ``x'(H + W)x``
    in daqp's ``1/2 x'H2 x`` scaling, with numpy's operations (``H + np.diag(d)``, then ``2.0 *``)."""
    n = H.shape[0]
    for i in range(n):
        for j in range(n):
            H[i, j] = 2.0 * (H[i, j] + (d[i] if i == j else 0.0))
    return H


def effort_cost(W_u, u_pref):
    """daqp's ``(H2, f)`` of the cost ``(x - u_pref)' W_u (x - u_pref)``: ``(2 diag(W_u), -2 W_u u_pref)``."""
    n = W_u.size
    H2 = np.zeros((n, n))
    for i in range(n):
        H2[i, i] = 2.0 * W_u[i]
    return H2, minus_weighted(np.zeros(n), W_u, u_pref)


def tracking_cost(J, b, w, W_u, u_pref):
    """daqp's ``(H2, f)`` of the cost ``||J x - b||^2_w + (x - u_pref)' W_u (x - u_pref)``:
    ``(2 (J'WJ + W_u), -2 J'Wb - 2 W_u u_pref)``."""
    H, f = least_squares_terms(J, b, w)
    if any_nonzero(u_pref):
        f = minus_weighted(f, W_u, u_pref)
    return doubled_plus_diagonal(H, W_u), f
