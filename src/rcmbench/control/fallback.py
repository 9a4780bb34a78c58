"""A QP law with its fallback, and the fallback compiled into a run's step only once the run needs it.

QP 1 and QP 2 solve one QP (``problem``'s daqp arrays, the first ``m_eq`` rows equalities); when it
fails (infeasible equalities within the bounds), the RCM-first hierarchy ``hierarchy`` gives the
command instead (:mod:`rcmbench.control.hierarchical`, :mod:`rcmbench.control.inequality`):
``(u_dot, exitflag, fallback code, its flag)``, fallback code :data:`QP_SOLVED` when the QP solved.

The hierarchy's two QPs are most of such a law's compiled code, and most runs never fall back. So
:func:`with_fallback` makes two forms of one function: the law (``hierarchy`` bound to the hierarchy)
and its ``deferred`` form (``hierarchy`` bound to :func:`defer`, which gives fallback code
:data:`DEFERRED`). A compiled step composes the deferred form; the first step that needs the fallback
is taken again, from the same inputs, by the step composed with the law, which the run keeps from then
on (:class:`rcmbench.sim.step.StepPlan`). Both forms do the same arithmetic on every step that does not
fall back, so a trace does not depend on when a run switched.
"""

from __future__ import annotations

import numpy as np

from rcmbench.control.linalg import all_finite
from rcmbench.control.qp_solver import solve_qp
from rcmbench.jit import Kernel, kernel, specialize

QP_SOLVED = -1  # fallback code of a step whose QP solved (no fallback)
DEFERRED = -2  # fallback code of a deferred form whose QP failed: take the step again with the law

problem = hierarchy = None  # placeholders: :func:`with_fallback` binds a law's QP and its fallback


@kernel
def defer(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref):
    """The hierarchy's signature without its work: ``(NaN, DEFERRED, 0)``."""
    return np.full(W_u.size, np.nan), DEFERRED, 0


def qp_or_fallback(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """``problem``'s QP through daqp, or ``hierarchy`` when it fails (the law signature of
    :class:`~rcmbench.control.base.Controller`)."""
    H2, f, A, upper, lower, m_eq = problem(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, u_pref)
    u, flag = solve_qp(H2, f, A, upper, lower, m_eq)
    if all_finite(u):
        return u, flag, QP_SOLVED, flag
    u, code, fb_flag = hierarchy(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref)
    return u, flag, code, fb_flag


def with_fallback(name: str, qp: Kernel, fallback: Kernel) -> Kernel:
    """The law ``name``: :func:`qp_or_fallback` with ``problem = qp`` (``(J_t, J_rcm, sdot, v_rcm, lb,
    ub, W_u, W_s, u_pref) -> (H2, f, A, upper, lower, m_eq)``, daqp's arrays) and ``hierarchy =
    fallback`` (``(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, u_pref) -> (u_dot, code, flag)``):
    both take the law's arguments in the law's order. Its ``deferred`` attribute is the form that
    defers the fallback (``<name>__deferred``)."""
    law = specialize(qp_or_fallback, name=name, problem=qp, hierarchy=fallback)
    law.deferred = specialize(qp_or_fallback, name=f"{name}__deferred", problem=qp, hierarchy=defer)
    law.deferred.defers = True
    return law


def deferred_form(law):
    """The form of ``law`` a compiled step composes first: its deferred form, or the law itself."""
    return getattr(law, "deferred", law)


def is_deferred(law) -> bool:
    """Whether ``law`` is a deferred form (its fallback code :data:`DEFERRED` means "take the step
    again with the law"; any other law's codes are its own)."""
    return getattr(law, "defers", False)
