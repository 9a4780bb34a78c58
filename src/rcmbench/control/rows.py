"""A law on either kind of RCM rows, made of its two forms: one for equality rows, one for ``<=`` rows.

:func:`on_either_rows` joins them into the law ``Controller.law`` holds; :func:`form_for` gives the
form a model's kind of rows needs (the engine's adapter of a Python law calls that form).
"""

from __future__ import annotations


def on_either_rows(name: str, equality, inequality):
    """The law ``name`` on either kind of rows, from its two forms (both with the law signature of
    :class:`~rcmbench.control.base.Controller`); its ``forms`` are (equality, inequality)."""

    def law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
        form = inequality if rcm_ineq else equality
        return form(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq)

    law.__name__ = law.__qualname__ = name
    law.forms = (equality, inequality)
    return law


def form_for(law, inequality: bool):
    """The form of ``law`` for RCM rows of that kind; the law itself when it has no forms."""
    forms = getattr(law, "forms", None)
    return law if forms is None else forms[bool(inequality)]
