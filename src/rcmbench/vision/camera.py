"""Pinhole camera at the scope tip (SPEC section 3).

Image origin top-left, u right, v down; ``fx = fy = (max(W, H)/2) / tan(theta/2)`` from the
view angle theta (CoppeliaSim's perspective angle), ``cx = W/2``, ``cy = H/2``. A point ``X``
in {s} has camera coordinates ``X_c = cR_s (X - p_c)`` and pixels ``u = fx X/Z + cx``,
``v = fy Y/Z + cy``.
"""

from __future__ import annotations

import numpy as np

from rcmbench.config import CameraConfig
from rcmbench.units import deg_to_rad


def camera_points(X, p_c, R):
    """``X_c = (X - p_c) sR_c`` for points (n, 3) in {s} [m]: rows in {c} [m]."""
    return np.dot(X - p_c, R)  # BLAS, as numpy's ``@``: bitwise numpy's result


def pixels(Xc, fx, fy, cx, cy):
    """``u = fx X/Z + cx``, ``v = fy Y/Z + cy`` [px] for camera-frame points (n, 3)."""
    n = Xc.shape[0]
    uv = np.empty((n, 2))
    for i in range(n):
        uv[i, 0] = fx * Xc[i, 0] / Xc[i, 2] + cx
        uv[i, 1] = fy * Xc[i, 1] / Xc[i, 2] + cy
    return uv


def in_view(Xc, uv, width, height):
    """Every point in front of the camera (Z > 0) and inside the image ``[0, W] x [0, H]``."""
    for i in range(Xc.shape[0]):
        if not (Xc[i, 2] > 0.0 and 0.0 <= uv[i, 0] <= width and 0.0 <= uv[i, 1] <= height):
            return False
    return True


def view(X, p_c, R, fx, fy, cx, cy, width, height):
    """The camera's whole look at points X in {s}: ``(X_c, uv, behind, visible)``; ``behind`` when
    any point has Z <= 0 (then uv is not meaningful)."""
    Xc = camera_points(X, p_c, R)
    behind = False
    for i in range(Xc.shape[0]):
        if Xc[i, 2] <= 0.0:
            behind = True
    uv = pixels(Xc, fx, fy, cx, cy)
    return Xc, uv, behind, (not behind) and in_view(Xc, uv, width, height)


def pixel_interaction_rows(uv, Z, fx, fy, cx, cy):
    r"""Stacked pixel interaction matrices (2n, 6): rows ``L_u, L_v`` of each point, camera twist
    ``[omega; v]`` in {c}; with ``x = (u - cx)/fx``, ``y = (v - cy)/fy`` and depth Z [m]:
    ``L_u = fx [xy, -(1 + x^2), y, -1/Z, 0, x/Z]``, ``L_v = fy [1 + y^2, -xy, -x, 0, -1/Z, y/Z]``."""
    n = uv.shape[0]
    L = np.empty((2 * n, 6))
    for i in range(n):
        x = (uv[i, 0] - cx) / fx
        y = (uv[i, 1] - cy) / fy
        iz = 1.0 / Z[i]
        L[2 * i, 0] = fx * (x * y)
        L[2 * i, 1] = fx * -(1.0 + x * x)
        L[2 * i, 2] = fx * y
        L[2 * i, 3] = fx * -iz
        L[2 * i, 4] = 0.0
        L[2 * i, 5] = fx * (x * iz)
        L[2 * i + 1, 0] = fy * (1.0 + y * y)
        L[2 * i + 1, 1] = fy * (-x * y)
        L[2 * i + 1, 2] = fy * -x
        L[2 * i + 1, 3] = 0.0
        L[2 * i + 1, 4] = fy * -iz
        L[2 * i + 1, 5] = fy * (y * iz)
    return L


class PinholeCamera:
    def __init__(self, cfg: CameraConfig):
        self.width, self.height = cfg.width, cfg.height
        self.fx = self.fy = (max(cfg.width, cfg.height) / 2.0) / np.tan(deg_to_rad(cfg.view_angle) / 2.0)
        self.cx, self.cy = cfg.width / 2.0, cfg.height / 2.0

    def intrinsics(self) -> dict:
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}

    @staticmethod
    def to_camera(X: np.ndarray, p_c: np.ndarray, R: np.ndarray) -> np.ndarray:
        """Points (n, 3) in {s} [m] -> {c} [m], with R = sR_c."""
        return camera_points(np.ascontiguousarray(X, dtype=float), p_c, R)

    def project(self, Xc: np.ndarray) -> np.ndarray:
        """Camera-frame points (n, 3) -> pixels (n, 2) [px]."""
        return pixels(np.ascontiguousarray(Xc, dtype=float), self.fx, self.fy, self.cx, self.cy)

    def visible(self, Xc: np.ndarray, uv: np.ndarray) -> bool:
        """In front of the camera and inside the image, for every point."""
        return bool(in_view(Xc, uv, float(self.width), float(self.height)))

    def view(self, X: np.ndarray, p_c: np.ndarray, R: np.ndarray):
        """``(X_c, uv, behind, visible)`` for points X (n, 3) in {s} [m], in one compiled call."""
        return view(X, p_c, R, self.fx, self.fy, self.cx, self.cy, float(self.width), float(self.height))
