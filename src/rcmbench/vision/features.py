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

from rcmbench.jit import kernel
from rcmbench.vision.camera import PinholeCamera, pixel_interaction_rows

_ALPHA_SCALE = 90.0 / np.pi  # alpha [deg] = (90/pi) atan2(2 mu11, mu20 - mu02)
DEPTHS = ("true", "desired", "s3")  # depth models for J_s, by kernel code 0, 1, 2


@kernel
def polygon_features(Xc, uv, n_features, z_star, a_star, depth_code, depth_scale, fx, fy, cx, cy, cJ_c):
    """Features of the projected polygon, their Jacobian ``J_s`` and ``J_t = J_s cJ_c``.

    With ``du_n = u_n - u_c``, ``dv_n = v_n - v_c`` over the n vertices (pixels ``uv``):

    - centroid ``(u_c, v_c)`` [px], gradient ``1/n`` on each vertex;
    - shoelace area ``S = 1/2 sum(u_n v_{n+1} - u_{n+1} v_n)`` [px^2], ``dS/du_n = (v_{n+1} - v_{n-1})/2``,
      ``dS/dv_n = (u_{n-1} - u_{n+1})/2``; ``s3 = Z* sqrt(a*/|S|)`` [mm], ``ds3 = -s3/(2|S|) sign(S) dS``;
    - ``alpha = (90/pi) atan2(A, B)`` [deg] with ``A = 2 mu11``, ``B = mu20 - mu02``;
      ``dA = (2 dv, 2 du)``, ``dB = (2 du, -2 dv)``. The kernel returns ``(A, B)`` and leaves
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


@kernel
def unwrap_half_turn(alpha_deg, previous_deg):
    """The representative of ``alpha`` modulo 180 deg nearest to the previous value (none: NaN)."""
    if np.isnan(previous_deg):
        return alpha_deg
    return alpha_deg + 180.0 * round((previous_deg - alpha_deg) / 180.0)


@kernel
def polygon_alpha(A, B, previous_deg):
    """alpha [deg] from :func:`polygon_features`' ``(A, B)``: ``(90/pi) atan2(A, B)``, unwrapped
    towards ``previous_deg`` (the last alpha, or NaN for none)."""
    return unwrap_half_turn(_ALPHA_SCALE * np.arctan2(A, B), previous_deg)


class FeatureSet:
    """A stack of image features of the target polygon: value and camera-twist Jacobian."""

    names: tuple[str, ...] = ()
    units: tuple[str, ...] = ()

    def __init__(self, camera: PinholeCamera, target_area: float, z_star: float, depth: str = "true",
                 depth_scale: float = 1.0):
        """target_area [m^2]; z_star [m]; depth: "true" | "s3" | "desired" (depths used in J_s);
        depth_scale multiplies those depths (a depth-estimation bias)."""
        self.camera = camera
        self.z_star = z_star
        self.a_star = camera.fx * camera.fy * target_area / z_star**2  # [px^2] parallel at Z*
        self.depth = depth
        self.depth_code = DEPTHS.index(depth)  # the depth model's code in :func:`polygon_features`
        self.depth_scale = float(depth_scale)

    @property
    def n(self) -> int:
        return len(self.names)

    def evaluate(self, Xc: np.ndarray, uv: np.ndarray, previous: np.ndarray | None = None):
        """Value ``s`` (n,) and ``J_s`` (n, 6) for vertices at camera coordinates Xc [m], pixels uv."""
        s, J_s, _ = self.evaluate_task(Xc, uv, previous, _NO_JOINTS)
        return s, J_s

    def evaluate_task(self, Xc: np.ndarray, uv: np.ndarray, previous: np.ndarray | None, cJ_c: np.ndarray):
        """``(s, J_s, J_t = J_s cJ_c)`` in one compiled call (:func:`polygon_features`)."""
        s, J_s, J_t, A, B = polygon_features(
            np.ascontiguousarray(Xc, dtype=float), np.ascontiguousarray(uv, dtype=float), self.n, self.z_star,
            self.a_star, self.depth_code, self.depth_scale, self.camera.fx, self.camera.fy, self.camera.cx,
            self.camera.cy, cJ_c,
        )
        if self.n == 4:
            s[3] = polygon_alpha(A, B, np.nan if previous is None else float(previous[3]))
        return s, J_s, J_t


_NO_JOINTS = np.zeros((6, 0))


class Features4Dof(FeatureSet):
    """``[u_c, v_c, s3 = Z* sqrt(a*/a), alpha]`` (Huang et al. 2023), units (px, px, mm, deg)."""

    names = ("u_c", "v_c", "s3", "alpha")
    units = ("px", "px", "mm", "deg")


class Features2Dof(FeatureSet):
    """``[u_c, v_c]`` [px]: image position only."""

    names = ("u_c", "v_c")
    units = ("px", "px")
