"""``s = [u_c, v_c, s3]``, the image centroid and the area-based depth (a feature set for rcmbench).

The first three of rcmbench's 4-DoF features, leaving the roll about the optical axis free:
``s3 = Z* sqrt(a*/a)`` [mm] with ``a`` the polygon's image area. Values and Jacobian from
rcmbench's public polygon kernel (its rows 1-3).
"""

from __future__ import annotations

import numpy as np

from rcmbench.vision.features import FeatureSet, polygon_features


def centroid_depth(Xc, uv, s_prev, params, cJ_c):
    """``(s, J_s, J_t)`` of ``[u_c, v_c, s3]``; ``params`` as rcmbench's ``FeatureSet.parameters``."""
    _, z_star, a_star, depth_code, depth_scale, fx, fy, cx, cy = params
    s, J_s, J_t, _, _ = polygon_features(Xc, uv, 4, z_star, a_star, int(depth_code), depth_scale, fx, fy, cx, cy, cJ_c)
    return np.array(s[:3]), np.ascontiguousarray(J_s[:3]), np.ascontiguousarray(J_t[:3])


class CentroidDepth(FeatureSet):
    names = ("u_c", "v_c", "s3")
    units = ("px", "px", "mm")
    defaults = (128.0, 128.0, 100.0)
    metric_names = ("u", "v", "s3")
    moving_band = (2.0, 2.0, 1.0)
    static_band = (1.0, 1.0, 1.0)
    features = staticmethod(centroid_depth)
