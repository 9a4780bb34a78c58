"""Every controller's law by index, for compiled callers (the simulator's compiled step).

The laws share one signature (:class:`rcmbench.control.base.Controller`); :func:`apply_law`
switches on the index and raises for an index it does not know. A controller whose law is not
listed here still runs, through its own ``solve`` (the simulator's object path).
"""

from __future__ import annotations

from rcmbench.control.hierarchical import qp3_law
from rcmbench.control.ik import ik_law
from rcmbench.control.pseudoinverse import pi1_law, pi2_law
from rcmbench.control.qp import qp1_law, qp2_law
from rcmbench.jit import kernel

LAWS = (pi1_law, pi2_law, qp1_law, qp2_law, qp3_law, ik_law)


def law_index(controller) -> int | None:
    """Index of ``controller``'s law in :data:`LAWS`, or None when it has no compiled law here."""
    law = getattr(type(controller), "law", None)
    return next((i for i, f in enumerate(LAWS) if f is law), None)


@kernel
def apply_law(index, J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref):
    """``LAWS[index](...)``: ``(u_dot, exitflag, fallback code, fallback flag)``."""
    if index == 0:
        u, a, b, c = pi1_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref)
    elif index == 1:
        u, a, b, c = pi2_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref)
    elif index == 2:
        u, a, b, c = qp1_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref)
    elif index == 3:
        u, a, b, c = qp2_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref)
    elif index == 4:
        u, a, b, c = qp3_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref)
    elif index == 5:
        u, a, b, c = ik_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref)
    else:  # never another controller's law
        raise ValueError("apply_law: no controller law with this index")
    return u, int(a), int(b), int(c)
