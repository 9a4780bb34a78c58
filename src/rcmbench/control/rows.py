"""A law on either kind of RCM rows, made of its two forms: one for equality rows, one for ``<=`` rows.

A law that branches on ``rcm_inequality`` compiles both branches wherever it is compiled. Written as
two forms joined by :func:`on_either_rows`, the step of a pair composes only the form its model's rows
need (:func:`form_for`): a run compiles one (docs/performance.md measures what that saves). The joined law is the one ``Controller.law`` holds and ``Controller.solve`` calls.
"""

from __future__ import annotations

from rcmbench.jit import Kernel, specialize

equality_form = inequality_form = None  # placeholders: :func:`on_either_rows` binds a law's two forms


def either_rows(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """``inequality_form`` when the RCM rows are ``J_rcm u_dot <= v_rcm``, else ``equality_form``."""
    if rcm_ineq:
        return inequality_form(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq)
    return equality_form(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq)


def on_either_rows(name: str, equality: Kernel, inequality: Kernel) -> Kernel:
    """The law ``name`` on either kind of rows, from its two forms (both with the law signature of
    :class:`~rcmbench.control.base.Controller`); its ``forms`` are (equality, inequality)."""
    law = specialize(either_rows, name=name, equality_form=equality, inequality_form=inequality)
    law.forms = (equality, inequality)
    return law


def form_for(law, inequality: bool):
    """The form of ``law`` for RCM rows of that kind; the law itself when it has no forms."""
    forms = getattr(law, "forms", None)
    return law if forms is None else forms[bool(inequality)]
