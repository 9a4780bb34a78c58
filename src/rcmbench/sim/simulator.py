"""The simulation loop (SPEC section 2): kinematics -> features -> RCM -> control -> integrate.

``u_{k+1} = u_k + u_dot_k dt`` with ``t = (k - 1) dt``, k = 1..K, K = T/dt + 1. A run stops
early, with its reason and time, when the shaft leaves the trocar (``rcm_lost``, see
:mod:`rcmbench.sim.safety`), on a non-finite command, a target behind the camera, the target
out of view for ``max_lost_steps`` consecutive steps, or a solver breakdown (even the fallback
failed). The step that ends a run is kept in the trace. It never raises out of the loop for those.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from rcmbench.config import ScenarioConfig
from rcmbench.control.base import ControlProblem, SolveStatus, command_bounds, velocity_bounds
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.scene.target import Target, make_trajectory
from rcmbench.sim.compiled_step import CompiledStep, compiles
from rcmbench.sim.safety import TrocarWatch
from rcmbench.sim.trace import COMMAND_SLOTS, POSE_SLOTS, TraceBuffer, record_command, record_pose
from rcmbench.units import deg_to_rad, mm_to_m
from rcmbench.vision.camera import PinholeCamera


@dataclass(slots=True)
class Step:
    """What one control step computed (features and command absent when the target is behind)."""

    kin: object
    terms: object
    p_tar: np.ndarray
    verts: np.ndarray
    Xc: np.ndarray
    behind: bool = False
    uv: np.ndarray | None = None
    s: np.ndarray | None = None
    J_t: np.ndarray | None = None
    problem: ControlProblem | None = None
    result: object = None
    visible: bool = False

    def record(self, row, at_pose, at_cmd, nq, k, t, u, s_des, p_tro, ok, solve_us):
        """Write this step's trace row (nq joint columns); returns ``(sigma_max, finite, lambda_geo)``
        (NaN, True, lambda_geo when behind)."""
        kin, terms = self.kin, self.terms
        lam_geo = record_pose(row, at_pose, k, t, u[:nq], terms.lam, s_des, kin.p_b, kin.p_e, kin.p_c, kin.R_c, p_tro,
                              terms.p_rcm, kin.R, self.p_tar, self.verts)
        if self.behind:
            return np.nan, True, lam_geo
        sigma_max, finite = record_command(row, at_cmd, self.result.u_dot, nq, self.s, self.uv, self.visible, ok,
                                           solve_us, self.problem.J_t, self.problem.J_rcm)
        return sigma_max, finite, lam_geo


@dataclass
class RunStats:
    """Per-run numbers that are not trace columns."""

    fallback_steps: int
    sigma_max: np.ndarray  # largest singular value of [J_t; J_rcm] per logged step
    step_us: np.ndarray  # wall time of each control step [us]


@dataclass
class Termination:
    reason: str  # completed | rcm_lost | non_finite | target_behind_camera | target_lost | solver_breakdown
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

    def __init__(self, scenario: ScenarioConfig, compiled: bool = True):
        """``compiled=False`` forces the object path (see :mod:`rcmbench.sim.compiled_step`)."""
        self.scenario = sc = scenario
        self.robot = LaparoscopeRobot(sc.scene)
        self.camera = PinholeCamera(sc.scene.camera)
        self.target = Target(sc.scene.target, make_trajectory(sc.trajectory, sc.T))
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
        self._pad = np.zeros((nf, nx))
        # locked bending angles are not decision variables: the controller never sees them
        self.active = np.ones(self.n_u, dtype=bool)
        if nb and self.robot.bending_locked:
            self.active[nq : nq + nb] = False
        self.locked = not self.active.all()
        self.watch = TrocarWatch(sc.termination, sc.scene.scope.L_rod)
        self.compiled_step = CompiledStep(self) if compiled and compiles(self) else None
        # the step this run takes: the compiled one where it applies, else the object path
        self.step_function = self.compiled_step.step if self.compiled_step is not None else self.object_step
        self.reset()

    def reset(self) -> None:
        """Start a run afresh: the pixel-noise stream and the latency buffer."""
        self.rng = np.random.default_rng(self._noise_seed)
        self._delayed = deque(maxlen=self.perturbation.latency_steps + 1)

    def pixel_noise(self, n_vertices: int) -> np.ndarray:
        """This step's image noise [px], (n, 2): zero-mean Gaussian of the perturbation's std, from the
        run's noise stream; drawn once per step, before the camera's view (both step paths)."""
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

    def control_step(self, u: np.ndarray, t: float, s_prev: np.ndarray | None, clock: list | None = None):
        """One control step at state u, time t [s] (:attr:`step_function`: compiled or object path)."""
        return self.step_function(u, t, s_prev, clock)

    def object_step(self, u: np.ndarray, t: float, s_prev: np.ndarray | None, clock: list | None = None) -> "Step":
        """One control step at state u, time t: kinematics, RCM terms, features and J_t, solve.

        ``clock``, when given, receives ``perf_counter_ns`` stamps after each phase (kinematics,
        rcm, features, solve): the breakdown ``rcmbench bench`` reports.

        This is the object path; a simulation with a compiled step runs that step's function
        (:class:`~rcmbench.sim.compiled_step.CompiledStep`, same signature and stamps) instead.
        """
        nq, nb = self.robot.nq, self.nb
        stamp = clock.append if clock is not None else None
        if stamp:
            stamp(time.perf_counter_ns())
        kin = self.robot.kinematics(u[:nq], u[nq : nq + nb] if nb else None)
        if stamp:
            stamp(time.perf_counter_ns())
        terms = self.rcm.evaluate(kin, u[nq + nb :])
        if nb:  # the RCM acts on the shaft: no bending columns
            terms.J = np.hstack((terms.J[:, :nq], np.zeros((terms.J.shape[0], nb)), terms.J[:, nq:]))
        if stamp:
            stamp(time.perf_counter_ns())
        p_tar = self.target.position(t)
        verts = p_tar + self.target.corners  # Target.vertices, without evaluating the trajectory twice
        noise = self.pixel_noise(len(verts)) if self.perturbation.image_noise_px > 0.0 else None
        Xc, uv, behind, visible = self.camera.view(verts, kin.p_c, kin.R_c)
        step = Step(kin=kin, terms=terms, p_tar=p_tar, verts=verts, Xc=Xc)
        if behind:
            step.behind = True
            return step
        uv_meas = uv if noise is None else uv + noise
        s, J_s, J_t = self.features.evaluate_task(Xc, uv_meas, s_prev, kin.cJ_c)
        s_ctrl = s
        if self.perturbation.latency_steps:
            self._delayed.append((s, J_s))
            s_ctrl, J_s = self._delayed[0]
            J_t = J_s @ kin.cJ_c
        if self._pad.shape[1]:
            J_t = np.hstack((J_t, self._pad))
        lb, ub, sdot = command_bounds(u, self.u_min, self.u_max, self.udot_max, self.scenario.dt, self.K_s, s_ctrl,
                                      self.desired(t))
        u_pref = self.preferred_velocity(u)
        if self.locked:
            a = self.active
            problem = ControlProblem(J_t[:, a], sdot, terms.J[:, a], terms.v_des, lb[a], ub[a], self.W_u[a], self.W_s,
                                     self.W_rcm, J_s, kin.bJ_b, kin.L_rod, terms.lam, u_pref[a])
        else:
            problem = ControlProblem(J_t, sdot, terms.J, terms.v_des, lb, ub, self.W_u, self.W_s, self.W_rcm, J_s,
                                     kin.bJ_b, kin.L_rod, terms.lam, u_pref)
        if stamp:
            stamp(time.perf_counter_ns())
        step.result = self.controller.solve(problem)
        if self.locked:
            full = np.zeros(self.n_u)
            full[a] = step.result.u_dot
            step.result.u_dot = full
        if stamp:
            stamp(time.perf_counter_ns())
        step.uv, step.s, step.J_t, step.problem = uv_meas, s, J_t, problem
        step.visible = visible
        return step

    def run(self, progress=None) -> "tuple[TraceBuffer, Termination, RunStats]":
        """Run the loop; ``progress(k, K)`` is called after each step when given."""
        sc, nf, dt = self.scenario, self.features.n, self.scenario.dt
        nq = self.robot.nq + self.nb  # the trace's q columns: arm joints, then bending angles
        buf = TraceBuffer(self.n_steps, nq, nf)
        D = buf.data
        at_pose, at_cmd = buf.offsets(POSE_SLOTS), buf.offsets(COMMAND_SLOTS)
        self.reset()
        u = self.u0.copy()
        s_prev = None
        lost = 0
        fallbacks = 0
        sigma_max = np.full(self.n_steps, np.nan)
        step_us = np.full(self.n_steps, np.nan)
        term = Termination("completed", (self.n_steps - 1) * dt)
        clock: list[int] = []
        max_lost = sc.termination.max_lost_steps
        i_pivot = buf.index["d_pivot"]
        step = self.step_function
        for i in range(self.n_steps):
            t = i * dt
            row = D[i]
            clock.clear()
            st = step(u, t, s_prev, clock)
            res = st.result
            ok = res is not None and res.status is SolveStatus.OK
            solve_us = (clock[-1] - clock[-2]) * 1e-3 if len(clock) == 5 else np.nan
            sigma_max[i], finite, lam_geo = st.record(row, at_pose, at_cmd, nq, i + 1, t, u, self.desired(t), self.p_tro, ok,
                                                      solve_us)
            buf.rows = i + 1
            lost_rcm = self.watch.check(lam_geo, row[i_pivot])
            if lost_rcm:
                term = Termination("rcm_lost", t, lost_rcm)
                break
            if st.behind:
                row[buf.index["visible"]] = 0.0
                term = Termination("target_behind_camera", t, "a target vertex is behind the camera")
                break
            s_prev = st.s
            udot = res.u_dot
            status = res.status
            step_us[i] = (clock[-1] - clock[0]) * 1e-3
            if progress is not None:
                progress(i + 1, self.n_steps)
            if status is SolveStatus.FALLBACK:
                fallbacks += 1
            if not finite:
                term = Termination("non_finite", t, "non-finite control or features")
                break
            if status is SolveStatus.FAILED:
                term = Termination("solver_breakdown", t, res.note)
                break
            lost = 0 if st.visible else lost + 1
            if lost >= max_lost:
                term = Termination("target_lost", t, f"target out of view for {lost} steps")
                break
            if i + 1 < self.n_steps:
                u = u + udot * dt
        return buf, term, RunStats(fallbacks, sigma_max[: buf.rows], step_us[: buf.rows])
