"""Every bundled RCM model's terms kernel by name, for the step (composed per pair).

The kernels share one signature (:class:`rcmbench.rcm.base.RcmModel`). The simulator's compiled
step is specialised with the model's kernel (:func:`rcmbench.jit.specialize`): no dispatch, and
only the kernels a run uses compile. A model whose terms function is not listed here still runs:
the same step, run by Python around it (:func:`rcmbench.sim.step.pair_step`).
"""

from __future__ import annotations

from rcmbench.rcm.free_camera import free_camera_terms
from rcmbench.rcm.shaft_projection import shaft_projection_terms
from rcmbench.rcm.tangent_plane import tangent_plane_terms
from rcmbench.rcm.vfi import vfi_terms
from rcmbench.rcm.virtual_joint import virtual_joint_terms

TERMS = {f.__name__: f for f in (tangent_plane_terms, shaft_projection_terms, virtual_joint_terms, vfi_terms, free_camera_terms)}

