"""The interface every RCM formulation implements (SPEC section 5 and 10, paper Eq. (unified)).

An RCM model gives, each step, rows over the decision vector u (Theta, plus its extra variables
such as lambda_3 for RCM 3): equalities ``J_rcm u_dot = v_rcm,des`` (RCM 1-3), or, for a model
with ``inequality = True``, inequalities ``J_rcm u_dot <= v_rcm,des`` (the VFI). It also says
where it thinks the RCM point is (``p_rcm``) and its lambda.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcmbench.config import RcmConfig
from rcmbench.scene.state import KinematicState


@dataclass
class RcmTerms:
    J: np.ndarray  # (N_rcm, N_u)
    v_des: np.ndarray  # (N_rcm,) [m/s] (an inequality model: the rows' upper bounds, in the rows' units)
    p_rcm: np.ndarray  # (3,) the model's RCM point in {s} [m]
    lam: float  # the model's lambda = L_out / L_rod


@dataclass(frozen=True)
class DeclaredBound:
    """A bound a model declares on one of the trace's columns (SPEC section 5): the run is watched for it and
    a run that exceeds it says so (``bound_exceeded``), whatever its termination. ``limit`` is in the
    column's unit (``unit``, as the trace: mm for d_pivot); ``upper``: the column must stay at or below it."""

    name: str  # the [rcm] field that sets it, e.g. "rcm.r_max"
    column: str  # the trace column it bounds, e.g. "d_pivot"
    limit: float
    unit: str
    upper: bool = True


class RcmModel:
    """An RCM formulation. A model is one module: a subclass that sets

    - ``label`` (its legend), ``terms`` (the function below, as a ``staticmethod``, in plain
      numpy: the engine calls it through its adapter, :mod:`rcmbench.sim.engine_parts`), and where it differs from the defaults:
    - ``extra_variables`` (decision variables beyond the joints, with :meth:`initial_extra` and
      :meth:`extra_bounds`), ``inequality`` (rows are ``<=``), ``rows(cfg)`` (N_rcm),
      ``check_options(cfg)`` (refuse an invalid ``[rcm]`` table before anything runs),
      ``parameters()`` (the float vector its ``terms`` reads), ``controllers`` (the controller names
      it runs with; None: every controller that accepts its kind of rows), ``option_fields`` (the
      optional ``[rcm]`` fields it reads: ``r_max``, ``eta``, ``lambda_min``, ``lambda_max``, and
      ``options``, a table of a plug-in's own numbers; any other set field is refused),
      ``option_defaults`` (the names ``[rcm] options`` may give, with their defaults: :attr:`own_options`;
      any other name is refused), ``effective_options(cfg)`` (those fields as the model reads them,
      defaults filled in: run.json records them), ``check_period(cfg, dt)`` (refuse a table that
      does not suit the control period dt [s]), ``declared_bounds(cfg)`` (the bounds the model
      promises to keep, :class:`DeclaredBound`: a run that exceeds one says so).

    ``terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lambda_3, p_tro, params) -> (J_rcm, v_rcm,des, p_rcm,
    lambda)``: SI units; ``p_b``, ``p_e`` the shaft's ends and ``R`` its orientation in {s},
    ``bJ_b``, ``eJ_e`` the body Jacobians ([omega; v]) of {b} and {e} over the arm's joints,
    ``lambda_3`` the first extra variable (0 without), ``p_tro`` the trocar as the controller
    believes it, ``params`` this model's :meth:`parameters`. ``J_rcm`` has one column per joint and
    per extra variable. :meth:`evaluate` calls it; so does the simulator's step.
    """

    label = ""
    extra_variables = 0  # decision variables beyond the joints (lambda_3 for RCM 3)
    inequality = False  # rows are J u_dot <= v (True) or J u_dot = v (False)
    controllers: frozenset[str] | None = None  # controller names this model runs with (None: any that fits)
    option_fields: frozenset[str] = frozenset()  # the optional [rcm] fields it reads (config.OPTIONAL_RCM_FIELDS)
    example_options: dict = {}  # a valid [rcm] table's other fields, for the registry-wide tests
    option_defaults: dict[str, float] = {}  # the names [rcm] options may set, and their defaults
    terms = None  # staticmethod(function) with the signature above

    def __init__(self, cfg: RcmConfig, gain: float, p_tro: np.ndarray):
        self.cfg = cfg
        self.gain = gain  # K_rcm [1/s]
        self.p_tro = np.asarray(p_tro, dtype=float)

    @property
    def own_options(self) -> dict[str, float]:
        """``option_defaults`` overlaid with the scenario's ``[rcm] options``."""
        return {**self.option_defaults, **self.cfg.options}

    # ---- validation hooks (called by the config layer, before anything runs) -------------
    @classmethod
    def check_options(cls, cfg: RcmConfig) -> None:
        """Raise ValueError naming the option when ``cfg`` is not a valid variant of this model."""

    @classmethod
    def check_period(cls, cfg: RcmConfig, dt: float) -> None:
        """Raise ValueError naming the option when ``cfg`` does not suit the control period ``dt`` [s]."""

    @classmethod
    def effective_options(cls, cfg: RcmConfig) -> dict:
        """The optional ``[rcm]`` fields this model reads, as it reads them (None: not set, or no bound)."""
        return {k: getattr(cfg, k) for k in sorted(cls.option_fields)}

    @classmethod
    def declared_bounds(cls, cfg: RcmConfig) -> tuple[DeclaredBound, ...]:
        """The bounds this model declares (none by default)."""
        return ()

    @classmethod
    def rows(cls, cfg: RcmConfig) -> int:
        """N_rcm, the number of constraint rows."""
        return cfg.n_rcm

    # ---- per run and per step -------------------------------------------------------------
    def initial_extra(self, kin: KinematicState) -> np.ndarray:
        """Initial value of the extra decision variables."""
        return np.zeros(self.extra_variables)

    def extra_bounds(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(self.extra_variables), np.zeros(self.extra_variables)

    def parameters(self) -> np.ndarray:
        """The float vector ``terms`` reads. The bundled RCM 1-3 share ``[K_rcm [1/s], closed loop,
        N_rcm, plane is "rcm", constant lambda]`` (flags as 0/1)."""
        c = self.cfg
        return np.array([self.gain, c.closed_loop, c.n_rcm, c.plane == "rcm", c.const_lambda], dtype=float)

    def evaluate(self, kin: KinematicState, extra: np.ndarray) -> RcmTerms:
        lam3 = float(extra[0]) if len(extra) else 0.0
        J, v, p_rcm, lam = self.terms(kin.p_b, kin.p_e, kin.R, kin.bJ_b, kin.eJ_e, kin.L_rod, lam3, self.p_tro,
                                      self.parameters())
        return RcmTerms(J=np.asarray(J), v_des=np.asarray(v), p_rcm=np.asarray(p_rcm), lam=float(lam))

    def margins(self, kin: KinematicState) -> np.ndarray | None:
        """An inequality model's margins m(u) >= 0 [m] (rows ``J u_dot <= eta m``) for the step's
        corrections (:mod:`rcmbench.sim.corrections`), or None: nothing to correct (the default)."""
        return None

    def row_function(self, kin0: KinematicState, terms0: RcmTerms):
        """``f(kin, extra)``: the quantity whose rate the rows are, ``J_rcm u_dot = d f/dt`` at the state
        of ``kin0`` (with what the model holds fixed over a step frozen there, e.g. lambda or the
        frame {rcm}). The registry-wide tests compare ``J_rcm`` with its finite differences."""
        raise NotImplementedError(f"{type(self).__name__}.row_function")

    def projection_lambda(self, kin: KinematicState) -> float:
        """lambda of the trocar's projection onto the shaft: z_b^T (p_tro - p_b) / L_rod."""
        return float(kin.z_b @ (self.p_tro - kin.p_b)) / kin.L_rod

    def desired_velocity(self, error: np.ndarray) -> np.ndarray:
        """K_rcm e in closed loop, 0 in open loop."""
        return self.gain * error if self.cfg.closed_loop else np.zeros_like(error)


def line_distance(p, p_b, z_b):
    """Distance [m] from p to the line through p_b along the unit z_b: ``|(p - p_b) x z_b|``."""
    a1, a2, a3 = p[0] - p_b[0], p[1] - p_b[1], p[2] - p_b[2]
    b1, b2, b3 = z_b[0], z_b[1], z_b[2]
    c = np.array((a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1))
    return np.sqrt(np.dot(c, c))  # np.linalg.norm's own formula for a vector


def shaft_lambda(p, p_b, p_e):
    """lambda_geo = (p_e - p_b)^T (p - p_b) / |p_e - p_b|^2: where p projects on the shaft b->e
    (0 at the connector b, 1 at the tip e), whatever the RCM model (SPEC section 5)."""
    a = p_e - p_b
    return np.dot(a, p - p_b) / np.dot(a, a)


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
