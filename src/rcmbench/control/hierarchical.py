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

import numpy as np

from rcmbench.control.base import ControlProblem, ControlResult, Controller, SolveStatus
from rcmbench.control.linalg import pinv
from rcmbench.control.qp_solver import least_squares_terms, solve_box_qp

PROXIMAL = 1e-9  # relative weight of ||u_t||^2 in level 2


def rcm_first(p: ControlProblem) -> tuple[np.ndarray | None, str]:
    """Solve the two levels; returns ``(u_dot, note)`` with u_dot None if level 1 fails."""
    n = p.n_u
    W_u = np.diag(p.W_u)
    if p.J_rcm.shape[0]:
        H1, f1 = least_squares_terms(p.J_rcm, p.v_rcm_des, p.W_rcm)
        u_rcm, flag = solve_box_qp(H1 + W_u, f1, p.lb, p.ub)
        if u_rcm is None:
            return None, f"level 1 failed (daqp exitflag {flag})"
        N = np.eye(n) - pinv(p.J_rcm) @ p.J_rcm
    else:
        u_rcm, N = np.zeros(n), np.eye(n)
    # cost in u_dot = u_rcm + N u_t, written in u_t
    JW = p.J_t.T * p.W_s
    H = JW @ p.J_t + W_u
    r = p.J_t @ u_rcm - p.sdot_des
    H2 = N.T @ H @ N
    d = np.diag(H2)
    active = d > 0.0  # variables the task can move (a locked bending angle has an all-zero column)
    H2 += PROXIMAL * max(float(d[active].mean()) if active.any() else 0.0, 1e-12) * np.eye(n)
    f2 = 2.0 * N.T @ (JW @ r + W_u @ u_rcm)
    free = np.full(n, np.inf)
    u_t, flag = solve_box_qp(H2, f2, -free, free, A_in=N, l_in=p.lb - u_rcm, u_in=p.ub - u_rcm)
    if u_t is None:
        return u_rcm, f"level 2 failed (daqp exitflag {flag}); RCM level only"
    return u_rcm + N @ u_t, ""


class HierarchicalQp(Controller):
    label = "QP 3"
    bounded = True

    def solve(self, p: ControlProblem) -> ControlResult:
        u, note = rcm_first(p)
        if u is None:
            return ControlResult(np.zeros(p.n_u), SolveStatus.FAILED, note)
        return ControlResult(u, SolveStatus.FALLBACK if note else SolveStatus.OK, note)


def fallback(p: ControlProblem, why: str) -> ControlResult:
    """The documented fallback of QP 1 and QP 2: the hierarchy RCM > task > effort (QP 3)."""
    u, note = rcm_first(p)
    if u is None:
        return ControlResult(np.zeros(p.n_u), SolveStatus.FAILED, f"{why}; fallback {note}; holding still")
    return ControlResult(u, SolveStatus.FALLBACK, f"{why}; RCM-first fallback" + (f" ({note})" if note else ""))
