"""A run's step in the C++ engine (``rcmbench._engine``, cpp/), built from a
:class:`~rcmbench.sim.simulator.Simulation`.

:class:`EnginePlan` turns a simulation into the engine's parts: the arm (pinocchio's joints and the
connector frame {b}), the run's :class:`Plan` (SI; features in their units), and the RCM model,
feature set and law (:mod:`rcmbench.sim.engine_parts`: the bundled ones by name, a Python one
through its adapter), in one :class:`Stepper`. The simulator runs its loop there
(``Stepper.run`` / ``Stepper.advance``). :attr:`EnginePlan.step` is one control step for a caller
that looks inside it (tests, the bench's profile): an :class:`EngineStep` with the step's record.
The pixel noise and a waypoint path's position are made in Python (:meth:`EnginePlan.inputs`,
:meth:`EnginePlan.run_inputs`), from the run's streams.
"""

from __future__ import annotations


import numpy as np

from rcmbench import _engine as E
from rcmbench.control.base import ControlProblem, ControlResult, SolveStatus
from rcmbench.rcm.base import RcmTerms
from rcmbench.scene.state import KinematicState
from rcmbench.sim.engine_parts import engine_parts
from rcmbench.scene.target import FIGURE_EIGHT, HELIX, LINE, PYTHON_PATH, STATIC

PATHS = {PYTHON_PATH: E.PathKind.python, STATIC: E.PathKind.stationary, LINE: E.PathKind.line, HELIX: E.PathKind.helix,
         FIGURE_EIGHT: E.PathKind.figure_eight}
STATUS = {E.SolveStatus.ok: SolveStatus.OK, E.SolveStatus.fallback: SolveStatus.FALLBACK,
          E.SolveStatus.failed: SolveStatus.FAILED}


def engine_arm(robot) -> E.Arm:
    """The engine's arm from a :class:`~rcmbench.scene.robot.LaparoscopeRobot`: pinocchio's joints
    (kind, axis, parent, placement, the base pose folded in) and the connector frame {b}."""
    m = robot.model
    joints = []
    for j in range(1, m.njoints):
        spec = E.JointSpec()
        spec.kind = m.joints[j].shortname()
        if "Unaligned" in spec.kind:
            spec.axis = np.asarray(m.joints[j].extract().axis, dtype=float)
        spec.parent = int(m.parents[j])
        spec.placement = m.jointPlacements[j].homogeneous
        joints.append(spec)
    frame = m.frames[robot.fid_b]
    return E.Arm(joints, int(frame.parentJoint), frame.placement.homogeneous)


def rcm_options(sim) -> E.RcmOptions:
    """A bundled RCM model's ``[rcm]`` options (SI)."""
    cfg, o = sim.scenario.rcm, E.RcmOptions()
    o.gain = float(sim.rcm.gain)
    o.closed_loop, o.n_rcm, o.plane_rcm, o.const_lambda = bool(cfg.closed_loop), int(cfg.n_rcm), cfg.plane == "rcm", \
        bool(cfg.const_lambda)
    if cfg.model == "vfi":
        r_max, o.eta, o.lambda_min, o.lambda_max, polygon, sides = (float(x) for x in sim.rcm.parameters())
        o.r_max, o.sides = r_max, int(sides)
        o.form = E.VfiForm.polygon if polygon else E.VfiForm.squared
    return o


def feature_options(sim) -> E.PolygonOptions:
    """A bundled feature set's numbers (:meth:`~rcmbench.vision.features.FeatureSet.parameters`)."""
    n, z_star, a_star, depth, scale, fx, fy, cx, cy = (float(x) for x in sim.features.parameters())
    o = E.PolygonOptions()
    o.z_star, o.a_star, o.depth_code, o.depth_scale = z_star, a_star, int(depth), scale
    o.fx, o.fy, o.cx, o.cy = fx, fy, cx, cy
    return o


def engine_plan(sim) -> E.Plan:
    """The run's constants (SI; features in their units)."""
    p, r, c = E.Plan(), sim.robot, sim.camera
    p.nq, p.nb, p.nx = r.nq, sim.nb, sim.rcm.extra_variables
    p.L_rod, p.dt, p.posture_gain = r.L_rod, sim.scenario.dt, sim.posture_gain
    p.L_bend = r.bending.L if r.bending is not None else 0.0
    k = E.Intrinsics()
    k.fx, k.fy, k.cx, k.cy, k.width, k.height = c.fx, c.fy, c.cx, c.cy, float(c.width), float(c.height)
    p.camera = k
    p.corners = sim.target.corners
    p.u_min, p.u_max, p.udot_max = sim.u_min, sim.u_max, sim.udot_max
    p.K_s, p.W_u, p.W_s, p.W_rcm = sim.K_s, sim.W_u, sim.W_s, sim.W_rcm
    p.p_tro, p.p_tro_true = sim.rcm.p_tro, sim.p_tro
    path = E.PathSpec()
    path.kind = PATHS[sim.target.trajectory.code]
    path.params = np.asarray(sim.target.trajectory.params, dtype=float)
    p.path = path
    step_time, s_step = (np.inf, sim.s_star) if sim.s_step is None else sim.s_step
    p.step_time, p.s_star, p.s_step = float(step_time), sim.s_star, np.asarray(s_step, dtype=float)
    p.q_mid = sim.q_mid
    p.latency = int(sim.perturbation.latency_steps)
    p.active = [int(i) for i in np.flatnonzero(sim.active)]
    return p


class EnginePlan:
    """A run's engine step: :attr:`stepper` runs the loop, :attr:`step` is one control step to look into."""

    def __init__(self, sim):
        self.sim = sim
        self.nq = sim.robot.nq
        self.active = np.flatnonzero(sim.active)
        rcm, features, law = engine_parts(sim, rcm_options(sim), feature_options(sim))
        self.parts = (rcm, features, law)  # the engine's parts: bundled ones, or Python adapters
        self.stepper = E.Stepper(engine_arm(sim.robot), engine_plan(sim), rcm, features, law)
        self.sigma = float(sim.perturbation.image_noise_px)
        self.n_vertices = len(sim.target.corners)
        self.python_path = sim.target.trajectory.code == PYTHON_PATH
        self._no_noise, self._no_target = np.zeros((0, 2)), np.zeros(3)
        self.step = self._step_function()

    def reset(self) -> None:
        """Empty the latency line."""
        self.stepper.reset()

    def inputs(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """One step's ``(p_tar [m], pixel noise (4, 2) [px])`` made in Python: a waypoint path's position
        (else zeros: the engine evaluates an analytic path) and the noise (else an empty array), drawn
        from the run's stream."""
        sim = self.sim
        p_tar = sim.target.position(t) if self.python_path else self._no_target
        noise = sim.pixel_noise(self.n_vertices) if self.sigma > 0.0 else self._no_noise
        return p_tar, noise

    def run_inputs(self, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`inputs` of a whole run's steps at once, in the order the steps draw them: ``(noise
        (n_steps * 4, 2), p_tar (n_steps, 3))``, empty when the engine makes them itself."""
        sim, dt = self.sim, self.sim.scenario.dt
        noise = sim.pixel_noise(n_steps * self.n_vertices) if self.sigma > 0.0 else self._no_noise
        p_tar = (np.array([sim.target.position(k * dt) for k in range(n_steps)], dtype=float) if self.python_path
                 else np.zeros((0, 3)))
        return noise, p_tar

    def _step_function(self):
        sim, stepper, inputs = self.sim, self.stepper, self.inputs
        no_features = np.full(sim.features.n, np.nan)
        plan = self

        def control_step(u, t, s_prev) -> EngineStep:
            """One control step at state ``u``, time ``t`` [s], with no trace row (its record copied:
            :class:`EngineStep`)."""
            p_tar, noise = inputs(t)
            r = stepper.step(u, float(t), p_tar, noise, no_features if s_prev is None else s_prev, None, 0)
            return EngineStep(plan, r, u)

        return control_step


class EngineStep:
    """One engine step's record, with the Python records' names (kin, terms, problem, result)."""

    __slots__ = ("plan", "r", "u", "behind", "visible", "result")

    def __init__(self, plan: EnginePlan, r, u: np.ndarray):
        self.plan, self.r, self.u = plan, r, u
        self.behind, self.visible = r.behind, r.visible
        self.result = None if self.behind or r.fault else ControlResult(r.u_dot, STATUS[r.status], r.note)

    @property
    def s(self):
        return None if self.behind else self.r.s

    @property
    def uv(self):
        return None if self.behind else self.r.uv_meas

    @property
    def J_t(self):
        return None if self.behind else self.r.J_t

    @property
    def p_tar(self):
        return self.r.p_tar

    @property
    def verts(self):
        return self.r.verts

    @property
    def Xc(self):
        return self.r.Xc

    @property
    def kin(self) -> KinematicState:
        s, p = self.r.scope, self.plan
        return KinematicState(self.u[: p.nq], s.p_b, s.p_e, s.R, s.bJ, s.eJ, s.cJ, s.L_rod, s.p_c, s.R_c)

    @property
    def terms(self) -> RcmTerms:
        t = self.r.terms
        return RcmTerms(J=t.J, v_des=t.v, p_rcm=t.p_rcm, lam=float(t.lam))

    @property
    def problem(self) -> ControlProblem | None:
        if self.behind:
            return None
        r, p = self.r, self.plan
        sim, a = p.sim, p.active
        return ControlProblem(r.J_t[:, a], r.sdot, r.terms.J[:, a], r.terms.v, r.lb[a], r.ub[a], sim.W_u[a], sim.W_s,
                              sim.W_rcm, r.J_s, r.scope.bJ, sim.robot.L_rod, float(r.terms.lam), r.u_pref[a],
                              bool(sim.rcm.inequality))
