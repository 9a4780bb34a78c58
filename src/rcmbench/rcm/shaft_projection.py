"""RCM 2, projection onto the shaft (Sandoval 2017).

``lambda_2 = z_b^T (p_tro - p_b) / L_rod``, ``p_rcm = p_b + lambda_2 L_rod z_b``;
``J_rcm,2 = [[rcm_p_b]x, I_3] bJ_b`` with ``rcm_p_b = [0, 0, -L_out]``: the RCM point's linear
velocity in {rcm}. N_rcm = 2 keeps rows x, y; N_rcm = 3 adds z (no sliding along the shaft).
Closed loop: ``v_rcm,des = K_rcm rcmR_s (p_tro - p_rcm)`` (same rows).
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, RcmTerms, _refuse


class ShaftProjectionRcm(RcmModel):
    label = "RCM 2"

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.plane is not None, "rcm.plane applies to rcm1 only; leave it out for rcm2")
        _refuse(cfg.const_lambda, "rcm.const_lambda applies to rcm3 only; use n_rcm = 3 to hold lambda with rcm2")

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._A = np.hstack((np.zeros((3, 3)), np.eye(3)))  # [[rcm_p_b]x, I_3], skew part set per step

    def evaluate(self, kin, extra):
        lam = self.projection_lambda(kin)
        L_out = lam * kin.L_rod
        p_rcm = kin.p_b + L_out * kin.z_b
        A = self._A  # [rcm_p_b]x with rcm_p_b = [0, 0, -L_out]: only two non-zero entries
        A[0, 1] = L_out
        A[1, 0] = -L_out
        n = self.cfg.n_rcm
        J = (A @ kin.bJ_b)[:n]
        v = self.desired_velocity(kin.R.T @ (self.p_tro - p_rcm))[:n]
        return RcmTerms(J=J, v_des=v, p_rcm=p_rcm, lam=lam)
