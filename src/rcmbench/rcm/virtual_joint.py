"""RCM 3, virtual joint lambda_3 (Aghakhani 2013).

``p_rcm = p_b + lambda_3 (p_e - p_b)``, ``J_rcm,3 = [J_b + lambda_3 (J_e - J_b), p_e - p_b]``
over ``u = [Theta; lambda_3]``, in {s}. N_rcm = 3: all three rows in {s}, ``v_rcm,des = K_rcm
(p_tro - p_rcm)`` in closed loop. N_rcm = 2: rotated into {rcm} by rcmR_s and the axial row
dropped. "Constant lambda" holds lambda_3 at its initial value (its column is zeroed, and the QP
bounds fix it).
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, _refuse


def virtual_joint_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam, p_tro, params):
    """``(J_rcm, v_rcm,des, p_rcm, lambda_3)`` of RCM 3 (module docstring); SI units."""
    gain, closed_loop, n_rcm, const_lambda = params[0], params[1] != 0.0, int(params[2]), params[4] != 0.0
    J_b = np.dot(R, bJ_b[3:])
    J_e = np.dot(R, eJ_e[3:])
    n = J_b.shape[1]
    d, p_rcm, v = np.empty(3), np.empty(3), np.zeros(3)
    J = np.empty((3, n + 1))
    for i in range(3):  # element loops: numpy's expressions, entry by entry, without temporaries
        d[i] = p_e[i] - p_b[i]
        p_rcm[i] = p_b[i] + lam * d[i]
        for j in range(n):
            J[i, j] = J_b[i, j] + lam * (J_e[i, j] - J_b[i, j])
        J[i, n] = 0.0 if const_lambda else d[i]
        if closed_loop:
            v[i] = gain * (p_tro[i] - p_rcm[i])
    if n_rcm == 2:
        return np.dot(R.T, J)[:2].copy(), np.dot(R.T, v)[:2].copy(), p_rcm, lam
    return J, v, p_rcm, lam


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

    terms = staticmethod(virtual_joint_terms)

    def row_function(self, kin0, terms0):
        R0, lam0, cfg = kin0.R, terms0.lam, self.cfg

        def f(k, extra):
            lam = lam0 if cfg.const_lambda else extra[0]
            p = k.p_b + lam * (k.p_e - k.p_b)
            return p if cfg.n_rcm == 3 else (R0.T @ p)[:2]

        return f
