"""RCM 1, tangent plane (Azimian 2010).

``lambda_1 = n_z^T (p_b - p_tro) / n_z^T (p_b - p_e)``, ``p_rcm = lambda_1 p_e + (1 - lambda_1) p_b``,
``J_rcm,1 = [n_x^T; n_y^T] (lambda_1 J_e + (1 - lambda_1) J_b)``, ``v_rcm,des = 0`` (open loop).
Plane "s": normal z of {s} (the original's implicit choice). Plane "rcm": normal z of {rcm},
the shaft axis (then equivalent to RCM 2 open loop with N_rcm = 2).
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, _refuse


def tangent_plane_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, params):
    """``(J_rcm, v_rcm,des = 0, p_rcm, lambda_1)`` of RCM 1; the plane axes ``n`` (columns) are those
    of {s} (plane "s") or of {rcm} = R (plane "rcm"); SI."""
    plane_rcm = params[3] != 0.0
    n = R if plane_rcm else np.eye(3)
    nz = np.ascontiguousarray(n[:, 2])  # contiguous for BLAS: the same bits as numpy's strided view
    lam = np.dot(nz, p_b - p_tro) / np.dot(nz, p_b - p_e)
    p_rcm = lam * p_e + (1.0 - lam) * p_b
    J_b = np.dot(R, bJ_b[3:])
    J_e = np.dot(R, eJ_e[3:])
    J = np.dot(np.ascontiguousarray(n[:, :2].T), lam * J_e + (1.0 - lam) * J_b)
    return J, np.zeros(2), p_rcm, lam


class TangentPlaneRcm(RcmModel):
    label = "RCM 1"

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.plane is None, "rcm.plane is required for rcm1; allowed: 's' (normal z of {s}) or 'rcm' (shaft axis)")
        _refuse(cfg.closed_loop, "rcm.closed_loop: rcm1 is open loop only (v_rcm,des = 0); allowed: false")
        _refuse(cfg.const_lambda, "rcm.const_lambda applies to rcm3 only; allowed for rcm1: false")
        _refuse(cfg.n_rcm != 2, "rcm.n_rcm: rcm1 constrains the 2 in-plane directions; allowed: 2")

    terms = staticmethod(tangent_plane_terms)

    def row_function(self, kin0, terms0):
        n, lam0 = self.plane_axes(kin0), terms0.lam
        return lambda k, extra: n[:, :2].T @ (lam0 * k.p_e + (1 - lam0) * k.p_b)

    def plane_axes(self, kin) -> np.ndarray:
        """Columns n_x, n_y, n_z of the tangent plane frame in {s}."""
        return kin.R if self.cfg.plane == "rcm" else np.eye(3)
