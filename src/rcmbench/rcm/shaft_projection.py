"""RCM 2, projection onto the shaft (Sandoval 2017).

``lambda_2 = z_b^T (p_tro - p_b) / L_rod``, ``p_rcm = p_b + lambda_2 L_rod z_b``;
``J_rcm,2 = [[rcm_p_b]x, I_3] bJ_b`` with ``rcm_p_b = [0, 0, -L_out]``: the RCM point's linear
velocity in {rcm}. N_rcm = 2 keeps rows x, y; N_rcm = 3 adds z (no sliding along the shaft).
Closed loop: ``v_rcm,des = K_rcm rcmR_s (p_tro - p_rcm)`` (same rows).
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, _refuse


def shaft_projection_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, params):
    """``(J_rcm, v_rcm,des, p_rcm, lambda_2)`` of RCM 2 (module docstring); SI units."""
    gain, closed_loop, n_rcm = params[0], params[1] != 0.0, int(params[2])
    z_b = np.ascontiguousarray(R[:, 2])
    lam = np.dot(z_b, p_tro - p_b) / L_rod
    L_out = lam * L_rod
    p_rcm = p_b + L_out * z_b
    A = np.zeros((3, 6))  # [[rcm_p_b]x, I_3] with rcm_p_b = [0, 0, -L_out]
    A[0, 1] = L_out
    A[1, 0] = -L_out
    for i in range(3):
        A[i, 3 + i] = 1.0
    J = np.dot(A, bJ_b)[:n_rcm]
    v = gain * np.dot(R.T, p_tro - p_rcm) if closed_loop else np.zeros(3)
    return J, v[:n_rcm].copy(), p_rcm, lam


class ShaftProjectionRcm(RcmModel):
    label = "RCM 2"

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.plane is not None, "rcm.plane applies to rcm1 only; leave it out for rcm2")
        _refuse(cfg.const_lambda, "rcm.const_lambda applies to rcm3 only; use n_rcm = 3 to hold lambda with rcm2")

    terms = staticmethod(shaft_projection_terms)

    def row_function(self, kin0, terms0):
        R0, lam0, n = kin0.R, terms0.lam, self.cfg.n_rcm
        return lambda k, extra: (R0.T @ (k.p_b + lam0 * k.L_rod * k.z_b))[:n]
