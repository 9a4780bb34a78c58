"""The flexible scope's bending section between the shaft end {e} and the camera {c}.

Constant curvature, length L_bend, two bending angles ``theta = (theta_x, theta_y)`` [rad]
forming the rotation vector ``omega = (theta_x, theta_y, 0)`` of {c} relative to {e}:

``eR_c = exp([omega]x)``, ``ep_c = L (1 - cos phi)/phi^2 (theta_y, -theta_x, 0) + L (sin phi / phi) z``
with ``phi = |theta|`` (the tip follows the arc; its tangent is z of {c}). The parametrisation
is regular at the straight pose (series below phi = 1e-4), where the section is a straight
extension of the shaft by L_bend.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

_SMALL = 1e-4


def _shape_functions(phi: float) -> tuple[float, float, float, float]:
    """g = (1 - cos phi)/phi^2, h = sin phi/phi, g'(phi)/phi, h'(phi)/phi."""
    if phi < _SMALL:
        p2 = phi * phi
        return 0.5 - p2 / 24.0, 1.0 - p2 / 6.0, -1.0 / 12.0 + p2 / 180.0, -1.0 / 3.0 + p2 / 30.0
    c, s = math.cos(phi), math.sin(phi)
    return (1.0 - c) / phi**2, s / phi, (phi * s - 2.0 * (1.0 - c)) / phi**4, (phi * c - s) / phi**3


class BendingSection:
    """Pose of {c} in {e} and its body Jacobian w.r.t. theta (6x2, twist order [omega; v])."""

    def __init__(self, L_bend: float):
        self.L = L_bend  # [m]

    def pose(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tx, ty = float(theta[0]), float(theta[1])
        phi = math.hypot(tx, ty)
        g, h, _, _ = _shape_functions(phi)
        R = pin.exp3(np.array([tx, ty, 0.0]))
        p = self.L * np.array([g * ty, -g * tx, h])
        return R, p

    def jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eR_c, ep_c, J) with J the body twist of {c} per unit theta_dot."""
        tx, ty = float(theta[0]), float(theta[1])
        phi = math.hypot(tx, ty)
        g, h, gp, hp = _shape_functions(phi)
        omega = np.array([tx, ty, 0.0])
        R = pin.exp3(omega)
        p = self.L * np.array([g * ty, -g * tx, h])
        L = self.L
        # dp/dtheta_x, dp/dtheta_y (d phi / d theta_i = theta_i / phi; gp, hp already divided by phi)
        dpx = L * np.array([gp * tx * ty, -gp * tx * tx - g, hp * tx])
        dpy = L * np.array([gp * ty * ty + g, -gp * ty * tx, hp * ty])
        J = np.empty((6, 2))
        J[:3] = pin.Jexp3(omega)[:, :2]
        J[3:] = R.T @ np.column_stack((dpx, dpy))
        return R, p, J

    def arc(self, theta: np.ndarray, n: int = 8) -> np.ndarray:
        """(n + 1, 3) points of the bent section in {e} [m], from {e} to {c}."""
        return np.array([BendingSection(self.L * k / n).pose(np.asarray(theta) * k / n)[1] for k in range(n + 1)])
