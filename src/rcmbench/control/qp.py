"""QP 1 and QP 2 (bounded, through daqp).

QP 1 (Huang 2025): ``min u_dot' W_u u_dot``  s.t. ``J_rcm u_dot = v_rcm,des``,
``J_t u_dot = s_dot_des``, bounds.
QP 2 (Zhou 2025): ``min ||J_t u_dot - s_dot_des||^2_{W_s} + u_dot' W_u u_dot``  s.t.
``J_rcm u_dot = v_rcm,des``, bounds.

When the equalities and the bounds have no common point, daqp reports infeasibility and the
step falls back to the RCM-first hierarchy of :mod:`rcmbench.control.hierarchical`, flagged.
"""

from __future__ import annotations

import numpy as np

from rcmbench.control.base import ControlProblem, ControlResult, Controller
from rcmbench.control.hierarchical import fallback
from rcmbench.control.qp_solver import least_squares_terms, solve_box_qp


class EqualityQp(Controller):
    label = "QP 1"
    bounded = True

    def solve(self, p: ControlProblem) -> ControlResult:
        A = np.vstack((p.J_rcm, p.J_t))
        b = np.concatenate((p.v_rcm_des, p.sdot_des))
        u, flag = solve_box_qp(np.diag(p.W_u), np.zeros(p.n_u), p.lb, p.ub, A_eq=A, b_eq=b)
        if u is None:
            return fallback(p, f"QP 1 infeasible (daqp exitflag {flag})")
        return ControlResult(u)


class TaskCostQp(Controller):
    label = "QP 2"
    bounded = True

    def solve(self, p: ControlProblem) -> ControlResult:
        H, f = least_squares_terms(p.J_t, p.sdot_des, p.W_s)
        u, flag = solve_box_qp(H + np.diag(p.W_u), f, p.lb, p.ub, A_eq=p.J_rcm, b_eq=p.v_rcm_des)
        if u is None:
            return fallback(p, f"QP 2 infeasible (daqp exitflag {flag})")
        return ControlResult(u)
