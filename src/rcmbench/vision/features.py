"""Visual features from the four projected target vertices (SPEC section 4, paper Sec. V-B).

4-DoF ``s = [u_c, v_c, Z* sqrt(a*/a), alpha]`` in (px, px, mm, deg); 2-DoF ``s = [u_c, v_c]``.
Each feature set gives its value and ``J_s`` (n_f x 6), the map from the camera twist
``[omega; v]`` in {c} to ``s_dot``, by the chain rule through the vertices' pixel interaction
matrices; ``J_t = J_s cJ_c`` then maps joint velocities to ``s_dot``.

The feature vector stays in the paper's units (px, px, mm, deg) in the controller too: the
desired values, the gains K_s and the weight W_s are defined on it.
"""

from __future__ import annotations

import numpy as np

from rcmbench.vision.camera import PinholeCamera, pixel_interaction_rows

_ALPHA_SCALE = 90.0 / np.pi  # alpha [deg] = (90/pi) atan2(2 mu11, mu20 - mu02)
DEPTHS = ("true", "desired", "s3")  # depth models for J_s, by code 0, 1, 2


def polygon_features(Xc, uv, n_features, z_star, a_star, depth_code, depth_scale, fx, fy, cx, cy, cJ_c):
    """Features of the projected polygon, their Jacobian ``J_s`` and ``J_t = J_s cJ_c``.

    With ``du_n = u_n - u_c``, ``dv_n = v_n - v_c`` over the n vertices (pixels ``uv``):

    - centroid ``(u_c, v_c)`` [px], gradient ``1/n`` on each vertex;
    - shoelace area ``S = 1/2 sum(u_n v_{n+1} - u_{n+1} v_n)`` [px^2], ``dS/du_n = (v_{n+1} - v_{n-1})/2``,
      ``dS/dv_n = (u_{n-1} - u_{n+1})/2``; ``s3 = Z* sqrt(a*/|S|)`` [mm], ``ds3 = -s3/(2|S|) sign(S) dS``;
    - ``alpha = (90/pi) atan2(A, B)`` [deg] with ``A = 2 mu11``, ``B = mu20 - mu02``;
      ``dA = (2 dv, 2 du)``, ``dB = (2 du, -2 dv)``. This returns ``(A, B)`` and leaves
      ``s[3]`` to :func:`polygon_alpha`, which unwraps it against the previous step's value.

    ``J_s = G L`` with G (n_features, 2n) the gradient above and L the stacked pixel interaction
    matrices at depths: true ``Z`` (code 0), ``Z*`` (1) or ``Z* sqrt(a*/|S|)`` (2), times
    ``depth_scale``. n_features 4: ``[u_c, v_c, s3, alpha]``; 2: ``[u_c, v_c]``.
    """
    n = uv.shape[0]
    uc = 0.0
    vc = 0.0
    for i in range(n):
        uc += uv[i, 0]
        vc += uv[i, 1]
    uc /= n
    vc /= n
    S = 0.0
    G = np.zeros((n_features, 2 * n))
    for i in range(n):
        j = (i + 1) % n
        h = (i - 1) % n
        S += uv[i, 0] * uv[j, 1] - uv[j, 0] * uv[i, 1]
        G[0, 2 * i] = 1.0 / n
        G[1, 2 * i + 1] = 1.0 / n
        if n_features == 4:
            G[2, 2 * i] = 0.5 * (uv[j, 1] - uv[h, 1])
            G[2, 2 * i + 1] = 0.5 * (uv[h, 0] - uv[j, 0])
    S *= 0.5
    s = np.empty(n_features)
    s[0] = uc
    s[1] = vc
    if n_features == 4:
        a = abs(S)
        s3 = 1e3 * z_star * np.sqrt(a_star / a)
        sign = 1.0 if S > 0 else (-1.0 if S < 0 else 0.0)
        k3 = -0.5 * s3 / a * sign
        A = 0.0
        suu = 0.0
        svv = 0.0
        for i in range(n):
            du = uv[i, 0] - uc
            dv = uv[i, 1] - vc
            A += du * dv
            suu += du * du
            svv += dv * dv
        A = 2.0 * A
        B = suu - svv
        r2 = A * A + B * B
        for i in range(n):
            du = uv[i, 0] - uc
            dv = uv[i, 1] - vc
            G[2, 2 * i] *= k3
            G[2, 2 * i + 1] *= k3
            G[3, 2 * i] = _ALPHA_SCALE * (B * (2.0 * dv) - A * (2.0 * du)) / r2
            G[3, 2 * i + 1] = _ALPHA_SCALE * (B * (2.0 * du) - A * (-2.0 * dv)) / r2
        s[2] = s3
        s[3] = np.nan
    else:
        A = B = 0.0
    Z = np.empty(n)
    for i in range(n):
        if depth_code == 0:
            Z[i] = Xc[i, 2]
        elif depth_code == 1:
            Z[i] = z_star
        else:
            Z[i] = z_star * np.sqrt(a_star / abs(S))
        if depth_scale != 1.0:
            Z[i] = Z[i] * depth_scale
    J_s = np.dot(G, pixel_interaction_rows(uv, Z, fx, fy, cx, cy))  # BLAS, as numpy's ``@``
    J_t = np.dot(J_s, cJ_c) if cJ_c.shape[1] else np.zeros((n_features, 0))
    return s, J_s, J_t, A, B


def desired_image_polygon(desired, width_mm: float, height_mm: float, fx: float) -> np.ndarray:
    """(4, 2) pixels of the target seen at the 4-DoF desired features ``(u, v, s3 [mm], alpha [deg])``,
    parallel to the image: the rectangle scaled by fx / s3, long side at alpha, centred on (u, v)."""
    u, v, s3, alpha = desired
    c, s = np.cos(np.radians(alpha)), np.sin(np.radians(alpha))
    w, h = width_mm, height_mm
    local = np.array([[w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2], [-w / 2, -h / 2]]) * fx / s3
    return local @ np.array([[c, s], [-s, c]]) + [u, v]


def unwrap_half_turn(alpha_deg, previous_deg):
    """The representative of ``alpha`` modulo 180 deg nearest to the previous value (none: NaN)."""
    if np.isnan(previous_deg):
        return alpha_deg
    return alpha_deg + 180.0 * round((previous_deg - alpha_deg) / 180.0)


def polygon_alpha(A, B, previous_deg):
    """alpha [deg] from :func:`polygon_features`' ``(A, B)``: ``(90/pi) atan2(A, B)``, unwrapped
    towards ``previous_deg`` (the last alpha, or NaN for none)."""
    return unwrap_half_turn(_ALPHA_SCALE * np.arctan2(A, B), previous_deg)


def polygon_feature_set(Xc, uv, s_prev, params, cJ_c):
    """The bundled feature sets' function: :func:`polygon_features` and, for 4 features, alpha
    unwrapped against ``s_prev[3]`` (NaN: none). ``params`` = :meth:`FeatureSet.parameters`."""
    nf = int(params[0])
    s, J_s, J_t, A, B = polygon_features(Xc, uv, nf, params[1], params[2], int(params[3]), params[4], params[5],
                                         params[6], params[7], params[8], cJ_c)
    if nf == 4:
        s[3] = polygon_alpha(A, B, s_prev[3])
    return s, J_s, J_t


class FeatureSet:
    """A stack of image features of the target polygon: value and Jacobian. A feature set is one
    module: a subclass that sets

    - ``names`` and ``units`` (one each per feature: the trace's ``s1..sN`` columns, the plots and
      the summary tables follow them), ``defaults`` (the desired values when a scenario gives none),
      ``features`` (the function below, as a ``staticmethod``, in plain numpy: the engine calls it
      through its adapter, :mod:`rcmbench.sim.engine_parts`), and where it differs from the defaults: ``metric_names`` (the metric keys'
      names, default ``names``), ``labels`` (axis labels), ``moving_band`` / ``static_band`` (the
      convergence bands in the features' units, SPEC section 8), ``parameters()``, and
      ``option_defaults`` (the options it reads, with their defaults: ``[features] options`` may set
      those names only; a set with options gets them, defaults overlaid with the scenario's, as a
      6th argument ``options`` of its function, a dict).

    ``features(Xc, uv, s_prev, params, cJ_c) -> (s, J_s, J_t)``: the target's vertices in the
    camera frame ``Xc`` (n, 3) [m] and their pixels ``uv`` (n, 2) [px, measured: noise included];
    ``s_prev`` the last step's features (NaN before the first); ``params`` this set's
    :meth:`parameters`; ``cJ_c`` the camera's body Jacobian (6 x N, twist ``[omega; v]``). ``J_s``
    (n_f x 6) maps the camera twist to ``s_dot`` and ``J_t = J_s cJ_c``.
    """

    names: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    defaults: tuple[float, ...] = ()
    metric_names: tuple[str, ...] | None = None
    labels: tuple[str, ...] | None = None
    moving_band: tuple[float, ...] | None = None  # per feature, in its unit (None: 2 of each unit)
    static_band: tuple[float, ...] | None = None  # (None: 1 of each unit)
    features = None  # staticmethod(function) with the signature above
    option_defaults: dict[str, float] = {}  # the options it reads ([features] options), with their defaults

    def __init__(self, camera: PinholeCamera, target_area: float, z_star: float, depth: str = "true",
                 depth_scale: float = 1.0, options: dict | None = None):
        """target_area [m^2]; z_star [m]; depth: "true" | "s3" | "desired" (depths used in J_s);
        depth_scale multiplies those depths (a depth-estimation bias); options: the scenario's
        ``[features] options`` (over ``option_defaults``)."""
        self.options = {**self.option_defaults, **(options or {})}
        self.camera = camera
        self.z_star = z_star
        self.a_star = camera.fx * camera.fy * target_area / z_star**2  # [px^2] parallel at Z*
        self.depth = depth
        self.depth_code = DEPTHS.index(depth)  # the depth model's code in :func:`polygon_features`
        self.depth_scale = float(depth_scale)

    @property
    def n(self) -> int:
        return len(self.names)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return cls.metric_names or cls.names

    @classmethod
    def axis_labels(cls) -> tuple[str, ...]:
        return cls.labels or tuple(f"{n} [{u}]" for n, u in zip(cls.names, cls.units))

    @classmethod
    def bands(cls, static: bool) -> tuple[float, ...]:
        band = cls.static_band if static else cls.moving_band
        return band if band is not None else (1.0 if static else 2.0,) * len(cls.names)

    def parameters(self) -> np.ndarray:
        """The float vector ``features`` reads; the bundled sets: ``[n_f, Z* [m], a* [px^2], depth
        code, depth scale, fx, fy, cx, cy]`` (fx.. of the controller's camera model)."""
        c = self.camera
        return np.array([self.n, self.z_star, self.a_star, self.depth_code, self.depth_scale, c.fx, c.fy, c.cx, c.cy],
                        dtype=float)

    def feature_options(self) -> tuple:
        """What the function takes after its 5 arguments: ``(options,)`` for a set with
        ``option_defaults``, else nothing."""
        return (dict(self.options),) if self.option_defaults else ()

    def evaluate(self, Xc: np.ndarray, uv: np.ndarray, previous: np.ndarray | None = None):
        """Value ``s`` (n,) and ``J_s`` (n, 6) for vertices at camera coordinates Xc [m], pixels uv."""
        s, J_s, _ = self.evaluate_task(Xc, uv, previous, _NO_JOINTS)
        return s, J_s

    def evaluate_task(self, Xc: np.ndarray, uv: np.ndarray, previous: np.ndarray | None, cJ_c: np.ndarray):
        """``(s, J_s, J_t = J_s cJ_c)``: :attr:`features` on this set's parameters."""
        prev = np.full(self.n, np.nan) if previous is None else np.asarray(previous, dtype=float)
        s, J_s, J_t = self.features(np.ascontiguousarray(Xc, dtype=float), np.ascontiguousarray(uv, dtype=float), prev,
                                    self.parameters(), np.ascontiguousarray(cJ_c, dtype=float), *self.feature_options())
        return np.asarray(s), np.asarray(J_s), np.asarray(J_t)


_NO_JOINTS = np.zeros((6, 0))


class Features4Dof(FeatureSet):
    """``[u_c, v_c, s3 = Z* sqrt(a*/a), alpha]`` (Huang et al. 2023), units (px, px, mm, deg)."""

    names = ("u_c", "v_c", "s3", "alpha")
    units = ("px", "px", "mm", "deg")
    defaults = (128.0, 128.0, 100.0, 70.0)
    metric_names = ("u", "v", "s3", "alpha")
    labels = ("$u_c$ [px]", "$v_c$ [px]", "$s_3$ [mm]", r"$\alpha$ [deg]")
    moving_band = (2.0, 2.0, 1.0, 3.0)
    static_band = (1.0, 1.0, 1.0, 0.5)
    features = staticmethod(polygon_feature_set)


class Features2Dof(FeatureSet):
    """``[u_c, v_c]`` [px]: image position only."""

    names = ("u_c", "v_c")
    units = ("px", "px")
    defaults = (128.0, 128.0)
    metric_names = ("u", "v")
    labels = ("$u_c$ [px]", "$v_c$ [px]")
    moving_band = (2.0, 2.0)
    static_band = (1.0, 1.0)
    features = staticmethod(polygon_feature_set)
