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

from rcmbench.vision.camera import PinholeCamera

_ALPHA_SCALE = 90.0 / np.pi  # alpha [deg] = (90/pi) atan2(2 mu11, mu20 - mu02)


def centroid_and_jacobian(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u_c, v_c)`` and its derivative (2, 2n) w.r.t. ``[u_1, v_1, ..., u_n, v_n]``."""
    n = uv.shape[0]
    D = np.zeros((2, 2 * n))
    D[0, 0::2] = 1.0 / n
    D[1, 1::2] = 1.0 / n
    return uv.mean(axis=0), D


def signed_area_and_gradient(uv: np.ndarray) -> tuple[float, np.ndarray]:
    """Shoelace area ``S = 1/2 sum(u_n v_{n+1} - u_{n+1} v_n)`` [px^2] and dS/d[u_1, v_1, ...]."""
    u, v = uv[:, 0], uv[:, 1]
    un, vn = np.roll(u, -1), np.roll(v, -1)
    up, vp = np.roll(u, 1), np.roll(v, 1)
    S = 0.5 * float(np.sum(u * vn - un * v))
    g = np.empty(2 * uv.shape[0])
    g[0::2] = 0.5 * (vn - vp)
    g[1::2] = 0.5 * (up - un)
    return S, g


def orientation_and_gradient(uv: np.ndarray) -> tuple[float, np.ndarray]:
    """``alpha = (90/pi) atan2(2 mu11, mu20 - mu02)`` [deg] in (-90, 90] and d alpha/d[u_1, v_1, ...]."""
    du = uv[:, 0] - uv[:, 0].mean()
    dv = uv[:, 1] - uv[:, 1].mean()
    A = 2.0 * float(np.sum(du * dv))
    B = float(np.sum(du * du) - np.sum(dv * dv))
    dA = np.empty(2 * uv.shape[0])
    dB = np.empty(2 * uv.shape[0])
    dA[0::2], dA[1::2] = 2.0 * dv, 2.0 * du
    dB[0::2], dB[1::2] = 2.0 * du, -2.0 * dv
    r2 = A * A + B * B
    return _ALPHA_SCALE * float(np.arctan2(A, B)), _ALPHA_SCALE * (B * dA - A * dB) / r2


def unwrap_half_turn(alpha_deg: float, previous_deg: float | None) -> float:
    """The representative of ``alpha`` modulo 180 deg nearest to the previous value."""
    if previous_deg is None:
        return alpha_deg
    return alpha_deg + 180.0 * round((previous_deg - alpha_deg) / 180.0)


class FeatureSet:
    """A stack of image features of the target polygon: value and camera-twist Jacobian."""

    names: tuple[str, ...] = ()
    units: tuple[str, ...] = ()

    def __init__(self, camera: PinholeCamera, target_area: float, z_star: float, depth: str = "true"):
        """target_area [m^2]; z_star [m]; depth: "true" | "s3" | "desired" (depths used in J_s)."""
        self.camera = camera
        self.z_star = z_star
        self.a_star = camera.fx * camera.fy * target_area / z_star**2  # [px^2] parallel at Z*
        self.depth = depth

    @property
    def n(self) -> int:
        return len(self.names)

    def image_gradient(self, uv: np.ndarray, previous: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Feature value (n,) and its derivative (n, 2m) w.r.t. the stacked vertex pixels."""
        raise NotImplementedError  # pragma: no cover - interface

    def evaluate(self, Xc: np.ndarray, uv: np.ndarray, previous: np.ndarray | None = None):
        """Value ``s`` (n,) and ``J_s`` (n, 6) for vertices at camera coordinates Xc [m], pixels uv."""
        s, G = self.image_gradient(uv, previous)
        L = self.camera.pixel_interaction(uv, self.vertex_depths(Xc, uv))  # (m, 2, 6)
        return s, G @ L.reshape(-1, 6)

    def vertex_depths(self, Xc: np.ndarray, uv: np.ndarray) -> np.ndarray:
        """Depths [m] used in the interaction matrices: true, Z* sqrt(a*/a) ("s3"), or Z*."""
        if self.depth == "true":
            return Xc[:, 2]
        if self.depth == "desired":
            return np.full(Xc.shape[0], self.z_star)
        S, _ = signed_area_and_gradient(uv)
        return np.full(Xc.shape[0], self.z_star * np.sqrt(self.a_star / abs(S)))


class Features4Dof(FeatureSet):
    """``[u_c, v_c, s3 = Z* sqrt(a*/a), alpha]`` (Huang et al. 2023), units (px, px, mm, deg)."""

    names = ("u_c", "v_c", "s3", "alpha")
    units = ("px", "px", "mm", "deg")

    def image_gradient(self, uv, previous):
        c, Dc = centroid_and_jacobian(uv)
        S, dS = signed_area_and_gradient(uv)
        a = abs(S)
        s3 = 1e3 * self.z_star * np.sqrt(self.a_star / a)  # [mm]
        ds3 = -0.5 * s3 / a * np.sign(S) * dS
        alpha, dalpha = orientation_and_gradient(uv)
        alpha = unwrap_half_turn(alpha, None if previous is None else float(previous[3]))
        s = np.array([c[0], c[1], s3, alpha])
        return s, np.vstack((Dc, ds3, dalpha))


class Features2Dof(FeatureSet):
    """``[u_c, v_c]`` [px]: image position only."""

    names = ("u_c", "v_c")
    units = ("px", "px")

    def image_gradient(self, uv, previous):
        c, Dc = centroid_and_jacobian(uv)
        return np.array(c), Dc
