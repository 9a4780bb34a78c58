"""The camera image at one instant, as the simulated camera sees it: the projected target, where the
desired features would put it, and the centroid. One drawing for the live view, the replay and the
exported animations (an RGB array; pixels as the camera's, u right, v down)."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

BACKGROUND = (31, 31, 31)
TARGET = (46, 160, 67)
DESIRED = (255, 255, 255)
CENTROID = (255, 221, 0)
COLOURS = (BACKGROUND, TARGET, DESIRED, CENTROID)  # every colour the image has


def camera_image(width: int, height: int, corners_px: np.ndarray, desired_uv: np.ndarray,
                 desired_poly_px: np.ndarray | None = None, visible: bool = True, scale: int = 1) -> np.ndarray:
    """(height*scale, width*scale, 3) uint8.

    corners_px: (4, 2) projected target corners [px] (NaN when not projected); desired_uv: (2,) desired
    centroid [px]; desired_poly_px: (4, 2) the target at the desired 4-DoF features [px], if any.
    """
    img = Image.new("RGB", (width * scale, height * scale), BACKGROUND)
    d = ImageDraw.Draw(img)
    k = float(scale)
    uv = np.asarray(corners_px, dtype=float)
    if visible and np.all(np.isfinite(uv)):
        d.polygon([(float(u) * k, float(v) * k) for u, v in uv], fill=TARGET)
        cu, cv = uv.mean(axis=0) * k
        r = 5 * k
        d.line([(cu - r, cv), (cu + r, cv)], fill=CENTROID, width=max(1, scale))
        d.line([(cu, cv - r), (cu, cv + r)], fill=CENTROID, width=max(1, scale))
    if desired_poly_px is not None and np.all(np.isfinite(desired_poly_px)):
        p = [(float(u) * k, float(v) * k) for u, v in desired_poly_px]
        for a, b in zip(p, p[1:] + p[:1]):
            _dashed(d, a, b, dash=4 * k, fill=DESIRED, width=max(1, scale))
    du, dv = np.asarray(desired_uv, dtype=float) * k
    if np.isfinite(du) and np.isfinite(dv):
        r = 4 * k
        d.line([(du - r, dv - r), (du + r, dv + r)], fill=DESIRED, width=max(1, scale))
        d.line([(du - r, dv + r), (du + r, dv - r)], fill=DESIRED, width=max(1, scale))
    return np.asarray(img)


def _dashed(d: ImageDraw.ImageDraw, a, b, dash: float, **kw) -> None:
    a, b = np.asarray(a), np.asarray(b)
    n = max(int(np.linalg.norm(b - a) / dash), 1)
    for i in range(0, n, 2):
        d.line([tuple(a + (b - a) * i / n), tuple(a + (b - a) * min(i + 1, n) / n)], **kw)
