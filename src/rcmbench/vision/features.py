"""Visual features from the four projected target vertices (SPEC section 4, paper Sec. V-B).

4-DoF ``s = [u_c, v_c, Z* sqrt(a*/a), alpha]`` in (px, px, mm, deg); 2-DoF ``s = [u_c, v_c]``.
Each feature set gives its value and ``J_s`` (n_f x 6), the map from the camera twist
``[omega; v]`` in {c} to ``s_dot``, by the chain rule through the vertices' pixel interaction
matrices; ``J_t = J_s cJ_c`` then maps joint velocities to ``s_dot``.

The feature vector stays in the paper's units (px, px, mm, deg) in the controller too: the
desired values, the gains K_s and the weight W_s are defined on it.
"""

from __future__ import annotations

import math

import numpy as np

from rcmbench.vision.camera import PinholeCamera

_ALPHA_SCALE = 90.0 / np.pi  # alpha [deg] = (90/pi) atan2(2 mu11, mu20 - mu02)


def polygon_moments(uv: np.ndarray) -> dict:
    """Centroid, signed area and second moments of the projected polygon, with their gradients.

    Plain Python floats: for four vertices this is several times faster than small-array numpy.
    Gradients are w.r.t. ``[u_1, v_1, ..., u_n, v_n]``:

    - ``S = 1/2 sum(u_n v_{n+1} - u_{n+1} v_n)`` (shoelace, px^2), ``dS/du_n = (v_{n+1} - v_{n-1})/2``,
      ``dS/dv_n = (u_{n-1} - u_{n+1})/2``;
    - ``A = 2 mu11``, ``B = mu20 - mu02`` with ``dA/du_n = 2 dv_n``, ``dA/dv_n = 2 du_n``,
      ``dB/du_n = 2 du_n``, ``dB/dv_n = -2 dv_n`` (``du_n = u_n - u_c``, ``dv_n = v_n - v_c``).
    """
    us = uv[:, 0].tolist()
    vs = uv[:, 1].tolist()
    n = len(us)
    uc = sum(us) / n
    vc = sum(vs) / n
    du = [x - uc for x in us]
    dv = [y - vc for y in vs]
    S = 0.0
    dS = [0.0] * (2 * n)
    for i in range(n):
        j, h = (i + 1) % n, i - 1
        S += us[i] * vs[j] - us[j] * vs[i]
        dS[2 * i] = 0.5 * (vs[j] - vs[h])
        dS[2 * i + 1] = 0.5 * (us[h] - us[j])
    A = 2.0 * sum(a * b for a, b in zip(du, dv))
    B = sum(a * a for a in du) - sum(b * b for b in dv)
    return {"n": n, "uc": uc, "vc": vc, "du": du, "dv": dv, "S": 0.5 * S, "dS": dS, "A": A, "B": B}


def centroid_and_jacobian(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u_c, v_c)`` and its derivative (2, 2n) w.r.t. ``[u_1, v_1, ..., u_n, v_n]``."""
    n = uv.shape[0]
    D = np.zeros((2, 2 * n))
    D[0, 0::2] = 1.0 / n
    D[1, 1::2] = 1.0 / n
    return uv.mean(axis=0), D


def _alpha_row(m: dict) -> tuple[float, list[float]]:
    """alpha [deg] in (-90, 90] and its gradient row, from :func:`polygon_moments`."""
    A, B, du, dv = m["A"], m["B"], m["du"], m["dv"]
    r2 = A * A + B * B
    row = [0.0] * (2 * m["n"])
    for i in range(m["n"]):
        # scale (B dA - A dB) / r2, with dA = (2 dv, 2 du) and dB = (2 du, -2 dv)
        row[2 * i] = _ALPHA_SCALE * (B * (2.0 * dv[i]) - A * (2.0 * du[i])) / r2
        row[2 * i + 1] = _ALPHA_SCALE * (B * (2.0 * du[i]) - A * (-2.0 * dv[i])) / r2
    return _ALPHA_SCALE * float(np.arctan2(A, B)), row


def desired_image_polygon(desired, width_mm: float, height_mm: float, fx: float) -> np.ndarray:
    """(4, 2) pixels of the target seen at the 4-DoF desired features ``(u, v, s3 [mm], alpha [deg])``,
    parallel to the image: the rectangle scaled by fx / s3, long side at alpha, centred on (u, v)."""
    u, v, s3, alpha = desired
    c, s = np.cos(np.radians(alpha)), np.sin(np.radians(alpha))
    w, h = width_mm, height_mm
    local = np.array([[w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2], [-w / 2, -h / 2]]) * fx / s3
    return local @ np.array([[c, s], [-s, c]]) + [u, v]


def unwrap_half_turn(alpha_deg: float, previous_deg: float | None) -> float:
    """The representative of ``alpha`` modulo 180 deg nearest to the previous value."""
    if previous_deg is None:
        return alpha_deg
    return alpha_deg + 180.0 * round((previous_deg - alpha_deg) / 180.0)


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
        self.depth_scale = depth_scale

    @property
    def n(self) -> int:
        return len(self.names)

    def image_gradient(self, uv: np.ndarray, previous: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Feature value (n,) and its derivative (n, 2m) w.r.t. the stacked vertex pixels."""
        raise NotImplementedError  # pragma: no cover - interface

    def evaluate(self, Xc: np.ndarray, uv: np.ndarray, previous: np.ndarray | None = None):
        """Value ``s`` (n,) and ``J_s`` (n, 6) for vertices at camera coordinates Xc [m], pixels uv."""
        s, G = self.image_gradient(uv, previous)
        Z = self.vertex_depths(Xc, uv)
        if self.depth_scale != 1.0:
            Z = Z * self.depth_scale
        L = self.camera.pixel_interaction(uv, Z)  # (m, 2, 6)
        return s, G @ L.reshape(-1, 6)

    def vertex_depths(self, Xc: np.ndarray, uv: np.ndarray) -> np.ndarray:
        """Depths [m] used in the interaction matrices: true, Z* sqrt(a*/a) ("s3"), or Z*."""
        if self.depth == "true":
            return Xc[:, 2]
        if self.depth == "desired":
            return np.full(Xc.shape[0], self.z_star)
        return np.full(Xc.shape[0], self.z_star * math.sqrt(self.a_star / abs(polygon_moments(uv)["S"])))


class Features4Dof(FeatureSet):
    """``[u_c, v_c, s3 = Z* sqrt(a*/a), alpha]`` (Huang et al. 2023), units (px, px, mm, deg)."""

    names = ("u_c", "v_c", "s3", "alpha")
    units = ("px", "px", "mm", "deg")

    def image_gradient(self, uv, previous):
        m = polygon_moments(uv)
        n = m["n"]
        S = m["S"]
        a = abs(S)
        s3 = 1e3 * self.z_star * math.sqrt(self.a_star / a)  # [mm]
        k3 = -0.5 * s3 / a * (1.0 if S > 0 else -1.0 if S < 0 else 0.0)
        alpha, dalpha = _alpha_row(m)
        alpha = unwrap_half_turn(alpha, None if previous is None else float(previous[3]))
        inv = 1.0 / n
        G = np.array((
            [inv, 0.0] * n,
            [0.0, inv] * n,
            [g * k3 for g in m["dS"]],
            dalpha,
        ))
        return np.array((m["uc"], m["vc"], s3, alpha)), G


class Features2Dof(FeatureSet):
    """``[u_c, v_c]`` [px]: image position only."""

    names = ("u_c", "v_c")
    units = ("px", "px")

    def image_gradient(self, uv, previous):
        c, Dc = centroid_and_jacobian(uv)
        return np.array(c), Dc
