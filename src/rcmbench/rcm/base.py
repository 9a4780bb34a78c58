"""The one interface every RCM formulation answers (SPEC section 5, paper Eq. (unified)).

``J_rcm u_dot = v_rcm,des`` with N_rcm rows over the decision vector u (Theta, plus lambda_3 for
RCM 3). Each model also says where it thinks the RCM point is (``p_rcm``) and its lambda.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcmbench.config import RcmConfig
from rcmbench.jit import kernel
from rcmbench.scene.state import KinematicState


@dataclass
class RcmTerms:
    J: np.ndarray  # (N_rcm, N_u)
    v_des: np.ndarray  # (N_rcm,) [m/s]
    p_rcm: np.ndarray  # (3,) the model's RCM point in {s} [m]
    lam: float  # the model's lambda = L_out / L_rod


class RcmModel:
    """Base class. Subclasses set ``label`` and ``terms``, a compiled kernel with the one signature
    ``terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lambda_3, p_tro, K_rcm, closed_loop, N_rcm, plane_rcm,
    const_lambda) -> (J_rcm, v_rcm,des, p_rcm, lambda)`` (SI, Jacobians over the arm joints and the
    extra variables); :meth:`evaluate` calls it, and so does the simulator's step
    (:mod:`rcmbench.sim.step`)."""

    label = ""
    extra_variables = 0  # decision variables beyond the joints (lambda_3 for RCM 3)
    terms = None  # staticmethod(kernel) with the signature above

    def __init__(self, cfg: RcmConfig, gain: float, p_tro: np.ndarray):
        self.cfg = cfg
        self.gain = gain  # K_rcm [1/s]
        self.p_tro = np.asarray(p_tro, dtype=float)

    # ---- validation hooks (called by the config layer, before anything runs) -------------
    @classmethod
    def check_options(cls, cfg: RcmConfig) -> None:
        """Raise ValueError naming the option when ``cfg`` is not a valid variant of this model."""

    @classmethod
    def rows(cls, cfg: RcmConfig) -> int:
        """N_rcm, the number of constraint rows."""
        return cfg.n_rcm

    # ---- per step ---------------------------------------------------------------------------
    def initial_extra(self, kin: KinematicState) -> np.ndarray:
        """Initial value of the extra decision variables."""
        return np.zeros(self.extra_variables)

    def extra_bounds(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(self.extra_variables), np.zeros(self.extra_variables)

    def kernel_arguments(self) -> tuple:
        """``(p_tro, K_rcm, closed_loop, N_rcm, plane_rcm, const_lambda)`` for :attr:`terms`."""
        c = self.cfg
        return self.p_tro, float(self.gain), bool(c.closed_loop), int(c.n_rcm), c.plane == "rcm", bool(c.const_lambda)

    def evaluate(self, kin: KinematicState, extra: np.ndarray) -> RcmTerms:
        lam3 = float(extra[0]) if len(extra) else 0.0
        J, v, p_rcm, lam = self.terms(kin.p_b, kin.p_e, kin.R, kin.bJ_b, kin.eJ_e, kin.L_rod, lam3, *self.kernel_arguments())
        return RcmTerms(J=J, v_des=v, p_rcm=p_rcm, lam=lam)

    def projection_lambda(self, kin: KinematicState) -> float:
        """lambda of the trocar's projection onto the shaft: z_b^T (p_tro - p_b) / L_rod."""
        return float(kin.z_b @ (self.p_tro - kin.p_b)) / kin.L_rod

    def desired_velocity(self, error: np.ndarray) -> np.ndarray:
        """K_rcm e in closed loop, 0 in open loop."""
        return self.gain * error if self.cfg.closed_loop else np.zeros_like(error)


@kernel
def line_distance(p, p_b, z_b):
    """Distance [m] from p to the line through p_b along the unit z_b: ``|(p - p_b) x z_b|``."""
    a1, a2, a3 = p[0] - p_b[0], p[1] - p_b[1], p[2] - p_b[2]
    b1, b2, b3 = z_b[0], z_b[1], z_b[2]
    c = np.array((a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1))
    return np.sqrt(np.dot(c, c))  # np.linalg.norm's own formula for a vector


@kernel
def shaft_lambda(p, p_b, p_e):
    """lambda_geo = (p_e - p_b)^T (p - p_b) / |p_e - p_b|^2: where p projects on the shaft b->e
    (0 at the connector b, 1 at the tip e), whatever the RCM model (SPEC section 5)."""
    a = p_e - p_b
    return np.dot(a, p - p_b) / np.dot(a, a)


@kernel
def segment_distance(p, p_b, p_e, lam_geo):
    """Distance [m] from p to the shaft *segment* b->e, with ``lam_geo`` = :func:`shaft_lambda`:
    to the shaft line (:func:`line_distance`) while p projects between b and e, to the nearer end
    otherwise (the pivot distance d_pivot, growing without bound once the shaft has left p)."""
    if lam_geo < 0.0:
        d = p - p_b
    elif lam_geo > 1.0:
        d = p - p_e
    else:
        a = p_e - p_b
        return line_distance(p, p_b, a / np.sqrt(np.dot(a, a)))
    return np.sqrt(np.dot(d, d))


def pivot_distance(kin: KinematicState, p_tro: np.ndarray) -> float:
    """d_pivot [m]: distance from p_tro to the shaft segment from b to e."""
    p = np.asarray(p_tro, dtype=float)
    return float(segment_distance(p, kin.p_b, kin.p_e, shaft_lambda(p, kin.p_b, kin.p_e)))


def _refuse(condition: bool, message: str) -> None:
    if condition:
        raise ValueError(message)
