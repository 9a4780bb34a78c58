"""A QP law with its fallback.

QP 1 and QP 2 solve one QP (``problem``'s daqp arrays, the first ``m_eq`` rows equalities); when it
fails (infeasible equalities within the bounds), the RCM-first hierarchy ``hierarchy`` gives the
command instead (:mod:`rcmbench.control.hierarchical`, :mod:`rcmbench.control.inequality`):
``(u_dot, exitflag, fallback code, its flag)``, fallback code :data:`QP_SOLVED` when the QP solved.
"""

from __future__ import annotations

from rcmbench.control.linalg import all_finite
from rcmbench.control.qp_solver import solve_qp

QP_SOLVED = -1  # fallback code of a step whose QP solved (no fallback)


def with_fallback(name: str, qp, fallback):
    """The law ``name``: ``qp``'s QP through daqp (``(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, u_pref)
    -> (H2, f, A, upper, lower, m_eq)``, daqp's arrays), or ``fallback`` when it fails (``(J_t, J_rcm,
    sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref) -> (u_dot, code, flag)``), in the law signature of
    :class:`~rcmbench.control.base.Controller`."""

    def law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
        H2, f, A, upper, lower, m_eq = qp(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, u_pref)
        u, flag = solve_qp(H2, f, A, upper, lower, m_eq)
        if all_finite(u):
            return u, flag, QP_SOLVED, flag
        u, code, fb_flag = fallback(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref)
        return u, flag, code, fb_flag

    law.__name__ = law.__qualname__ = name
    return law
