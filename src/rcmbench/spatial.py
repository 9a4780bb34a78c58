"""Small spatial-algebra helpers shared by the scene, the RCM models and the controllers.

Twists in rcmbench follow the paper's order ``[omega; v]``; pinocchio orders ``[v; omega]``.
The conversion lives here, in ``PAPER_ROWS`` / :func:`pin_to_paper_twist_rows`, and nowhere else.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def skew(p: np.ndarray) -> np.ndarray:
    r"""Skew-symmetric matrix :math:`[p]_\times` with :math:`[p]_\times w = p \times w`."""
    x, y, z = p
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def pose_matrix(xyz_m, rpy_rad) -> np.ndarray:
    """Homogeneous 4x4 transform from a translation [m] and roll-pitch-yaw angles [rad].

    The rotation is ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (extrinsic x-y-z), as in URDF.
    """
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy_rad).as_matrix()
    T[:3, 3] = xyz_m
    return T


PAPER_ROWS = np.array([3, 4, 5, 0, 1, 2])  # rows of a pinocchio [v; omega] twist, in [omega; v] order


def pin_to_paper_twist_rows(J_pin: np.ndarray) -> np.ndarray:
    """Reorder a 6xN pinocchio Jacobian ``[v; omega]`` into the paper's ``[omega; v]``."""
    return J_pin[PAPER_ROWS]
