"""The compiled control step: the same kernels as the object path, without Python objects between them.

:meth:`Simulation.control_step` builds a :class:`~rcmbench.sim.simulator.Step` of Python objects
(kinematic state, RCM terms, control problem) and calls each model's kernel through them. For a
rigid scope without latency, with models and a controller that have compiled kernels (every
bundled one), the step instead runs four kernels that pass their results through one float
``workspace`` array (a fresh one per step, laid out by :func:`layout`): no array is boxed into
Python in between, which is where the object path spends most of its time. The arithmetic is the
same functions in the same order, so both paths give bitwise-identical traces
(``tests/sim/test_compiled_step.py``). Python is left with pinocchio, the target trajectory,
numpy's ``arctan2`` for alpha (numba's libm ``atan2`` differs by an ulp) and the result object.

Phases, as ``rcmbench bench`` reports them: kinematics (pinocchio + :func:`kinematics_into`), RCM
(:func:`rcm_into`), features (target, :func:`observe_into`, alpha), solve (:func:`solve_into`).
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from rcmbench.control.base import ControlProblem, command_bounds
from rcmbench.control.laws import apply_law, law_index
from rcmbench.jit import kernel
from rcmbench.rcm.base import RcmTerms
from rcmbench.rcm.kernels import apply_terms, terms_index
from rcmbench.scene.robot import KinematicState, rigid_scope_terms
from rcmbench.sim.trace import record_command, record_pose
from rcmbench.vision.camera import view
from rcmbench.vision.features import FeatureSet, polygon_alpha, polygon_features

FIELDS = ("R", "p_b", "p_e", "bJ_b", "eJ_e", "J_rcm", "v_rcm", "p_rcm", "lam", "p_tar", "verts", "Xc", "uv", "uv_meas",
          "s", "J_s", "J_t", "lb", "ub", "sdot", "u_dot")
(R_, P_B, P_E, BJ, EJ, J_RCM, V_RCM, P_RCM, LAM, P_TAR, VERTS, XC, UV, UV_MEAS,
 S, J_S, J_T, LB, UB, SDOT, U_DOT) = range(len(FIELDS))


def layout(nq: int, n_u: int, n_rcm: int, nf: int, n_vertices: int) -> np.ndarray:
    """Start of each of :data:`FIELDS` in the workspace, and its total length (last entry)."""
    m = n_vertices
    sizes = (9, 3, 3, 6 * nq, 6 * nq, n_rcm * n_u, n_rcm, 3, 1, 3, 3 * m, 3 * m, 2 * m, 2 * m, nf, 6 * nf, nf * n_u,
             n_u, n_u, nf, n_u)
    return np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)


@kernel
def _put(ws, off, i, a):
    ws[off[i] : off[i + 1]] = np.ascontiguousarray(a).ravel()


@kernel
def _get(ws, off, i):
    return ws[off[i] : off[i + 1]].copy()


@kernel
def _get2(ws, off, i, cols):
    return ws[off[i] : off[i + 1]].copy().reshape(-1, cols)


@kernel
def kinematics_into(ws, off, H, J_pin, L_rod, Ad_eb):
    """:func:`~rcmbench.scene.robot.rigid_scope_terms` into the workspace."""
    R, p_b, p_e, bJ, eJ = rigid_scope_terms(H, J_pin, L_rod, Ad_eb)
    _put(ws, off, R_, R)
    _put(ws, off, P_B, p_b)
    _put(ws, off, P_E, p_e)
    _put(ws, off, BJ, bJ)
    _put(ws, off, EJ, eJ)


@kernel
def rcm_into(ws, off, index, nq, L_rod, lam3, p_tro, gain, closed_loop, n_rcm, plane_rcm, const_lambda):
    """The RCM model's terms (:func:`~rcmbench.rcm.kernels.apply_terms`) into the workspace."""
    J, v, p_rcm, lam = apply_terms(index, _get(ws, off, P_B), _get(ws, off, P_E), _get2(ws, off, R_, 3),
                                   _get2(ws, off, BJ, nq), _get2(ws, off, EJ, nq), L_rod, lam3, p_tro, gain,
                                   closed_loop, n_rcm, plane_rcm, const_lambda)
    _put(ws, off, J_RCM, J)
    _put(ws, off, V_RCM, v)
    _put(ws, off, P_RCM, p_rcm)
    ws[off[LAM]] = lam


@kernel
def observe_into(ws, off, nq, nx, p_tar, corners, camera, belief, n_features, z_star, a_star, depth_code, depth_scale,
                 noise, has_noise):
    """The camera's view of the target and the features (all but alpha) into the workspace.

    ``camera`` = (fx, fy, cx, cy, W, H) of the true camera, ``belief`` = (fx, fy, cx, cy) of the
    controller's. Returns ``(behind, visible, A, B)``, alpha's atan2 arguments."""
    R = _get2(ws, off, R_, 3)
    verts = p_tar + corners
    Xc, uv, behind, visible = view(verts, _get(ws, off, P_E), R, camera[0], camera[1], camera[2], camera[3], camera[4],
                                   camera[5])
    _put(ws, off, P_TAR, p_tar)
    _put(ws, off, VERTS, verts)
    _put(ws, off, XC, Xc)
    _put(ws, off, UV, uv)
    if behind:
        return True, False, 0.0, 0.0
    uv_meas = uv + noise if has_noise else uv
    s, J_s, J_t, A, B = polygon_features(Xc, uv_meas, n_features, z_star, a_star, depth_code, depth_scale, belief[0],
                                         belief[1], belief[2], belief[3], _get2(ws, off, EJ, nq))
    if nx:
        J_t = np.hstack((J_t, np.zeros((n_features, nx))))
    _put(ws, off, UV_MEAS, uv_meas)
    _put(ws, off, S, s)
    _put(ws, off, J_S, J_s)
    _put(ws, off, J_T, J_t)
    return False, visible, A, B


@kernel
def solve_into(ws, off, index, nq, n_u, u, u_min, u_max, udot_max, dt, K_s, s_des, W_u, W_s, W_rcm, L_rod):
    """The box and ``s_dot_des`` (:func:`~rcmbench.control.base.command_bounds`), then the law
    (:func:`~rcmbench.control.laws.apply_law`); u_dot into the workspace. Returns the law's flags."""
    lb, ub, sdot = command_bounds(u, u_min, u_max, udot_max, dt, K_s, _get(ws, off, S), s_des)
    _put(ws, off, LB, lb)
    _put(ws, off, UB, ub)
    _put(ws, off, SDOT, sdot)
    u_dot, flag, code, fb_flag = apply_law(index, _get2(ws, off, J_T, n_u), _get2(ws, off, J_RCM, n_u), sdot,
                                           _get(ws, off, V_RCM), lb, ub, W_u, W_s, W_rcm, _get2(ws, off, J_S, 6),
                                           _get2(ws, off, BJ, nq), L_rod, ws[off[LAM]])
    _put(ws, off, U_DOT, u_dot)
    return flag, code, fb_flag


@kernel
def record_into(row, at_pose, at_cmd, ws, off, nq, n_u, k, t, u, u_dot, s_des, p_tro, behind, visible, ok, solve_us):
    """:func:`~rcmbench.sim.trace.record_pose` and, unless behind, :func:`record_command` from the
    workspace, with ``u_dot`` the command applied. Returns ``(sigma_max, finite)``."""
    R = _get2(ws, off, R_, 3)
    p_e = _get(ws, off, P_E)
    record_pose(row, at_pose, k, t, u[:nq], ws[off[LAM]], s_des, _get(ws, off, P_B), p_e, p_e, R, p_tro,
                _get(ws, off, P_RCM), R, _get(ws, off, P_TAR), _get2(ws, off, VERTS, 3))
    if behind:
        return np.nan, True
    return record_command(row, at_cmd, u_dot, nq, _get(ws, off, S), _get2(ws, off, UV_MEAS, 2), visible,
                          ok, solve_us, _get2(ws, off, J_T, n_u), _get2(ws, off, J_RCM, n_u))


def compiles(sim) -> bool:
    """Whether ``sim`` can run the compiled step: a rigid scope, no latency, and a feature set,
    RCM model and controller with compiled kernels here."""
    return (
        sim.robot.bending is None
        and not sim.perturbation.latency_steps
        and type(sim.features).evaluate_task is FeatureSet.evaluate_task
        and terms_index(sim.rcm) is not None
        and law_index(sim.controller) is not None
    )


class CompiledStep:
    """Everything constant over a run, bound once; :meth:`__call__` is one control step."""

    def __init__(self, sim):
        self.sim = sim
        r, f = sim.robot, sim.features
        self.nq, self.n_u, self.nx, self.nf = r.nq, sim.n_u, sim.rcm.extra_variables, f.n
        self.n_rcm = sim.W_rcm.size
        self.off = layout(self.nq, self.n_u, self.n_rcm, self.nf, len(sim.target.corners))
        self.size = int(self.off[-1])
        self.terms_index, self.law_index = terms_index(sim.rcm), law_index(sim.controller)
        self.rcm_args = sim.rcm.kernel_arguments()
        c, b = sim.camera, sim.belief_camera
        self.camera = np.array([c.fx, c.fy, c.cx, c.cy, float(c.width), float(c.height)])
        self.belief = np.array([b.fx, b.fy, b.cx, b.cy])
        self.feature_args = (f.n, f.z_star, f.a_star, f._depth_code, f.depth_scale)
        self.no_noise = np.zeros((len(sim.target.corners), 2))
        self.corners = np.ascontiguousarray(sim.target.corners)
        self.no_command = np.zeros(self.n_u)  # recorded for no step (behind): never written

    def __call__(self, u: np.ndarray, t: float, s_prev: np.ndarray | None, clock: list | None = None) -> "WorkspaceStep":
        sim, off, nq = self.sim, self.off, self.nq
        stamp = clock.append if clock is not None else None
        if stamp:
            stamp(time.perf_counter_ns())
        r = sim.robot
        pin.computeJointJacobians(r.model, r.data, u[:nq])
        H = pin.updateFramePlacement(r.model, r.data, r.fid_b).homogeneous
        J_pin = pin.getFrameJacobian(r.model, r.data, r.fid_b, pin.ReferenceFrame.LOCAL)
        ws = np.empty(self.size)
        kinematics_into(ws, off, H, J_pin, r.L_rod, r._Ad_eb)
        if stamp:
            stamp(time.perf_counter_ns())
        rcm_into(ws, off, self.terms_index, nq, r.L_rod, float(u[nq]) if self.nx else 0.0, *self.rcm_args)
        if stamp:
            stamp(time.perf_counter_ns())
        p_tar = sim.target.position(t)
        sigma = sim.perturbation.image_noise_px
        # drawn before the behind check (the object path draws after it): a behind step ends the run,
        # so every recorded step sees the same noise on both paths
        noise = sim.rng.normal(0.0, sigma, self.no_noise.shape) if sigma > 0.0 else self.no_noise
        behind, visible, A, B = observe_into(ws, off, nq, self.nx, p_tar, self.corners, self.camera, self.belief,
                                             *self.feature_args, noise, sigma > 0.0)
        step = WorkspaceStep(self, ws, u, behind, visible)
        if behind:
            return step
        if self.nf == 4:
            ws[off[S] + 3] = polygon_alpha(A, B, s_prev)
        s_des = sim.desired(t)
        if stamp:
            stamp(time.perf_counter_ns())
        flag, code, fb_flag = solve_into(ws, off, self.law_index, nq, self.n_u, u, sim.u_min, sim.u_max, sim.udot_max,
                                         sim.scenario.dt, sim.K_s, s_des, sim.W_u, sim.W_s, sim.W_rcm, r.L_rod)
        if stamp:
            stamp(time.perf_counter_ns())
        step.result = sim.controller.result(step.get(U_DOT), flag, code, fb_flag)
        return step


class WorkspaceStep:
    """One compiled step's results, read from its workspace on demand (the :class:`Step` fields)."""

    __slots__ = ("plan", "ws", "u", "behind", "visible", "result")

    def __init__(self, plan: CompiledStep, ws: np.ndarray, u: np.ndarray, behind: bool, visible: bool):
        self.plan, self.ws, self.u, self.behind, self.visible, self.result = plan, ws, u, bool(behind), bool(visible), None

    def get(self, field: int, cols: int = 0) -> np.ndarray:
        off = self.plan.off
        a = self.ws[off[field] : off[field + 1]].copy()
        return a.reshape(-1, cols) if cols else a

    def record(self, row, at_pose, at_cmd, nq, k, t, u, s_des, p_tro, ok, solve_us):
        p = self.plan
        u_dot = self.result.u_dot if self.result is not None else p.no_command
        return record_into(row, at_pose, at_cmd, self.ws, p.off, p.nq, p.n_u, k, t, u, u_dot, s_des, p_tro, self.behind,
                           self.visible, ok, solve_us)

    @property
    def s(self):
        return None if self.behind else self.get(S)

    @property
    def uv(self):
        return None if self.behind else self.get(UV_MEAS, 2)

    @property
    def J_t(self):
        return None if self.behind else self.get(J_T, self.plan.n_u)

    @property
    def p_tar(self):
        return self.get(P_TAR)

    @property
    def verts(self):
        return self.get(VERTS, 3)

    @property
    def Xc(self):
        return self.get(XC, 3)

    @property
    def kin(self) -> KinematicState:
        p, R = self.plan, self.get(R_, 3)
        p_e = self.get(P_E)
        eJ = self.get(EJ, p.nq)
        return KinematicState(self.u[: p.nq], self.get(P_B), p_e, R, self.get(BJ, p.nq), eJ, eJ, p.sim.robot.L_rod, p_e, R)

    @property
    def terms(self) -> RcmTerms:
        return RcmTerms(J=self.get(J_RCM, self.plan.n_u), v_des=self.get(V_RCM), p_rcm=self.get(P_RCM),
                        lam=float(self.ws[self.plan.off[LAM]]))

    @property
    def problem(self) -> ControlProblem | None:
        if self.behind:
            return None
        p = self.plan
        sim = p.sim
        return ControlProblem(self.get(J_T, p.n_u), self.get(SDOT), self.get(J_RCM, p.n_u), self.get(V_RCM), self.get(LB),
                              self.get(UB), sim.W_u, sim.W_s, sim.W_rcm, self.get(J_S, 6), self.get(BJ, p.nq),
                              sim.robot.L_rod, float(self.ws[p.off[LAM]]))
