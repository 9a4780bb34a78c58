"""Every RCM model's terms kernel by index, for compiled callers (the simulator's compiled step).

The kernels share one signature (:class:`rcmbench.rcm.base.RcmModel`); :func:`apply_terms`
switches on the index and raises for an index it does not know. A model whose kernel is not listed
here still runs, through its own ``evaluate`` (the simulator's object path).
"""

from __future__ import annotations

import numpy as np

from rcmbench.jit import kernel
from rcmbench.rcm.free_camera import free_camera_terms
from rcmbench.rcm.shaft_projection import shaft_projection_terms
from rcmbench.rcm.tangent_plane import tangent_plane_terms
from rcmbench.rcm.virtual_joint import virtual_joint_terms

TERMS = (tangent_plane_terms, shaft_projection_terms, virtual_joint_terms, free_camera_terms)


def terms_index(model) -> int | None:
    """Index of ``model``'s terms kernel in :data:`TERMS`, or None when it has none here."""
    terms = getattr(type(model), "terms", None)
    return next((i for i, f in enumerate(TERMS) if f is terms), None)


@kernel
def apply_terms(index, p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, gain, closed_loop, n_rcm, plane_rcm, const_lambda):
    """``TERMS[index](...)``: ``(J_rcm, v_rcm,des, p_rcm, lambda)``, J_rcm contiguous."""
    a = (p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, gain, closed_loop, n_rcm, plane_rcm, const_lambda)
    if index == 0:
        J, v, p, lam = tangent_plane_terms(*a)
    elif index == 1:
        J, v, p, lam = shaft_projection_terms(*a)
    elif index == 2:
        J, v, p, lam = virtual_joint_terms(*a)
    elif index == 3:
        J, v, p, lam = free_camera_terms(*a)
    else:  # never another model's terms
        raise ValueError("apply_terms: no RCM terms kernel with this index")
    return np.ascontiguousarray(J), v, p, float(lam)
