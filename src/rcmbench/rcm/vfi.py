"""RCM 4, the vector-field inequality (VFI): the shaft may move within a safe radius r_max of the trocar
instead of through its point (Marinho, Adorno, Harada and Mitsuishi 2019, as in DQ Robotics), in two forms.

**form = "polygon"** (the default; safe at the benchmark's time step). The trocar's lateral offset from the
shaft, in {b}: ``delta = [x_b'; y_b'] (p_tro - p_b)`` [m] (its length is d_pivot while the trocar lies
between b and e). With ``b_w = R'(p_tro - p_b)``, ``d(b_w)/dt = b_w x b_omega - b_v``, so
``J_delta = ([b_w]x, -I) bJ_b`` (rows x, y). The rows keep delta inside the regular polygon of N = ``sides``
sides inscribed in the r_max disc (apothem ``r_c = r_max cos(pi/N)``, normals ``n_k = (cos 2 pi k/N,
sin 2 pi k/N)``): ``n_k' J_delta u_dot <= eta (r_c - n_k' delta)`` [m/s]. Each row is linear in delta,
so a step of dt lands inside by ``n_k' delta_next - r_c = (1 - eta dt)(n_k' delta - r_c) <= 0`` to first
order whenever ``eta dt <= 1`` (refused otherwise), from any start, d = 0 included: the discrete-time
control barrier function of Agrawal and Sreenath (RSS 2017) on a polyhedral inner approximation of
the disc (Ben-Tal and Nemirovski 2001). What is left is second order in one step's motion.

**form = "squared"** (Marinho et al.'s rows, kept to show the difference). With ``z = z_b``,
``w = p_tro - p_b``, ``a = z'w`` and ``d = w - a z``, the squared distance ``D = |d|^2`` has the rate
``D_dot = J_D u_dot``, ``J_D = -2 d' J_pb - 2 a (z x w)' J_w`` (``J_pb = R bJ_b[v]``,
``J_w = R bJ_b[omega]``); the row ``J_D u_dot <= eta (r_max^2 - D)``, scaled by ``1/(2 r_max)`` to read
in m/s. It holds in continuous time only: ``J_D = 0`` at ``d = 0``, so the row is empty exactly where a
run starts, and a step may carry the shaft far past r_max (the report's VFI study measures it).

Either form takes optional insertion bounds on ``lambda_geo = a / L_rod``, in m/s along the shaft:
``-L lambda_dot <= eta L (lambda - lambda_min)``, ``L lambda_dot <= eta L (lambda_max - lambda)``,
``lambda_dot = ((z x w)' J_w - z' J_pb) / L``. ``p_rcm`` is the trocar's projection onto the shaft
(as RCM 2), ``lambda = lambda_geo``. The rows are inequalities: the model runs with the controllers
that accept them (QP 1, QP 2, QP 3). It declares r_max and the insertion bounds
(:meth:`VectorFieldInequality.declared_bounds`): a run that exceeds one says so (``bound_exceeded``).
"""

from __future__ import annotations

import numpy as np

from rcmbench.rcm.base import DeclaredBound, RcmModel, _refuse
from rcmbench.units import mm_to_m

DEFAULT_ETA = 1.0  # [1/s]
DEFAULT_FORM = "polygon"
DEFAULT_SIDES = 16  # apothem r_max cos(pi/16) = 0.981 r_max
FORMS = ("polygon", "squared")  # rcm.form (the config's Literal names the same two)


def _skew(v):
    return np.array(((0.0, -v[2], v[1]), (v[2], 0.0, -v[0]), (-v[1], v[0], 0.0)))


def polygon_normals(sides: int) -> np.ndarray:
    """The polygon's outward unit normals in the x, y plane of {b}: ``(cos 2 pi k/N, sin 2 pi k/N)``."""
    th = 2.0 * np.pi * np.arange(sides) / sides
    return np.column_stack((np.cos(th), np.sin(th)))


def vfi_margins(p_b, R, L_rod, p_tro, params) -> np.ndarray:
    """The margins m [m] the rows keep non-negative, ``J u_dot <= eta m``: ``r_c - n_k' delta`` per side
    (polygon) or ``(r_max^2 - D) / (2 r_max)`` (squared), then ``L_rod (lambda - lambda_min)`` and
    ``L_rod (lambda_max - lambda)``; params as :func:`vfi_terms`'s, SI units."""
    r, lo, hi, polygon, sides = params[0], params[2], params[3], bool(params[4]), int(params[5])
    w = p_tro - p_b
    z = R[:, 2]
    if polygon:
        out = list(r * np.cos(np.pi / sides) - polygon_normals(sides) @ (R.T @ w)[:2])
    else:
        d = w - np.dot(z, w) * z
        out = [(r * r - np.dot(d, d)) / (2.0 * r)]
    L_lam = np.dot(z, w)  # L_rod lambda_geo [m]
    if not np.isnan(lo):
        out.append(L_lam - L_rod * lo)
    if not np.isnan(hi):
        out.append(L_rod * hi - L_lam)
    return np.array(out)


def vfi_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, params):
    """``(J, h, p_rcm, lambda_geo)`` of the VFI with ``J u_dot <= h = eta m`` (module docstring,
    :func:`vfi_margins`); params ``[r_max [m], eta [1/s], lambda_min, lambda_max, form (1 polygon, 0
    squared), sides]`` (NaN: no bound); SI units."""
    r, eta, lo, hi, polygon, sides = params[0], params[1], params[2], params[3], bool(params[4]), int(params[5])
    z = np.ascontiguousarray(R[:, 2])
    w = p_tro - p_b
    a = np.dot(z, w)
    zxw = np.cross(z, w)
    J_p = np.dot(R, np.ascontiguousarray(bJ_b[3:]))
    J_w = np.dot(R, np.ascontiguousarray(bJ_b[:3]))
    h = eta * vfi_margins(p_b, R, L_rod, p_tro, params)
    n_d = sides if polygon else 1
    J = np.empty((len(h), J_p.shape[1]))
    if polygon:
        bw = R.T @ w  # the trocar in {b}: delta = bw[:2]
        J[:n_d] = polygon_normals(sides) @ (_skew(bw) @ bJ_b[:3] - bJ_b[3:])[:2]  # n_k' J_delta
    else:
        d = w - a * z
        J[0] = (-2.0 * np.dot(d, J_p) - 2.0 * a * np.dot(zxw, J_w)) / (2.0 * r)
    dlam = np.dot(zxw, J_w) - np.dot(z, J_p)  # L_rod lambda_dot [m/s per unit u_dot]
    k = n_d
    if not np.isnan(lo):
        J[k] = -dlam
        k += 1
    if not np.isnan(hi):
        J[k] = dlam
    return J, h, p_b + a * z, a / L_rod


class VectorFieldInequality(RcmModel):
    """The VFI: the shaft within r_max of the trocar (inequality rows; QP 1-3), polygon or squared form."""

    label = "RCM 4 (VFI)"
    inequality = True
    option_fields = frozenset({"r_max", "eta", "lambda_min", "lambda_max", "form", "sides"})
    example_options = {"r_max": 1.0}
    terms = staticmethod(vfi_terms)

    @classmethod
    def check_options(cls, cfg):
        _refuse(cfg.r_max is None, "rcm.r_max is required for vfi: the safe radius about the trocar [mm], > 0")
        _refuse(cfg.plane is not None, "rcm.plane applies to rcm1 only; leave it out for vfi")
        _refuse(cfg.closed_loop or cfg.const_lambda, "rcm.closed_loop and rcm.const_lambda do not apply to vfi "
                "(its rows pull the shaft back inside r_max at the rate eta)")
        _refuse(cfg.n_rcm != 2, "rcm.n_rcm does not apply to vfi (its rows: the distance, and one per insertion bound)")
        _refuse(cfg.sides is not None and cfg.form == "squared",
                "rcm.sides applies to form = \"polygon\" only (the squared form has one distance row)")
        lo, hi = cfg.lambda_min, cfg.lambda_max
        _refuse(lo is not None and hi is not None and not lo < hi,
                f"rcm.lambda_min ({lo}) must be below rcm.lambda_max ({hi})")

    @classmethod
    def check_period(cls, cfg, dt: float) -> None:
        """The polygon form's guarantee needs ``eta dt <= 1`` (module docstring)."""
        o = cls.effective_options(cfg)
        eta = o["eta"]
        _refuse(o["form"] == "polygon" and eta * dt > 1.0 + 1e-12,
                f"rcm.eta ({eta:g} /s) times dt ({dt:g} s) must be <= 1 for the VFI's polygon form (a step "
                f"must not cross the bound: eta <= {1.0 / dt:g} /s), or set rcm.form = \"squared\"")

    @classmethod
    def effective_options(cls, cfg) -> dict:
        form = cfg.form or DEFAULT_FORM
        return {"r_max": cfg.r_max, "eta": DEFAULT_ETA if cfg.eta is None else cfg.eta,
                "lambda_min": cfg.lambda_min, "lambda_max": cfg.lambda_max, "form": form,
                "sides": (cfg.sides or DEFAULT_SIDES) if form == "polygon" else None}

    @classmethod
    def rows(cls, cfg):
        o = cls.effective_options(cfg)
        return (o["sides"] if o["form"] == "polygon" else 1) + (cfg.lambda_min is not None) + (cfg.lambda_max is not None)

    @classmethod
    def declared_bounds(cls, cfg) -> tuple[DeclaredBound, ...]:
        """r_max on d_pivot [mm], and each insertion bound on lambda_geo (the trace's ``lam``)."""
        out = [DeclaredBound("rcm.r_max", "d_pivot", float(cfg.r_max), "mm", upper=True)]
        if cfg.lambda_min is not None:
            out.append(DeclaredBound("rcm.lambda_min", "lam", float(cfg.lambda_min), "1", upper=False))
        if cfg.lambda_max is not None:
            out.append(DeclaredBound("rcm.lambda_max", "lam", float(cfg.lambda_max), "1", upper=True))
        return tuple(out)

    def row_function(self, kin0, terms0):
        """``[n_k' delta for each side (polygon) or D / (2 r_max) (squared), then L_rod lambda_geo for each
        insertion bound (negated for the lower)]``."""
        c, r = self.cfg, float(mm_to_m(self.cfg.r_max))
        o = self.effective_options(c)

        def f(k, extra):
            w = self.p_tro - k.p_b
            a = k.z_b @ w
            if o["form"] == "polygon":
                out = list(polygon_normals(o["sides"]) @ (k.R.T @ w)[:2])
            else:
                d = w - a * k.z_b
                out = [d @ d / (2.0 * r)]
            if c.lambda_min is not None:
                out.append(-a)
            if c.lambda_max is not None:
                out.append(a)
            return np.array(out)

        return f

    @property
    def corrections(self) -> int:
        """The step's passes at most (the engine's VectorFieldInequality::CORRECTIONS); 0 for the squared form."""
        from rcmbench import _engine

        return _engine.VFI_CORRECTIONS if self.effective_options(self.cfg)["form"] == "polygon" else 0

    def margins(self, kin) -> np.ndarray | None:
        """The polygon form's margins [m] (:func:`vfi_margins`): the rows are ``J u_dot <= eta m``; None for
        the squared form (the step corrects a command only against margins, :mod:`rcmbench.sim.corrections`)."""
        params = self.parameters()
        return vfi_margins(kin.p_b, kin.R, kin.L_rod, self.p_tro, params) if params[4] else None

    def parameters(self) -> np.ndarray:
        o = self.effective_options(self.cfg)
        return np.array([float(mm_to_m(o["r_max"])), o["eta"],
                         np.nan if o["lambda_min"] is None else o["lambda_min"],
                         np.nan if o["lambda_max"] is None else o["lambda_max"],
                         float(o["form"] == "polygon"), float(o["sides"] or 0)])
