"""RCM 3, virtual joint lambda_3 (Aghakhani 2013).

``p_rcm = p_b + lambda_3 (p_e - p_b)``, ``J_rcm,3 = [J_b + lambda_3 (J_e - J_b), p_e - p_b]``
over ``u = [Theta; lambda_3]``, in {s}. N_rcm = 3: all three rows in {s}, ``v_rcm,des = K_rcm
(p_tro - p_rcm)`` in closed loop. N_rcm = 2: rotated into {rcm} by rcmR_s and the axial row
dropped. "Constant lambda" holds lambda_3 at its initial value (its column is zeroed, and the QP
bounds fix it).
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, RcmTerms, _refuse


class VirtualJointRcm(RcmModel):
    label = "RCM 3"
    extra_variables = 1

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.plane is not None, "rcm.plane applies to rcm1 only; leave it out for rcm3")

    def initial_extra(self, kin):
        return np.array([self.projection_lambda(kin)])

    def extra_bounds(self, margin):
        return np.array([margin]), np.array([1.0 - margin])

    def evaluate(self, kin, extra):
        lam = float(extra[0])
        d = kin.p_e - kin.p_b
        p_rcm = kin.p_b + lam * d
        J = np.empty((3, kin.J_b.shape[1] + 1))
        J[:, :-1] = kin.J_b + lam * (kin.J_e - kin.J_b)
        J[:, -1] = 0.0 if self.cfg.const_lambda else d
        v = self.desired_velocity(self.p_tro - p_rcm)
        if self.cfg.n_rcm == 2:
            J = (kin.R.T @ J)[:2]
            v = (kin.R.T @ v)[:2]
        return RcmTerms(J=J, v_des=v, p_rcm=p_rcm, lam=lam)
