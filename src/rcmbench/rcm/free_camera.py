"""No RCM constraint at all (``none``): the visual task alone, a baseline.

The shaft is free to translate through the body wall; the error is measured against the
trocar's projection onto the shaft (as RCM 2 would), so the harm is visible in the trace.
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, RcmTerms, _refuse


class FreeCamera(RcmModel):
    label = "no RCM"

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.plane is not None, "rcm.plane applies to rcm1 only; leave it out for none")
        _refuse(cfg.closed_loop or cfg.const_lambda, "rcm model 'none' has no constraint: closed_loop and const_lambda must be false")

    @classmethod
    def rows(cls, cfg):
        return 0

    def evaluate(self, kin, extra):
        lam = self.projection_lambda(kin)
        p_rcm = kin.p_b + lam * kin.L_rod * kin.z_b
        return RcmTerms(J=np.zeros((0, kin.bJ_b.shape[1])), v_des=np.zeros(0), p_rcm=p_rcm, lam=lam)
