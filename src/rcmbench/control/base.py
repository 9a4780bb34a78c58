"""The problem every controller solves, and what it returns (SPEC section 6).

Each step the simulator builds one :class:`ControlProblem` from the features and the RCM
model; a controller turns it into ``u_dot``. Bounds are a box on ``u_dot`` that already merges
the joint position limits (through dt), the velocity limits and lambda_3 in (0, 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np



class SolveStatus(str, Enum):
    OK = "ok"  # the controller's own law was applied
    FALLBACK = "fallback"  # its problem was infeasible or failed; a documented fallback was applied
    FAILED = "failed"  # even the fallback failed; u_dot = 0 (the simulator stops the run)


LEVEL_OK, LEVEL1_FAILED, LEVEL2_FAILED = 0, 1, 2  # outcome codes of the RCM-first hierarchy (QP 3, fallbacks)


@dataclass
class ControlProblem:
    """One step's data. Rows of ``J_t`` in (px, px, mm, deg)/s, of ``J_rcm`` in m/s."""

    J_t: np.ndarray  # (N_f, N_u)
    sdot_des: np.ndarray  # (N_f,)
    J_rcm: np.ndarray  # (N_rcm, N_u)
    v_rcm_des: np.ndarray  # (N_rcm,)
    lb: np.ndarray  # (N_u,) lower bound on u_dot
    ub: np.ndarray  # (N_u,) upper bound on u_dot
    W_u: np.ndarray  # (N_u,) diagonal
    W_s: np.ndarray  # (N_f,) diagonal
    W_rcm: np.ndarray  # (N_rcm,) diagonal
    # What the IK law needs besides (rigid scope, RCM 2 geometry):
    J_s: np.ndarray | None = None  # (N_f, 6) feature Jacobian w.r.t. the camera twist [omega; v]
    bJ_b: np.ndarray | None = None  # (6, N) body Jacobian of {b}, [omega; v]
    L_rod: float = 0.0  # [m]
    lam: float = 0.0  # current lambda = L_out / L_rod
    u_pref: np.ndarray | None = None  # (N_u,) preferred velocity of a posture task (None: none)
    rcm_inequality: bool = False  # the RCM rows are J_rcm u_dot <= v_rcm_des (an inequality model)

    def preferred(self) -> np.ndarray:
        """The posture task's preferred velocity, zeros without one."""
        return np.zeros(self.n_u) if self.u_pref is None else self.u_pref

    @property
    def n_u(self) -> int:
        return self.J_t.shape[1]


@dataclass(slots=True)
class ControlResult:
    u_dot: np.ndarray
    status: SolveStatus = SolveStatus.OK
    note: str = ""


def velocity_bounds(u, u_min, u_max, udot_max, dt):
    """The box on u_dot, ``max(-udot_max, (u_min - u)/dt) <= u_dot <= min(udot_max, (u_max - u)/dt)``
    (lower clipped to upper): ``(lb, ub)``."""
    ub = np.minimum(udot_max, (u_max - u) / dt)
    lb = np.minimum(np.maximum(-udot_max, (u_min - u) / dt), ub)
    return lb, ub


def command_bounds(u, u_min, u_max, udot_max, dt, K_s, s, s_des):
    """:func:`velocity_bounds` and the task's desired rate ``s_dot_des = -K_s (s - s*)``."""
    lb, ub = velocity_bounds(u, u_min, u_max, udot_max, dt)
    sdot = np.empty(s.size)
    for i in range(s.size):
        sdot[i] = -K_s[i] * (s[i] - s_des[i])
    return lb, ub, sdot


_NONE_2D = np.zeros((0, 0))


def _step_array(a) -> np.ndarray:
    """``a`` as a writeable C-ordered float64 array (itself when it is one)."""
    a = np.ascontiguousarray(a, dtype=float)
    return a if a.flags.writeable else a.copy()


class Controller:
    """A velocity-level controller: from the task (``J_t``, ``s_dot_des``, weights), the RCM rows and
    the box to ``u_dot`` and a status. A controller is one module: a subclass that sets ``label``,
    ``law`` (the function below, as a ``staticmethod``, in plain numpy: the engine calls it
    through its adapter, :mod:`rcmbench.sim.engine_parts`) and, where it differs from the defaults, ``bounded`` (it honours lb/ub),
    ``accepts_inequalities`` (it can run a model whose rows are ``J_rcm u_dot <= v``), ``enforces``
    (the rows it meets exactly when no bound is active, tested), ``serves_posture`` (it serves
    ``u_pref``; a posture task is refused otherwise),
    ``check_scenario`` (refuse what it cannot run, before anything runs), ``result`` and
    ``option_defaults`` (the options it reads, with their defaults: ``[controller] options`` may set
    those names only; a law of a controller with options gets them, defaults overlaid with the
    scenario's, as a 16th argument ``options``, a dict).

    ``law(J_t, J_rcm, s_dot_des, v_rcm_des, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lambda,
    u_pref, rcm_inequality) -> (u_dot, exitflag, fallback_code, fallback_flag)``: rows of ``J_t`` in
    (px, px, mm, deg)/s per unit of u_dot (rad/s, and 1/s for lambda_3), of ``J_rcm`` in m/s
    (the model's units for an inequality model); weights are diagonals as vectors; ``J_s`` (N_f x 6)
    maps the camera twist to s_dot, ``bJ_b`` is the body Jacobian of {b} over the joints, ``L_rod``
    [m], ``lambda`` the model's. ``u_pref`` is the preferred velocity of the posture task (zeros
    without one), which every bundled law serves last: in the null space of its tasks (PI 1, PI 2,
    IK), or as the target of its effort term ``(u_dot - u_pref)' W_u (u_dot - u_pref)`` (QPs).
    ``rcm_inequality`` says the RCM rows are ``<=`` (only passed true to controllers that accept
    them). The last three outputs are the law's own codes; :meth:`result` turns them into a
    :class:`ControlResult` (status and note). The simulator's step calls the law
    (:mod:`rcmbench.sim.step`); :meth:`solve` calls it on a :class:`ControlProblem`. A law
    made of two forms, one per kind of RCM rows (:func:`rcmbench.control.rows.on_either_rows`), is
    composed into a pair's step in the form the model needs.
    """

    label = ""
    bounded = False
    accepts_inequalities = False
    enforces: tuple[str, ...] = ()  # rows the law meets exactly when no bound is active: "rcm", "task"
    serves_posture = False  # the law serves u_pref (a scenario's controller.posture_gain > 0 needs it)
    law = None  # staticmethod(function) with the signature above
    option_defaults: dict[str, float] = {}  # the options it reads ([controller] options), with their defaults

    def __init__(self, **options):
        self.options = {**self.option_defaults, **options}

    @classmethod
    def check_scenario(cls, scenario) -> None:
        """Raise ValueError naming the field when this controller cannot run ``scenario``."""

    def solve(self, p: ControlProblem) -> ControlResult:
        """The law on ``p``, its arrays passed as the step passes them (writeable, C-ordered float64:
        a column-ordered ``J_t`` from numpy's fancy indexing would compile the law a second time)."""
        c = _step_array
        J_s = _NONE_2D if p.J_s is None else p.J_s
        bJ_b = _NONE_2D if p.bJ_b is None else p.bJ_b
        args = (c(p.J_t), c(p.J_rcm), c(p.sdot_des), c(p.v_rcm_des), c(p.lb), c(p.ub), c(p.W_u), c(p.W_s), c(p.W_rcm),
                c(J_s), c(bJ_b), float(p.L_rod), float(p.lam), c(p.preferred()), bool(p.rcm_inequality))
        return self.result(*self.law(*args, *self.law_options()))

    def law_options(self) -> tuple:
        """What the law takes after its 15 arguments: ``(options,)`` for a controller with
        ``option_defaults``, else nothing."""
        return (dict(self.options),) if self.option_defaults else ()

    def result(self, u_dot: np.ndarray, flag: int, code: int, fallback_flag: int) -> ControlResult:
        """The law's output as a result: by default the command, applied as is."""
        return ControlResult(u_dot)
