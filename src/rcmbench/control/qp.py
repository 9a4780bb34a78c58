"""QP 1 and QP 2 (bounded, through daqp).

QP 1 (Huang 2025): ``min u_dot' W_u u_dot``  s.t. ``J_rcm u_dot = v_rcm,des``,
``J_t u_dot = s_dot_des``, bounds.
QP 2 (Zhou 2025): ``min ||J_t u_dot - s_dot_des||^2_{W_s} + u_dot' W_u u_dot``  s.t.
``J_rcm u_dot = v_rcm,des``, bounds.

When the equalities and the bounds have no common point, daqp reports infeasibility and the
step falls back to the RCM-first hierarchy of :mod:`rcmbench.control.hierarchical`, flagged.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from rcmbench.control.base import Controller, ControlResult, SolveStatus
from rcmbench.control.hierarchical import fallback_outcome, rcm_first_solve
from rcmbench.control.inequality import qp1_inequality_law, qp2_inequality_law
from rcmbench.control.linalg import all_finite, any_nonzero, least_squares_terms, minus_weighted
from rcmbench.control.qp_solver import daqp_rows, doubled_plus_diagonal, solve_qp
from rcmbench.control.rows import on_either_rows
from rcmbench.jit import inline_kernel, kernel


@inline_kernel
def equality_qp(W_u, J_rcm, J_t, v_rcm, sdot, lb, ub, u_pref):
    """daqp arrays of QP 1: ``H = diag(W_u)``, ``f = -2 W_u u_pref`` (the cost
    ``(u_dot - u_pref)' W_u (u_dot - u_pref)``; 0 without a posture task), equalities
    ``[J_rcm; J_t] = [v; s_dot]`` (daqp's Hessian ``2 diag(W_u)``, as
    :func:`~rcmbench.control.qp_solver.daqp_arrays` scales it)."""
    n = W_u.size
    H2 = np.zeros((n, n))
    for i in range(n):
        H2[i, i] = 2.0 * W_u[i]
    A, upper, lower = daqp_rows(lb, ub, J_rcm, v_rcm, v_rcm, J_t, sdot, sdot)
    return H2, minus_weighted(np.zeros(n), W_u, u_pref), A, upper, lower


@inline_kernel
def task_cost_qp(W_u, W_s, J_rcm, J_t, v_rcm, sdot, lb, ub, u_pref):
    """daqp arrays of QP 2: ``H = J_t'W_s J_t + diag(W_u)``, ``f = -2 J_t'W_s s_dot - 2 W_u u_pref``,
    ``J_rcm = v``."""
    H, f = least_squares_terms(J_t, sdot, W_s)
    if any_nonzero(u_pref):
        f = minus_weighted(f, W_u, u_pref)
    A, upper, lower = daqp_rows(lb, ub, J_rcm, v_rcm, v_rcm, np.empty((0, W_u.size)), np.empty(0), np.empty(0))
    return doubled_plus_diagonal(H, W_u), f, A, upper, lower


@inline_kernel
def solve_or_fall_back(arrays, m_eq, J_rcm, J_t, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref):
    """Solve the QP given as daqp arrays; if it fails, the RCM-first hierarchy instead:
    ``(u_dot, exitflag, fallback code, its flag)``, fallback code -1 when the QP itself solved."""
    H2, f, A, upper, lower = arrays
    u, flag = solve_qp(H2, f, A, upper, lower, m_eq)
    if all_finite(u):
        return u, flag, -1, flag
    u, code, fb_flag = rcm_first_solve(J_rcm, J_t, sdot, v_rcm, W_rcm, W_s, W_u, lb, ub, u_pref)
    return u, flag, code, fb_flag


@kernel
def qp1_equality_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """QP 1 with equality RCM rows, or its fallback (:func:`solve_or_fall_back`)."""
    return solve_or_fall_back(equality_qp(W_u, J_rcm, J_t, v_rcm, sdot, lb, ub, u_pref), J_rcm.shape[0] + J_t.shape[0],
                              J_rcm, J_t, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref)


@kernel
def qp2_equality_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """QP 2 with equality RCM rows, or its fallback (:func:`solve_or_fall_back`)."""
    return solve_or_fall_back(task_cost_qp(W_u, W_s, J_rcm, J_t, v_rcm, sdot, lb, ub, u_pref), J_rcm.shape[0],
                              J_rcm, J_t, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref)


qp1_law = on_either_rows("qp1_law", qp1_equality_law, qp1_inequality_law)
qp2_law = on_either_rows("qp2_law", qp2_equality_law, qp2_inequality_law)


@lru_cache(maxsize=1024)
def _fallback(label: str, flag: int, code: int, fb_flag: int) -> tuple[SolveStatus, str]:
    """Status and note of a step whose QP failed (daqp ``flag``) and fell back (``code``, ``fb_flag``)."""
    return fallback_outcome(f"{label} infeasible (daqp exitflag {flag})", code, fb_flag)


class EqualityQp(Controller):
    label = "QP 1"
    enforces = ("rcm", "task")
    serves_posture = True
    bounded = True
    accepts_inequalities = True
    law = staticmethod(qp1_law)

    def result(self, u, flag, code, fb_flag):
        if code < 0:
            return ControlResult(u)
        status, note = _fallback(self.label, flag, code, fb_flag)
        return ControlResult(np.zeros(u.size) if status is SolveStatus.FAILED else u, status, note)


class TaskCostQp(EqualityQp):
    label = "QP 2"
    enforces = ("rcm",)
    serves_posture = True
    law = staticmethod(qp2_law)
