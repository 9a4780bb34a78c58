"""No RCM constraint at all (``none``): the visual task alone, a baseline.

The shaft is free to translate through the body wall; the error is measured against the
trocar's projection onto the shaft (as RCM 2 would), so the harm is visible in the trace.
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, _refuse


def free_camera_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, params):
    """No rows; ``p_rcm`` is the trocar's projection onto the shaft, ``lambda = z_b'(p_tro - p_b)/L_rod``."""
    z_b = np.ascontiguousarray(R[:, 2])
    lam = np.dot(z_b, p_tro - p_b) / L_rod
    return np.zeros((0, bJ_b.shape[1])), np.zeros(0), p_b + lam * L_rod * z_b, lam


class FreeCamera(RcmModel):
    label = "no RCM"

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.plane is not None, "rcm.plane applies to rcm1 only; leave it out for none")
        _refuse(cfg.closed_loop or cfg.const_lambda, "rcm model 'none' has no constraint: closed_loop and const_lambda must be false")

    @classmethod
    def rows(cls, cfg):
        return 0

    terms = staticmethod(free_camera_terms)

    def row_function(self, kin0, terms0):
        return lambda k, extra: np.zeros(0)
