"""RCM 4, the vector-field inequality (VFI; Marinho, Adorno, Harada and Mitsuishi 2019, as in DQ
Robotics): the shaft may move within a safe radius of the trocar instead of through its point.

With ``w = p_tro - p_b``, the shaft axis ``z = z_b``, ``a = z'w`` and ``d = w - a z`` (the trocar's
offset from the shaft line), the squared distance ``D = |d|^2`` has the rate
``D_dot = J_D u_dot``, ``J_D = -2 d' J_pb - 2 a (z x w)' J_w``, with ``J_pb = R bJ_b[v]`` and
``J_w = R bJ_b[omega]`` the velocities of p_b in {s}. The VFI keeps ``D <= r_max^2``:
``D_dot <= eta (r_max^2 - D)`` (the boundary is approached at most exponentially, never crossed
in continuous time). The row is scaled by ``1/(2 r_max)`` so it reads in m/s (near the boundary,
the rate of the distance itself). Optional insertion bounds on ``lambda_geo = a / L_rod`` the same
way, in m/s along the shaft: ``-L lambda_dot <= eta L (lambda - lambda_min)``, ``L lambda_dot <=
eta L (lambda_max - lambda)``, ``lambda_dot = ((z x w)' J_w - z' J_pb) / L``.

``p_rcm`` is the trocar's projection onto the shaft (as RCM 2), ``lambda = lambda_geo``. The rows
are inequalities: the model runs with the controllers that accept them (QP 1, QP 2, QP 3).
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import RcmModel, _refuse
from rcmbench.units import mm_to_m

DEFAULT_ETA = 1.0  # [1/s]


def vfi_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, params):
    """``(J, h, p_rcm, lambda_geo)`` of the VFI with ``J u_dot <= h`` (module docstring); params
    ``[r_max [m], eta [1/s], lambda_min, lambda_max]`` (NaN: no bound); SI units."""
    r, eta, lo, hi = params[0], params[1], params[2], params[3]
    z = np.ascontiguousarray(R[:, 2])
    w = p_tro - p_b
    a = np.dot(z, w)
    d = w - a * z
    D = np.dot(d, d)
    zxw = np.array((z[1] * w[2] - z[2] * w[1], z[2] * w[0] - z[0] * w[2], z[0] * w[1] - z[1] * w[0]))
    J_p = np.dot(R, np.ascontiguousarray(bJ_b[3:]))
    J_w = np.dot(R, np.ascontiguousarray(bJ_b[:3]))
    rows = 1 + (0 if np.isnan(lo) else 1) + (0 if np.isnan(hi) else 1)
    n = J_p.shape[1]
    J = np.empty((rows, n))
    h = np.empty(rows)
    J_D = -2.0 * np.dot(d, J_p) - 2.0 * a * np.dot(zxw, J_w)
    J[0] = J_D / (2.0 * r)
    h[0] = eta * (r * r - D) / (2.0 * r)
    lam = a / L_rod
    dlam = np.dot(zxw, J_w) - np.dot(z, J_p)  # L_rod lambda_dot [m/s per unit u_dot]
    k = 1
    if not np.isnan(lo):
        J[k] = -dlam
        h[k] = eta * L_rod * (lam - lo)
        k += 1
    if not np.isnan(hi):
        J[k] = dlam
        h[k] = eta * L_rod * (hi - lam)
    return J, h, p_b + a * z, lam


class VectorFieldInequality(RcmModel):
    """The VFI: the shaft within r_max of the trocar (inequality rows; QP 1-3)."""

    label = "RCM 4 (VFI)"
    inequality = True
    option_fields = frozenset({"r_max", "eta", "lambda_min", "lambda_max"})
    example_options = {"r_max": 1.0}
    terms = staticmethod(vfi_terms)

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.r_max is None, "rcm.r_max is required for vfi: the safe radius about the trocar [mm], > 0")
        _refuse(cfg.plane is not None, "rcm.plane applies to rcm1 only; leave it out for vfi")
        _refuse(cfg.closed_loop or cfg.const_lambda, "rcm.closed_loop and rcm.const_lambda do not apply to vfi "
                "(its rows pull the shaft back inside r_max at the rate eta)")
        _refuse(cfg.n_rcm != 2, "rcm.n_rcm does not apply to vfi (its rows: the distance, and one per insertion bound)")
        lo, hi = cfg.lambda_min, cfg.lambda_max
        _refuse(lo is not None and hi is not None and not lo < hi,
                f"rcm.lambda_min ({lo}) must be below rcm.lambda_max ({hi})")

    @classmethod
    def rows(cls, cfg):
        return 1 + (cfg.lambda_min is not None) + (cfg.lambda_max is not None)

    def row_function(self, kin0, terms0):
        """``[D / (2 r_max), then L_rod lambda_geo for each insertion bound (negated for the lower)]``."""
        c, r = self.cfg, float(mm_to_m(self.cfg.r_max))

        def f(k, extra):
            w = self.p_tro - k.p_b
            a = k.z_b @ w
            d = w - a * k.z_b
            out = [d @ d / (2.0 * r)]
            if c.lambda_min is not None:
                out.append(-a)
            if c.lambda_max is not None:
                out.append(a)
            return np.array(out)

        return f

    def parameters(self) -> np.ndarray:
        c = self.cfg
        return np.array([float(mm_to_m(c.r_max)), DEFAULT_ETA if c.eta is None else c.eta,
                         np.nan if c.lambda_min is None else c.lambda_min,
                         np.nan if c.lambda_max is None else c.lambda_max])
