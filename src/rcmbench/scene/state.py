"""The kinematic state at one configuration: what features, RCM models and controllers read (SI)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(slots=True)
class KinematicState:
    """Everything the features, RCM models and controllers need at one configuration (SI).

    Jacobians are for the arm's N joints; twists in the paper's order [omega; v].
    """

    q: np.ndarray  # [rad] (N,)
    p_b: np.ndarray  # connector position in {s} [m]
    p_e: np.ndarray  # distal end / camera position in {s} [m]
    R: np.ndarray  # sR_b = sR_e = sR_c (3x3)
    bJ_b: np.ndarray  # body Jacobian of {b}, 6xN, [omega; v] in {b}
    eJ_e: np.ndarray  # body Jacobian of {e}, 6xN, [omega; v] in {e}
    cJ_c: np.ndarray  # body Jacobian of {c}, 6x(N + n_bend), [omega; v] in {c}
    L_rod: float  # [m]
    p_c: np.ndarray  # camera position in {s} [m] (= p_e for a rigid scope)
    R_c: np.ndarray  # sR_c (= R for a rigid scope)

    @property
    def z_b(self) -> np.ndarray:
        """Shaft axis in {s} (unit)."""
        return self.R[:, 2]

    @property
    def J_b(self) -> np.ndarray:
        """Linear velocity of b in {s}, 3xN [m/s per rad/s]: ``R bJ_b[v]``."""
        return self.R @ self.bJ_b[3:]

    @property
    def J_e(self) -> np.ndarray:
        """Linear velocity of e in {s}, 3xN: ``R eJ_e[v]``."""
        return self.R @ self.eJ_e[3:]
