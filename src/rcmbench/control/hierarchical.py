"""QP 3, hierarchical: the RCM first, the visual task in its null space (Colan 2023).

Level 1: ``min ||J_rcm u_dot - v_rcm,des||^2_{W_rcm} + u_dot' W_u u_dot``  s.t. bounds -> u_rcm.
Level 2: ``min ||J_t u_dot - s_dot_des||^2_{W_s} + u_dot' W_u u_dot`` over
``u_dot = u_rcm + N u_t``, ``N = I - J_rcm^+ J_rcm``, s.t. bounds (rows ``lb - u_rcm <= N u_t <=
ub - u_rcm``). Level 2 is always feasible (u_t = 0), so the RCM residual is never worse than
level 1's. A tiny proximal term ``eps ||u_t||^2`` makes u_t unique (N is rank-deficient); eps is
1e-9 times the mean of the non-zero diagonal of level 2's Hessian.

The same two levels are the fallback of QP 1 and QP 2 when their equalities cannot all hold
within the bounds: the RCM before the task before effort.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from rcmbench.control.base import (
    LEVEL1_FAILED,
    LEVEL2_FAILED,
    LEVEL_OK,
    Controller,
    ControlProblem,
    ControlResult,
    SolveStatus,
)
from rcmbench.control.inequality import inequality_rcm_first
from rcmbench.control.linalg import (
    add_diagonal,
    add_identity,
    all_finite,
    any_nonzero,
    identity_minus,
    pinv,
    weighted_transpose,
)
from rcmbench.control.qp_solver import daqp_rows, solve_qp, tracking_cost
from rcmbench.control.rows import on_either_rows

PROXIMAL = 1e-9  # relative weight of ||u_t||^2 in level 2


def rcm_level(J_rcm, v_rcm, W_rcm, W_u, lb, ub, u_pref):
    """daqp arrays of level 1: the cost ``||J_rcm u_dot - v||^2_{W_rcm} + (u_dot - u_pref)' W_u
    (u_dot - u_pref)`` (:func:`~rcmbench.control.qp_solver.tracking_cost`), the box."""
    H2, f = tracking_cost(J_rcm, v_rcm, W_rcm, W_u, u_pref)
    none2, none1 = J_rcm[:0], v_rcm[:0]  # no rows (views: nothing allocated)
    A, upper, lower = daqp_rows(lb, ub, none2, none1, none1, none2, none1, none1)
    return H2, f, A, upper, lower


def positive_diagonal_mean(H):
    """Mean of H's positive diagonal entries (0 when none)."""
    n = H.shape[0]
    pos = np.empty(n)
    k = 0
    for i in range(n):
        if H[i, i] > 0.0:
            pos[k] = H[i, i]
            k += 1
    return np.sum(pos[:k]) / k if k else 0.0


def null_space_arrays(H2, f2, N, lb, ub, u_rcm):
    """daqp arrays of level 2 for free ``u_t`` and rows ``lb - u_rcm <= N u_t <= ub - u_rcm``: what
    ``daqp_arrays(H2, f2, -inf, inf, [], [], N, lb - u_rcm, ub - u_rcm)`` gives, without its
    temporaries. ``H2`` and ``f2`` are the caller's temporaries and become daqp's (H2 scaled by 2)."""
    n, m = H2.shape[0], N.shape[0]
    A = np.empty((m, n))
    upper = np.empty(n + m)
    lower = np.empty(n + m)
    for i in range(n):
        for j in range(n):
            H2[i, j] = 2.0 * H2[i, j]
        upper[i], lower[i] = np.inf, -np.inf
    for i in range(m):
        for j in range(n):
            A[i, j] = N[i, j]
        upper[n + i] = ub[i] - u_rcm[i]
        lower[n + i] = lb[i] - u_rcm[i]
    return H2, f2, A, upper, lower


def task_level(J_rcm, J_t, sdot, W_s, W_u, lb, ub, u_rcm, u_pref):
    """Null-space projector ``N = I - J_rcm^+ J_rcm`` and the daqp arrays of level 2 in u_t:
    ``H2 = N'(J_t'W_s J_t + W_u)N + eps I``, ``f2 = 2 N'(J_t'W_s r + W_u (u_rcm - u_pref))``, ``r = J_t u_rcm - s_dot``,
    rows ``lb - u_rcm <= N u_t <= ub - u_rcm``; eps = PROXIMAL x mean of H2's positive diagonal
    (the variables the task can move: a locked bending angle has an all-zero column)."""
    n = W_u.size
    if J_rcm.shape[0]:
        N = identity_minus(np.dot(pinv(J_rcm), J_rcm))
    else:
        N = np.eye(n)
    JW = weighted_transpose(J_t, W_s)
    H = add_diagonal(np.dot(JW, J_t), W_u)
    r = np.dot(J_t, u_rcm)
    r -= sdot
    H2 = np.dot(np.dot(N.T, H), N)
    H2 = add_identity(H2, PROXIMAL * max(positive_diagonal_mean(H2), 1e-12))
    g = np.dot(JW, r)
    g += np.dot(np.diag(W_u), u_rcm - u_pref if any_nonzero(u_pref) else u_rcm)
    f2 = np.dot((2.0 * N).T, g)  # numpy's 2.0 * N.T, same layout
    return N, null_space_arrays(H2, f2, N, lb, ub, u_rcm)


def rcm_first_solve(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref):
    """Both levels: ``(u_dot, code, exitflag)`` with code LEVEL_OK, LEVEL1_FAILED (u_dot = 0) or
    LEVEL2_FAILED (u_dot = u_rcm, the RCM level's solution); exitflag of the failing level.
    ``u_pref``: the preferred velocity of a posture task in both levels' effort term (zeros: none)."""
    n = W_u.size
    if J_rcm.shape[0]:
        H2, f, A, upper, lower = rcm_level(J_rcm, v_rcm, W_rcm, W_u, lb, ub, u_pref)
        u_rcm, flag = solve_qp(H2, f, A, upper, lower, 0)
        if not all_finite(u_rcm):
            return np.zeros(n), LEVEL1_FAILED, flag
    else:
        u_rcm = np.zeros(n)
    N, (H2, f, A, upper, lower) = task_level(J_rcm, J_t, sdot, W_s, W_u, lb, ub, u_rcm, u_pref)
    u_t, flag = solve_qp(H2, f, A, upper, lower, 0)
    if not all_finite(u_t):
        return u_rcm, LEVEL2_FAILED, flag
    return u_rcm + np.dot(N, u_t), LEVEL_OK, flag



def level_note(code: int, flag: int) -> str:
    """What went wrong in :func:`rcm_first_solve` (empty when both levels solved)."""
    if code == LEVEL1_FAILED:
        return f"level 1 failed (daqp exitflag {flag})"
    if code == LEVEL2_FAILED:
        return f"level 2 failed (daqp exitflag {flag}); RCM level only"
    if code == LEVEL_OK:
        return ""
    raise ValueError(f"outcome code {code} is not one of the RCM-first hierarchy's (LEVEL_OK {LEVEL_OK}, "
                     f"LEVEL1_FAILED {LEVEL1_FAILED}, LEVEL2_FAILED {LEVEL2_FAILED})")


def rcm_first(p: ControlProblem) -> tuple[np.ndarray | None, str]:
    """Solve the two levels; returns ``(u_dot, note)`` with u_dot None if level 1 fails."""
    u, code, flag = rcm_first_solve(p.J_t, p.J_rcm, p.sdot_des, p.v_rcm_des, p.lb, p.ub, p.W_u, p.W_s, p.W_rcm,
                                    p.preferred())
    return (None if code == LEVEL1_FAILED else u), level_note(code, flag)


def qp3_equality_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """Both levels (:func:`rcm_first_solve`), for equality RCM rows."""
    u, code, flag = rcm_first_solve(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref)
    return u, flag, code, flag


def qp3_inequality_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """The same hierarchy for inequality RCM rows, the rows' least violation as level 1
    (:func:`rcmbench.control.inequality.inequality_rcm_first`)."""
    u, code, flag = inequality_rcm_first(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref)
    return u, flag, code, flag


qp3_law = on_either_rows("qp3_law", qp3_equality_law, qp3_inequality_law)


class HierarchicalQp(Controller):
    label = "QP 3"
    enforces = ()
    serves_posture = True
    bounded = True
    accepts_inequalities = True
    law = staticmethod(qp3_law)

    def result(self, u, flag, code, fb_flag):
        if code == LEVEL_OK:
            return ControlResult(u)
        note = level_note(code, flag)
        if code == LEVEL1_FAILED:
            return ControlResult(np.zeros(u.size), SolveStatus.FAILED, note)
        return ControlResult(u, SolveStatus.FALLBACK if note else SolveStatus.OK, note)


@lru_cache(maxsize=1024)
def fallback_outcome(why: str, code: int, flag: int) -> tuple[SolveStatus, str]:
    """Status and note of the documented fallback of QP 1 and QP 2, the hierarchy RCM > task >
    effort (QP 3), from :func:`rcm_first_solve`'s code and flag; ``why`` says why the controller's
    own QP failed; u_dot is 0 when the status is FAILED (even level 1 failed). (Cached: a run that
    falls back every step formats each note once.)"""
    note = level_note(code, flag)
    if code == LEVEL1_FAILED:
        return SolveStatus.FAILED, f"{why}; fallback {note}; holding still"
    return SolveStatus.FALLBACK, f"{why}; RCM-first fallback" + (f" ({note})" if note else "")
