"""QP 1-3 with inequality RCM rows ``J_rcm u_dot <= h`` (a model with ``inequality = True``: the VFI).

- QP 1: ``min (u_dot - u_pref)' W_u (u_dot - u_pref)`` s.t. ``J_t u_dot = s_dot_des``,
  ``J_rcm u_dot <= h``, bounds.
- QP 2: ``min ||J_t u_dot - s_dot_des||^2_{W_s} + (u_dot - u_pref)' W_u (u_dot - u_pref)`` s.t.
  ``J_rcm u_dot <= h``, bounds.
- QP 3, and the fallback of QP 1 and QP 2 when theirs is infeasible, the same hierarchy as for
  equalities (the RCM before the task): level 1, the rows' least violation,
  ``min w' W_rcm w + (u_dot - u_pref)' W_u (u_dot - u_pref)`` over ``(u_dot, w)``, ``w >= 0``, s.t.
  ``J_rcm u_dot - w <= h``, bounds -> ``w*``; level 2, QP 2 with the rows ``J_rcm u_dot <= h + w*``
  (feasible: level 1's ``u_dot`` satisfies them). ``w* = 0`` whenever the rows can hold.

Returns follow the equality laws: ``(u_dot, exitflag, fallback code, its flag)`` and
``(u_dot, level code, exitflag)`` for the hierarchy (codes of :mod:`rcmbench.control.base`).
"""

from __future__ import annotations

import numpy as np

from rcmbench.control.base import LEVEL1_FAILED, LEVEL2_FAILED, LEVEL_OK
from rcmbench.control.fallback import with_fallback
from rcmbench.control.linalg import all_finite
from rcmbench.control.qp_solver import daqp_rows, effort_cost, solve_qp, tracking_cost


def task_rows_qp(J_t, J_rcm, sdot, h, lb, ub, W_u, W_s, u_pref):
    """daqp arrays of QP 2 (:func:`~rcmbench.control.qp_solver.tracking_cost`) with the rows
    ``J_rcm u_dot <= h`` (no equalities)."""
    H2, f = tracking_cost(J_t, sdot, W_s, W_u, u_pref)
    n = W_u.size
    A, upper, lower = daqp_rows(lb, ub, J_rcm, np.full(h.size, -np.inf), h, np.empty((0, n)), np.empty(0), np.empty(0))
    return H2, f, A, upper, lower, 0


def task_qp_under_rows(J_t, J_rcm, sdot, h, lb, ub, W_u, W_s, u_pref):
    """QP 2 with the rows ``J_rcm u_dot <= h``: ``(u_dot, exitflag)`` (NaN when daqp fails)."""
    H2, f, A, upper, lower, m_eq = task_rows_qp(J_t, J_rcm, sdot, h, lb, ub, W_u, W_s, u_pref)
    return solve_qp(H2, f, A, upper, lower, m_eq)


def inequality_rcm_first(J_t, J_rcm, sdot, h, lb, ub, W_u, W_s, W_rcm, u_pref):
    """The two levels (module docstring): ``(u_dot, code, exitflag)``; code LEVEL_OK,
    LEVEL1_FAILED (u_dot = 0) or LEVEL2_FAILED (u_dot = level 1's)."""
    n, m = W_u.size, J_rcm.shape[0]
    w = np.zeros(m)
    u1 = np.zeros(n)
    if m:
        H2 = np.zeros((n + m, n + m))
        f = np.zeros(n + m)
        lo, hi = np.empty(n + m), np.empty(n + m)
        A = np.zeros((m, n + m))
        for i in range(n):
            H2[i, i] = 2.0 * W_u[i]
            f[i] = -2.0 * W_u[i] * u_pref[i]
            lo[i], hi[i] = lb[i], ub[i]
        for j in range(m):
            H2[n + j, n + j] = 2.0 * W_rcm[j]
            lo[n + j], hi[n + j] = 0.0, np.inf
            for i in range(n):
                A[j, i] = J_rcm[j, i]
            A[j, n + j] = -1.0
        A, upper, lower = daqp_rows(lo, hi, A, np.full(m, -np.inf), h, np.empty((0, n + m)), np.empty(0), np.empty(0))
        x, flag = solve_qp(H2, f, A, upper, lower, 0)
        if not all_finite(x):
            return np.zeros(n), LEVEL1_FAILED, flag
        u1 = x[:n].copy()
        for j in range(m):
            w[j] = max(x[n + j], 0.0)
    u, flag = task_qp_under_rows(J_t, J_rcm, sdot, h + w, lb, ub, W_u, W_s, u_pref)
    if not all_finite(u):
        return u1, LEVEL2_FAILED, flag
    return u, LEVEL_OK, flag


def task_equality_rows_qp(J_t, J_rcm, sdot, h, lb, ub, W_u, W_s, u_pref):
    """daqp arrays of QP 1 with inequality rows: the cost of
    :func:`~rcmbench.control.qp_solver.effort_cost`, the equalities ``J_t u_dot = s_dot`` (its first
    rows) and the rows ``J_rcm u_dot <= h``."""
    H2, f = effort_cost(W_u, u_pref)
    A, upper, lower = daqp_rows(lb, ub, J_t, sdot, sdot, J_rcm, np.full(h.size, -np.inf), h)
    return H2, f, A, upper, lower, J_t.shape[0]


# the law signature of :class:`~rcmbench.control.base.Controller`; QP 1's and QP 2's forms for ``<=`` rows
qp1_inequality_law = with_fallback("qp1_inequality_law", task_equality_rows_qp, inequality_rcm_first)
qp2_inequality_law = with_fallback("qp2_inequality_law", task_rows_qp, inequality_rcm_first)
