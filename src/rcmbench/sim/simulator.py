"""The simulation loop (SPEC section 2): kinematics -> features -> RCM -> control -> integrate.

``u_{k+1} = u_k + u_dot_k dt`` with ``t = (k - 1) dt``, k = 1..K, K = T/dt + 1. A run stops
early, with its reason and time, when the shaft leaves the trocar (``rcm_lost``, see
:mod:`rcmbench.sim.safety`), on a non-finite command, a target behind the camera, the target
out of view for ``max_lost_steps`` consecutive steps, a solver breakdown (even the fallback
failed), a plug-in part that raised or broke its interface (``plugin_error``,
:mod:`rcmbench.sim.engine_parts`), or the run's wall-clock time past ``termination.max_wall_s``
(``wall_time_exceeded``, :mod:`rcmbench.sim.wall_clock`). The step that ends a run is kept in the trace (a plug-in's
faulty step: its time and joints). It never raises out of the loop for those.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcmbench import _engine as E
from rcmbench.config import ScenarioConfig
from rcmbench.control.base import SolveStatus, velocity_bounds
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.scene.target import Target, Trajectory, make_trajectory
from rcmbench.sim.plugin_guard import PLUGIN_ERROR, PluginFault
from rcmbench.sim.safety import TrocarWatch
from rcmbench.sim.engine_step import EnginePlan
from rcmbench.sim.trace import TraceBuffer
from rcmbench.sim.wall_clock import WALL_TIME_EXCEEDED, WallClock, WallTimeExceeded
from rcmbench.units import deg_to_rad, mm_to_m
from rcmbench.vision.camera import PinholeCamera


@dataclass
class RunStats:
    """Per-run numbers that are not trace columns."""

    fallback_steps: int
    sigma_max: np.ndarray  # largest singular value of [J_t; J_rcm] per logged step
    step_us: np.ndarray  # wall time of each control step [us]


@dataclass
class Advance:
    """What one step of the loop leaves: the next state, and the termination if the run ends here
    (``early``: ended before the command, by the trocar watch or a target behind the camera)."""

    u: np.ndarray
    s: np.ndarray | None
    lost: int  # consecutive steps with the target out of view
    status: object  # the controller's SolveStatus (None when ended early)
    sigma_max: float
    end: "Termination | None" = None
    early: bool = False
    step_us: float = float("nan")  # the step's wall time [us] (NaN: ended before its command)


EARLY = (E.StepEnd.fault, E.StepEnd.rcm_lost, E.StepEnd.target_behind_camera)  # ends before the command


@dataclass
class Termination:
    reason: str  # completed | rcm_lost | non_finite | target_behind_camera | target_lost | solver_breakdown | plugin_error
    # | wall_time_exceeded
    t: float  # [s] time of the last logged step
    detail: str = ""


def trocar_error(pert, rng: np.random.Generator) -> np.ndarray:
    """The controller's trocar registration error [m]: explicit, or |delta| in a uniform direction."""
    if pert.trocar_offset_mm is not None:
        return mm_to_m(pert.trocar_offset_mm)
    if not pert.trocar_error_mm:
        return np.zeros(3)
    d = rng.normal(size=3)
    return float(mm_to_m(pert.trocar_error_mm)) * d / np.linalg.norm(d)


def _diag(value, n: int) -> np.ndarray:
    return np.full(n, float(value)) if np.isscalar(value) else np.asarray(value, dtype=float)


class Simulation:
    """Everything built once from a validated scenario; :meth:`run` executes the loop."""

    def __init__(self, scenario: ScenarioConfig, path: Trajectory | None = None):
        """``path``: the target's path instead of the scenario's trajectory (the playground's). The
        step is the C++ engine's (:class:`~rcmbench.sim.engine_step.EnginePlan`)."""
        self.scenario = sc = scenario
        self.robot = LaparoscopeRobot(sc.scene)
        self.camera = PinholeCamera(sc.scene.camera)
        self.target = Target(sc.scene.target, path if path is not None else make_trajectory(sc.trajectory, sc.T))
        fcfg, pert = sc.features, sc.perturbation
        self.perturbation = pert
        trocar_rng, self._noise_seed = np.random.SeedSequence(sc.seed).spawn(2)
        # the controller's camera model: the true one, or one with a focal-length error
        self.belief_camera = PinholeCamera(sc.scene.camera)
        if pert.focal_error_pct:
            self.belief_camera.fx *= 1.0 + pert.focal_error_pct / 100.0
            self.belief_camera.fy *= 1.0 + pert.focal_error_pct / 100.0
        self.features = FEATURE_SETS[fcfg.set](
            self.belief_camera,
            target_area=self.target.width * self.target.height,
            z_star=float(mm_to_m(fcfg.z_star)),
            depth=fcfg.depth,
            depth_scale=pert.depth_bias,
            options=fcfg.options,
        )
        self.s_star = np.asarray(fcfg.desired_values(), dtype=float)
        self.s_step = None if fcfg.step is None else (fcfg.step.time, np.asarray(fcfg.step.desired, dtype=float))
        kin0 = self.robot.kinematics(self.robot.q0, np.zeros(self.robot.n_bend) if self.robot.n_bend else None)
        if sc.scene.trocar.position is not None:
            self.p_tro = mm_to_m(sc.scene.trocar.position)
        else:
            self.p_tro = kin0.p_b + sc.scene.trocar.lambda0 * kin0.L_rod * kin0.z_b
        self.trocar_error = trocar_error(pert, np.random.default_rng(trocar_rng))  # [m]
        self.p_tro_belief = self.p_tro + self.trocar_error
        gains, weights = sc.controller.gains, sc.controller.weights
        self.rcm = RCM_MODELS[sc.rcm.model](sc.rcm, gains.K_rcm, self.p_tro_belief)
        self.controller = CONTROLLERS[sc.controller.name](**sc.controller.options)
        nq, nb, nx, nf = self.robot.nq, self.robot.n_bend, self.rcm.extra_variables, self.features.n
        self.nb = nb
        self.n_u = nq + nb + nx
        n_rcm = RCM_MODELS[sc.rcm.model].rows(sc.rcm)
        self.K_s = _diag(gains.K_s, nf)
        self.W_u, self.W_s, self.W_rcm = _diag(weights.W_u, self.n_u), _diag(weights.W_s, nf), _diag(weights.W_rcm, n_rcm)
        # bounds: velocity box, position limits through dt, bending limits, lambda_3 in [m, 1 - m]
        dq = self.robot.dq_max if sc.limits.joint_velocity is None else np.full(nq, float(deg_to_rad(sc.limits.joint_velocity)))
        if pert.velocity_limit_scale != 1.0:
            dq = dq * pert.velocity_limit_scale
        bend_pos = 0.0 if self.robot.bending_locked else self.robot.bend_limit
        bend_vel = 0.0 if self.robot.bending_locked else self.robot.bend_velocity_limit
        x_lo, x_hi = self.rcm.extra_bounds(sc.limits.lambda_margin)
        q_lo = self.robot.q_lower if sc.limits.joint_position else np.full(nq, -np.inf)
        q_hi = self.robot.q_upper if sc.limits.joint_position else np.full(nq, np.inf)
        self.u_min = np.concatenate((q_lo, np.full(nb, -bend_pos), x_lo))
        self.u_max = np.concatenate((q_hi, np.full(nb, bend_pos), x_hi))
        self.udot_max = np.concatenate((dq, np.full(nb, bend_vel), np.full(nx, np.inf)))
        self.u0 = np.concatenate((self.robot.q0, np.zeros(nb), self.rcm.initial_extra(kin0)))
        # the posture task: u_pref = K_p (q_mid - q) on the arm's joints, 0 on bending and lambda_3
        self.posture_gain = float(sc.controller.posture_gain)
        self.q_mid = np.concatenate((0.5 * (self.robot.q_lower + self.robot.q_upper), np.zeros(nb + nx)))
        self.n_steps = int(round(sc.T / sc.dt)) + 1
        # locked bending angles are not decision variables: the controller never sees them
        self.active = np.ones(self.n_u, dtype=bool)
        if nb and self.robot.bending_locked:
            self.active[nq : nq + nb] = False
        self.locked = not self.active.all()
        self.watch = TrocarWatch(sc.termination, sc.scene.scope.L_rod)
        self.n_trace_q = nq + nb  # the trace's q columns: arm joints, then bending angles
        self._index = TraceBuffer(0, self.n_trace_q, nf).index
        self._no_features = np.full(nf, np.nan)  # s_prev before the first step
        self.plan = EnginePlan(self)
        self.limits = self._limits()  # what ends a run (the engine's loop reads them)
        self.control_step = self.plan.step  # one control step (:class:`~rcmbench.sim.engine_step.EnginePlan`)
        self.reset()

    def reset(self) -> None:
        """Start a run afresh: the pixel-noise stream and the latency line."""
        self.rng = np.random.default_rng(self._noise_seed)
        self.plan.reset()

    def pixel_noise(self, n_vertices: int) -> np.ndarray:
        """This step's image noise [px], (n, 2): zero-mean Gaussian of the perturbation's std, from the
        run's noise stream; drawn once per step, before the camera's view."""
        return self.rng.normal(0.0, self.perturbation.image_noise_px, (n_vertices, 2))

    def desired(self, t: float) -> np.ndarray:
        """s*(t): the desired features, after the optional step change."""
        if self.s_step is not None and t >= self.s_step[0]:
            return self.s_step[1]
        return self.s_star

    def preferred_velocity(self, u: np.ndarray) -> np.ndarray:
        """The posture task's ``u_pref = K_p (q_mid - q)`` [rad/s] on the arm's joints (zeros when K_p = 0)."""
        out = self.posture_gain * (self.q_mid - u)
        out[self.robot.nq :] = 0.0
        return out

    def velocity_box(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``max(-udot_max, (u_min - u)/dt) <= u_dot <= min(udot_max, (u_max - u)/dt)``."""
        return velocity_bounds(u, self.u_min, self.u_max, self.udot_max, self.scenario.dt)

    def _non_finite(self, row: np.ndarray, u_dot: np.ndarray) -> str:
        """Which features and command entries are not finite (the detail of a ``non_finite`` end)."""
        i_s = self._index["s1"]
        names = [n for n, v in zip(self.features.names, row[i_s : i_s + self.features.n]) if not np.isfinite(v)]
        bad_u = [f"u_dot[{i}]" for i in np.flatnonzero(~np.isfinite(u_dot))]
        what = ", ".join([f"feature {n}" for n in names] + bad_u) or "the command or the features"
        return f"non-finite {what}"

    def _limits(self, wall_s: float | None = None) -> E.LoopLimits:
        """What ends a run, for the engine's loop: the trocar watch's bounds, the lost steps and the
        wall-clock limit [s] (None: none)."""
        lim, w, term = E.LoopLimits(), self.watch, self.scenario.termination
        lim.max_lost_steps = int(term.max_lost_steps)
        lim.lambda_lo, lim.lambda_hi, lim.max_pivot_mm = float(w.lo), float(w.hi), float(w.max_pivot)
        lim.wall_s = float("inf") if wall_s is None else float(wall_s)
        return lim

    def _state(self, u: np.ndarray, s_prev, k: int, lost: int) -> E.LoopState:
        """The engine's loop state at step ``k`` (the next is ``k + 1``)."""
        st = E.LoopState()
        st.u = np.asarray(u, dtype=float)
        st.s_prev = self._no_features if s_prev is None else np.asarray(s_prev, dtype=float)
        st.k, st.lost = int(k), int(lost)
        return st

    def _termination(self, end, row: np.ndarray, u: np.ndarray, t: float, k: int, lost: int) -> "Termination | None":
        """The run's end from the engine's :class:`StepEnd` at step ``k`` of time ``t`` [s] and state
        ``u`` (its row), with the detail SPEC section 2 asks for; None while the run goes on."""
        S = E.StepEnd
        if end == S.none:
            return None
        if end == S.fault:  # a part returned the wrong shape: the engine says which and what
            return self._stopped(row, u, t, k, self.plan.stepper.last.fault)
        if end == S.rcm_lost:
            return Termination("rcm_lost", t, self.watch.check(self.plan.stepper.last.lam_geo,
                                                               row[self._index["d_pivot"]]))
        if end == S.target_behind_camera:
            return Termination("target_behind_camera", t, "a target vertex is behind the camera")
        if end == S.non_finite:
            return Termination("non_finite", t, self._non_finite(row, self.plan.stepper.last.u_dot))
        if end == S.solver_breakdown:
            return Termination("solver_breakdown", t, self.plan.stepper.last.note)
        if end == S.target_lost:
            return Termination("target_lost", t, f"target out of view for {lost} steps")
        if end == S.wall_time_exceeded:
            return Termination(WALL_TIME_EXCEEDED, t, self._wall.detail("after"))
        raise ValueError(f"the engine's loop ended with {end!r}, which the simulator does not know")

    def advance(self, u: np.ndarray, t: float, s_prev, row: np.ndarray, k: int, lost: int) -> Advance:
        """One step of the loop (the engine's, :func:`rcmbench._engine.Stepper.advance`) at state ``u``,
        time ``t`` [s]: the control step (trace row ``k`` into ``row``, NaN-filled), then the checks
        that end a run, in the order SPEC section 2 gives them."""
        st = self._state(u, s_prev, k - 1, lost)
        fallbacks = st.fallback_steps
        p_tar, noise = self.plan.inputs(t)
        try:
            end = self.plan.stepper.advance(st, p_tar, noise, row, self.limits)
        except PluginFault as e:  # a plug-in part raised or broke its contract (:mod:`rcmbench.sim.engine_parts`)
            return Advance(u, None, lost, None, np.nan, self._stopped(row, u, t, k, str(e)), early=True)
        term = self._termination(end, row, u, t, k, st.lost)
        early = end in EARLY
        status = None if early else (SolveStatus.FALLBACK if st.fallback_steps > fallbacks else SolveStatus.OK)
        sigma = self.plan.stepper.last.sigma_max
        if term is not None:
            return Advance(u, s_prev, lost if early else st.lost, status, sigma, term, early=early,
                           step_us=st.step_us)
        return Advance(np.array(st.u), np.array(st.s_prev), st.lost, status, sigma, None, step_us=st.step_us)

    def _stopped_row(self, row: np.ndarray, u: np.ndarray, t: float, k: int) -> None:
        """The trace row of a step ``k`` that did not finish: its number, time and joints, not visible, no solve."""
        index = self._index
        row[index["k"]], row[index["t"]], row[index["visible"]], row[index["solver_ok"]] = k, t, 0.0, 0.0
        row[index["q1"] : index["q1"] + self.n_trace_q] = u[: self.n_trace_q]

    def _stopped(self, row: np.ndarray, u: np.ndarray, t: float, k: int, detail: str) -> Termination:
        """The end of a run at a plug-in's faulty step ``k`` (its row: :meth:`_stopped_row`)."""
        self._stopped_row(row, u, t, k)
        return Termination(PLUGIN_ERROR, t, detail)

    def run(self, progress=None) -> "tuple[TraceBuffer, Termination, RunStats]":
        """Run the loop in the engine (:func:`rcmbench._engine.Stepper.run`); ``progress(k, K)`` is
        called after each step when given. The pixel noise of every step and a waypoint path's
        positions are made here first, from the run's streams, in the order the steps use them. The
        run's wall-clock time is bounded by ``termination.max_wall_s`` (:mod:`rcmbench.sim.wall_clock`)."""
        dt, n = self.scenario.dt, self.n_steps
        buf = TraceBuffer(n, self.n_trace_q, self.features.n)
        sigma_max = np.full(n, np.nan)
        step_us = np.full(n, np.nan)
        self.reset()
        noise, p_tar = self.plan.run_inputs(n)
        st = self._state(self.u0, None, 0, 0)
        wall = self._wall = WallClock(self.scenario.termination.max_wall_s)
        limits = self._limits(wall.limit)
        term = None
        # The clock is disarmed (a plain store: Python runs no handler and no pending exception there)
        # as soon as the run's end is known; a ring raised before that fires at the next call, in the
        # body or in a handler, and the outer handler takes it (an end already decided stands).
        try:
            try:
                wall.start()
                end = self.plan.stepper.run(st, noise, p_tar, buf.data, sigma_max, step_us, limits, progress)
                wall.armed = False
                buf.rows = st.k
                i = st.k - 1
                term = self._termination(end, buf.data[i], np.asarray(st.u), i * dt, st.k, st.lost)
            except PluginFault as e:  # the step st.k raised: its row as a plug-in's faulty step's
                wall.armed = False
                buf.rows = st.k
                term = self._stopped(buf.data[st.k - 1], np.asarray(st.u), (st.k - 1) * dt, st.k, str(e))
        except WallTimeExceeded as e:
            wall.armed = False  # first, before any call: nothing more is raised now
            if term is None:
                i = max(st.k - 1, 0)  # the step interrupted (the first, when the ring came before any began)
                if not np.isfinite(buf.data[i, self._index["k"]]):  # the step had not written its row
                    self._stopped_row(buf.data[i], np.asarray(st.u), i * dt, i + 1)
                buf.rows = max(st.k, 1)
                term = Termination(WALL_TIME_EXCEEDED, (buf.rows - 1) * dt, str(e) or wall.detail("during"))
        finally:
            wall.armed = False
            while True:  # in this frame: a ring raised before the disarming fires at this call, and again
                try:
                    wall.stop()
                    break
                except WallTimeExceeded:
                    continue
        if term is None:
            term = Termination("completed", (n - 1) * dt)
        return buf, term, RunStats(st.fallback_steps, sigma_max[: buf.rows], step_us[: buf.rows])
