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

import time
from dataclasses import dataclass

import numpy as np

from rcmbench.config import ScenarioConfig
from rcmbench.control.base import SolveStatus, velocity_bounds
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.scene.target import Target, Trajectory, make_trajectory
from rcmbench.sim.plugin_guard import PLUGIN_ERROR, PluginFault
from rcmbench.sim.safety import TrocarWatch
from rcmbench.sim.engine_step import EnginePlan, EngineStep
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
        self.controller = CONTROLLERS[sc.controller.name]()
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
        self.plan = EnginePlan(self)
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

    def advance(self, u: np.ndarray, t: float, s_prev, row: np.ndarray, k: int, lost: int, clock: list | None = None) -> Advance:
        """One step of the loop at state ``u``, time ``t`` [s]: the control step (trace row ``k`` into
        ``row``), then the checks that end a run, in the order SPEC section 2 gives them."""
        index = self._index
        try:
            st: EngineStep = self.control_step(u, t, s_prev, clock, row, k)
        except PluginFault as e:  # a plug-in part raised or broke its contract (:mod:`rcmbench.sim.engine_parts`)
            return self._plugin_end(row, u, t, k, str(e), lost)
        if st.fault:  # the engine says which part returned what (a wrong shape)
            return self._plugin_end(row, u, t, k, st.fault, lost)
        lost_rcm = self.watch.check(st.lam_geo, row[index["d_pivot"]])
        if lost_rcm:
            return Advance(u, s_prev, lost, None, st.sigma_max, Termination("rcm_lost", t, lost_rcm), early=True)
        if st.behind:
            row[index["visible"]] = 0.0
            return Advance(u, s_prev, lost, None, st.sigma_max,
                           Termination("target_behind_camera", t, "a target vertex is behind the camera"), early=True)
        res, finite = st.result, st.finite
        status = res.status
        row[index["solver_ok"]] = 1.0 if status is SolveStatus.OK else 0.0
        if res.u_dot is not st.command:  # the controller replaced the law's command (a failed step's zero)
            nq, nf, i_dq, i_s = self.n_trace_q, self.features.n, index["dq1"], index["s1"]
            row[i_dq : i_dq + nq] = res.u_dot[:nq]
            if self.n_u > nq:
                row[index["dlam"]] = res.u_dot[nq]
            finite = bool(np.isfinite(res.u_dot).all() and np.isfinite(row[i_s : i_s + nf]).all())
        end = None
        if not finite:
            end = Termination("non_finite", t, self._non_finite(row, res.u_dot))
        elif status is SolveStatus.FAILED:
            end = Termination("solver_breakdown", t, res.note)
        else:
            lost = 0 if st.visible else lost + 1
            if lost >= self.scenario.termination.max_lost_steps:
                end = Termination("target_lost", t, f"target out of view for {lost} steps")
        return Advance(u + res.u_dot * self.scenario.dt, st.s, lost, status, st.sigma_max, end)

    def _stopped_row(self, row: np.ndarray, u: np.ndarray, t: float, k: int) -> None:
        """The trace row of a step ``k`` that did not finish: its number, time and joints, not visible, no solve."""
        index = self._index
        row[index["k"]], row[index["t"]], row[index["visible"]], row[index["solver_ok"]] = k, t, 0.0, 0.0
        row[index["q1"] : index["q1"] + self.n_trace_q] = u[: self.n_trace_q]

    def _plugin_end(self, row: np.ndarray, u: np.ndarray, t: float, k: int, detail: str, lost: int = 0) -> Advance:
        """The end of a run at a plug-in's faulty step ``k`` (its row: :meth:`_stopped_row`)."""
        self._stopped_row(row, u, t, k)
        return Advance(u, None, lost, None, np.nan, Termination(PLUGIN_ERROR, t, detail), early=True)

    def run(self, progress=None) -> "tuple[TraceBuffer, Termination, RunStats]":
        """Run the loop; ``progress(k, K)`` is called after each step when given. The run's wall-clock
        time is bounded by ``termination.max_wall_s`` (:mod:`rcmbench.sim.wall_clock`)."""
        dt = self.scenario.dt
        buf = TraceBuffer(self.n_steps, self.n_trace_q, self.features.n)
        D = buf.data
        u = self.u0.copy()
        lost = 0
        fallbacks = 0
        sigma_max = np.full(self.n_steps, np.nan)
        step_us = np.full(self.n_steps, np.nan)
        term = Termination("completed", (self.n_steps - 1) * dt)
        wall = WallClock(self.scenario.termination.max_wall_s)
        i = 0
        try:
            wall.start()
            self.reset()
            s_prev = None
            clock: list[int] = []
            advance, FALLBACK, now, last = self.advance, SolveStatus.FALLBACK, time.monotonic, self.n_steps - 1
            for i in range(self.n_steps):
                clock.clear()
                a = advance(u, i * dt, s_prev, D[i], i + 1, lost, clock)
                buf.rows = i + 1
                sigma_max[i] = a.sigma_max
                if a.early:
                    term = a.end
                    break
                step_us[i] = (clock[-1] - clock[0]) * 1e-3
                if progress is not None:
                    progress(i + 1, self.n_steps)
                if a.status is FALLBACK:
                    fallbacks += 1
                if a.end is not None:
                    term = a.end
                    break
                u, s_prev, lost = a.u, a.s, a.lost
                if now() > wall.deadline and i < last:  # wall.exceeded(), inlined
                    term = Termination(WALL_TIME_EXCEEDED, i * dt, wall.detail("after"))
                    break
        except WallTimeExceeded as e:
            wall.armed = False  # first, before any call: a second ring raises nothing now
            if buf.rows <= i:  # step i had not returned: its row as a plug-in's faulty step's
                self._stopped_row(D[i], u, i * dt, i + 1)
                buf.rows = i + 1
            term = Termination(WALL_TIME_EXCEEDED, (buf.rows - 1) * dt, str(e))
        finally:
            wall.armed = False
            wall.stop()
        return buf, term, RunStats(fallbacks, sigma_max[: buf.rows], step_us[: buf.rows])
