"""QP 1 and QP 2 (bounded, through daqp).

QP 1 (Huang 2025): ``min (u_dot - u_pref)' W_u (u_dot - u_pref)``  s.t. ``J_rcm u_dot = v_rcm,des``,
``J_t u_dot = s_dot_des``, bounds.
QP 2 (Zhou 2025): ``min ||J_t u_dot - s_dot_des||^2_{W_s} + (u_dot - u_pref)' W_u (u_dot - u_pref)``  s.t.
``J_rcm u_dot = v_rcm,des``, bounds.
``u_pref`` is a posture task's preferred velocity (zero without one: the paper's costs).

When the equalities and the bounds have no common point, daqp reports infeasibility and the
step falls back to the RCM-first hierarchy of :mod:`rcmbench.control.hierarchical`, flagged
(:mod:`rcmbench.control.fallback`: the fallback compiles into a run's step once the run needs it).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from rcmbench.control.base import Controller, ControlResult, SolveStatus
from rcmbench.control.fallback import QP_SOLVED, with_fallback
from rcmbench.control.hierarchical import fallback_outcome, rcm_first_solve
from rcmbench.control.inequality import qp1_inequality_law, qp2_inequality_law
from rcmbench.control.qp_solver import daqp_rows, effort_cost, tracking_cost
from rcmbench.control.rows import on_either_rows


def equality_qp(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, u_pref):
    """daqp arrays of QP 1: the cost ``(u_dot - u_pref)' W_u (u_dot - u_pref)`` (:func:`effort_cost`;
    u_pref 0 without a posture task), equalities ``[J_rcm; J_t] = [v; s_dot]``: all its rows."""
    H2, f = effort_cost(W_u, u_pref)
    A, upper, lower = daqp_rows(lb, ub, J_rcm, v_rcm, v_rcm, J_t, sdot, sdot)
    return H2, f, A, upper, lower, J_rcm.shape[0] + J_t.shape[0]


def task_cost_qp(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, u_pref):
    """daqp arrays of QP 2: the cost ``||J_t u_dot - s_dot||^2_{W_s} + (u_dot - u_pref)' W_u (u_dot -
    u_pref)`` (:func:`tracking_cost`), ``J_rcm = v`` (its equalities)."""
    H2, f = tracking_cost(J_t, sdot, W_s, W_u, u_pref)
    A, upper, lower = daqp_rows(lb, ub, J_rcm, v_rcm, v_rcm, np.empty((0, W_u.size)), np.empty(0), np.empty(0))
    return H2, f, A, upper, lower, J_rcm.shape[0]


qp1_equality_law = with_fallback("qp1_equality_law", equality_qp, rcm_first_solve)
qp2_equality_law = with_fallback("qp2_equality_law", task_cost_qp, rcm_first_solve)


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
        if code == QP_SOLVED:
            return ControlResult(u)
        status, note = _fallback(self.label, flag, code, fb_flag)
        return ControlResult(np.zeros(u.size) if status is SolveStatus.FAILED else u, status, note)


class TaskCostQp(EqualityQp):
    label = "QP 2"
    enforces = ("rcm",)
    serves_posture = True
    law = staticmethod(qp2_law)
