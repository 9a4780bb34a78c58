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
        return (X - p_c) @ R

    def project(self, Xc: np.ndarray) -> np.ndarray:
        """Camera-frame points (n, 3) -> pixels (n, 2) [px]."""
        Z = Xc[:, 2]
        uv = np.empty((Xc.shape[0], 2))
        uv[:, 0] = self.fx * Xc[:, 0] / Z + self.cx
        uv[:, 1] = self.fy * Xc[:, 1] / Z + self.cy
        return uv

    def visible(self, Xc: np.ndarray, uv: np.ndarray) -> bool:
        """In front of the camera and inside the image, for every point."""
        W, H = self.width, self.height
        return all(z > 0.0 for z in Xc[:, 2].tolist()) and all(
            0.0 <= u <= W and 0.0 <= v <= H for u, v in uv.tolist()
        )

    def pixel_interaction(self, uv: np.ndarray, Z: np.ndarray) -> np.ndarray:
        r"""Pixel interaction matrices (n, 2, 6): :math:`\dot{(u, v)} = L\,{}^c\mathcal{V}_c`.

        Columns in the paper's twist order ``[omega; v]`` (camera twist in {c}); for a static
        point with normalised coordinates ``x = (u - cx)/fx``, ``y = (v - cy)/fy`` and depth Z [m]:
        ``L_u = fx [xy, -(1 + x^2), y, -1/Z, 0, x/Z]``,
        ``L_v = fy [1 + y^2, -xy, -x, 0, -1/Z, y/Z]``.
        """
        fx, fy, cx, cy = self.fx, self.fy, self.cx, self.cy
        rows = []
        for (u, v), z in zip(uv.tolist(), Z.tolist()):  # plain floats: faster than numpy for 4 points
            x = (u - cx) / fx
            y = (v - cy) / fy
            iz = 1.0 / z
            rows.append((fx * (x * y), fx * -(1.0 + x * x), fx * y, fx * -iz, 0.0, fx * (x * iz)))
            rows.append((fy * (1.0 + y * y), fy * (-x * y), fy * -x, 0.0, fy * -iz, fy * (y * iz)))
        return np.array(rows).reshape(-1, 2, 6)
