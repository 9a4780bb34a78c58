"""The compiled control step: the same kernels as the object path, without Python objects between them.

:meth:`Simulation.object_step` builds a :class:`~rcmbench.sim.simulator.Step` of Python objects
(kinematic state, RCM terms, control problem) and calls each model's kernel through them. For a
rigid scope without latency, with models and a controller that have compiled kernels (every
bundled one), the step instead is pinocchio and one kernel, :func:`step_into`: kinematics, the RCM
terms, the target's path, the camera's view, the features with alpha, the box and the law, passing
results through one float ``workspace`` array (a fresh one per step, laid out by :func:`layout`).
Everything constant over a run travels in two packed arrays (``plan`` floats, ``ints``), so the
kernel's call carries few arguments. The arithmetic is the same functions in the same order, so
both paths give bitwise-identical traces (``tests/sim/test_compiled_step.py``). Python is left
with pinocchio, the pixel-noise draw (numpy's generator), waypoint paths and the result object.

Phases, as ``rcmbench bench`` reports them, stamped inside the kernel on ``perf_counter``'s clock
(:mod:`rcmbench.clock`): kinematics (pinocchio + the scope's frames), RCM (the model's terms),
features (path, view, features, alpha, the box), solve (the law and the result object).
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from rcmbench.clock import stamp
from rcmbench.control.base import ControlProblem, command_bounds
from functools import lru_cache

from rcmbench.control.laws import LAWS, law_name
from rcmbench.jit import Kernel, kernel, specialize
from rcmbench.rcm.base import RcmTerms
from rcmbench.rcm.kernels import TERMS, terms_name
from rcmbench.scene.robot import KinematicState, rigid_scope_terms
from rcmbench.scene.target import PYTHON_PATH, path_position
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
    """Part ``i`` of ``ws`` = ``a`` in C order (an element loop: numba's slice assignment costs ~20x)."""
    o = off[i]
    for j, v in enumerate(a.flat):
        ws[o + j] = v


@kernel
def _get(ws, off, i):
    """Part ``i`` of ``ws`` (a view)."""
    return ws[off[i] : off[i + 1]]


@kernel
def _get2(ws, off, i, cols):
    """Part ``i`` of ``ws`` as a C-ordered matrix with ``cols`` columns (a view)."""
    return ws[off[i] : off[i + 1]].reshape(-1, cols)


@kernel
def _pad_columns(J, k):
    """``np.hstack((J, np.zeros((rows, k))))``: J with k zero columns appended (lambda_3's)."""
    rows, cols = J.shape
    out = np.zeros((rows, cols + k))
    for i in range(rows):
        for j in range(cols):
            out[i, j] = J[i, j]
    return out


# scalar entries of ``ints``, then the workspace offsets (:func:`layout`), then the plan's
INTS = ("nq", "n_u", "nx", "nf", "n_rcm", "depth_code", "closed_loop", "plane_rcm", "const_lambda", "path_code",
        "has_noise")
(NQ, N_U, NX, NF, N_RCM, DEPTH_CODE, CLOSED_LOOP, PLANE_RCM, CONST_LAMBDA, PATH_CODE, HAS_NOISE) = range(len(INTS))
# the plan's float parts; SCALARS holds L_rod [m], dt [s], z* [m], a* [px^2], depth scale, K_rcm, step time [s],
# the posture gain K_p [1/s]
PLAN = ("camera", "belief", "corners", "u_min", "u_max", "udot_max", "K_s", "W_u", "W_s", "W_rcm", "Ad_eb", "p_tro",
        "path", "s_star", "s_step", "q_mid", "scalars")
(CAMERA, BELIEF, CORNERS, U_MIN, U_MAX, UDOT_MAX, K_S, W_U, W_S, W_RCM, AD_EB, P_TRO, PATH, S_STAR, S_STEP, Q_MID,
 SCALARS) = range(len(PLAN))
L_ROD, DT, Z_STAR, A_STAR, DEPTH_SCALE, K_RCM, STEP_TIME, POSTURE = range(8)


def pack(parts) -> tuple[np.ndarray, np.ndarray]:
    """Arrays flattened into one float array, and the start of each (last entry: the length)."""
    flat = [np.ravel(np.asarray(a, dtype=float)) for a in parts]
    return np.concatenate(flat), np.concatenate(([0], np.cumsum([a.size for a in flat]))).astype(np.int64)


apply_terms = apply_law = None  # placeholders: :func:`pair_step` binds the pair's kernels


def step_into(ws, plan, ints, H, J_pin, u, t, p_tar, noise, prev_alpha, stamps):
    """One control step into ``ws``; returns ``(behind, visible, exitflag, fallback code, its flag)``.

    ``apply_terms`` and ``apply_law`` are the RCM model's terms kernel and the controller's law:
    :func:`pair_step` makes the kernel for one pair.

    ``H``, ``J_pin``: pinocchio's pose and LOCAL Jacobian of {b}; ``p_tar`` the target's position
    when its path is evaluated in Python; ``noise`` (n, 2) pixel noise [px]; ``prev_alpha`` the last
    step's alpha [deg] (NaN for none). ``stamps[0:3]``: monotonic ns after kinematics, RCM,
    features (:func:`~rcmbench.clock.stamp`; ``stamps[3:5]`` its scratch)."""
    n_ws = len(FIELDS) + 1
    off = ints[len(INTS) : len(INTS) + n_ws]
    po = ints[len(INTS) + n_ws :]
    sc = _get(plan, po, SCALARS)
    nq, nx, nf = ints[NQ], ints[NX], ints[NF]
    L_rod = sc[L_ROD]
    # kinematics: rigid_scope_terms
    R, p_b, p_e, bJ, eJ = rigid_scope_terms(H, J_pin, L_rod, _get2(plan, po, AD_EB, 6))
    _put(ws, off, R_, R)
    _put(ws, off, P_B, p_b)
    _put(ws, off, P_E, p_e)
    _put(ws, off, BJ, bJ)
    _put(ws, off, EJ, eJ)
    stamp(stamps, 0)
    # the RCM model's terms
    J, v, p_rcm, lam = apply_terms(p_b, p_e, R, bJ, eJ, L_rod, u[nq] if nx else 0.0, _get(plan, po, P_TRO), sc[K_RCM],
                                   ints[CLOSED_LOOP] != 0, ints[N_RCM], ints[PLANE_RCM] != 0, ints[CONST_LAMBDA] != 0)
    J = np.ascontiguousarray(J)
    lam = float(lam)
    _put(ws, off, J_RCM, J)
    _put(ws, off, V_RCM, v)
    _put(ws, off, P_RCM, p_rcm)
    ws[off[LAM]] = lam
    stamp(stamps, 1)
    # the target, the camera's view and the features
    if ints[PATH_CODE] >= 0:
        p_tar = path_position(ints[PATH_CODE], _get(plan, po, PATH), t)
    camera = _get(plan, po, CAMERA)
    verts = p_tar + _get2(plan, po, CORNERS, 3)
    Xc, uv, behind, visible = view(verts, p_e, R, camera[0], camera[1], camera[2], camera[3], camera[4], camera[5])
    _put(ws, off, P_TAR, p_tar)
    _put(ws, off, VERTS, verts)
    _put(ws, off, XC, Xc)
    _put(ws, off, UV, uv)
    if behind:
        return True, False, 0, 0, 0
    uv_meas = uv + noise if ints[HAS_NOISE] else uv
    belief = _get(plan, po, BELIEF)
    s, J_s, J_t, A, B = polygon_features(Xc, uv_meas, nf, sc[Z_STAR], sc[A_STAR], ints[DEPTH_CODE], sc[DEPTH_SCALE],
                                         belief[0], belief[1], belief[2], belief[3], eJ)
    if nf == 4:
        s[3] = polygon_alpha(A, B, prev_alpha)
    if nx:
        J_t = _pad_columns(J_t, nx)
    _put(ws, off, UV_MEAS, uv_meas)
    _put(ws, off, S, s)
    _put(ws, off, J_S, J_s)
    _put(ws, off, J_T, J_t)
    # the box and s_dot_des = -K_s (s - s*(t))
    s_des = _get(plan, po, S_STEP) if t >= sc[STEP_TIME] else _get(plan, po, S_STAR)
    lb, ub, sdot = command_bounds(u, _get(plan, po, U_MIN), _get(plan, po, U_MAX), _get(plan, po, UDOT_MAX), sc[DT],
                                  _get(plan, po, K_S), s, s_des)
    _put(ws, off, LB, lb)
    _put(ws, off, UB, ub)
    _put(ws, off, SDOT, sdot)
    stamp(stamps, 2)
    # the posture task's preferred velocity K_p (q_mid - q) on the arm's joints, and the law
    u_pref = np.zeros(u.size)
    if sc[POSTURE] != 0.0:
        q_mid = _get(plan, po, Q_MID)
        for i in range(nq):
            u_pref[i] = sc[POSTURE] * (q_mid[i] - u[i])
    u_dot, flag, code, fb_flag = apply_law(J_t, J, sdot, v, lb, ub, _get(plan, po, W_U), _get(plan, po, W_S),
                                           _get(plan, po, W_RCM), J_s, bJ, L_rod, lam, u_pref)
    _put(ws, off, U_DOT, u_dot)
    return False, visible, int(flag), int(code), int(fb_flag)


@lru_cache(maxsize=None)
def pair_step(terms: str, law: str) -> Kernel:
    """:func:`step_into` composed with the terms kernel ``TERMS[terms]`` and the law ``LAWS[law]``
    (compiled for those only, cached as ``step_into__<terms>__<law>``); unknown names: KeyError."""
    return specialize(step_into, f"{terms}__{law}", apply_terms=TERMS[terms], apply_law=LAWS[law])


@kernel
def record_into(row, at_pose, at_cmd, ws, off, nq, n_u, k, t, u, u_dot, s_des, p_tro, behind, visible, ok, solve_us):
    """:func:`~rcmbench.sim.trace.record_pose` and, unless behind, :func:`record_command` from the
    workspace, with ``u_dot`` the command applied. Returns ``(sigma_max, finite, lambda_geo)``."""
    R = _get2(ws, off, R_, 3)
    p_e = _get(ws, off, P_E)
    lam_geo = record_pose(row, at_pose, k, t, u[:nq], ws[off[LAM]], s_des, _get(ws, off, P_B), p_e, p_e, R, p_tro,
                _get(ws, off, P_RCM), R, _get(ws, off, P_TAR), _get2(ws, off, VERTS, 3))
    if behind:
        return np.nan, True, lam_geo
    sigma_max, finite = record_command(row, at_cmd, u_dot, nq, _get(ws, off, S), _get2(ws, off, UV_MEAS, 2), visible,
                                       ok, solve_us, _get2(ws, off, J_T, n_u), _get2(ws, off, J_RCM, n_u))
    return sigma_max, finite, lam_geo


def compiles(sim) -> bool:
    """Whether ``sim`` can run the compiled step: a rigid scope, no latency, and a feature set,
    RCM model and controller with compiled kernels here."""
    return (
        sim.robot.bending is None
        and not sim.perturbation.latency_steps
        and type(sim.features).evaluate_task is FeatureSet.evaluate_task
        and terms_name(sim.rcm) is not None
        and law_name(sim.controller) is not None
    )


class CompiledStep:
    """Everything constant over a run, packed once; :attr:`step` is one control step."""

    def __init__(self, sim):
        self.sim = sim
        r, f, path = sim.robot, sim.features, sim.target.trajectory
        self.robot, self.controller = r, sim.controller
        self.nq, self.n_u, self.nx, self.nf = r.nq, sim.n_u, sim.rcm.extra_variables, f.n
        self.n_rcm = sim.W_rcm.size
        self.off = layout(self.nq, self.n_u, self.n_rcm, self.nf, len(sim.target.corners))
        self.size = int(self.off[-1])
        p_tro, gain, closed_loop, n_rcm, plane_rcm, const_lambda = sim.rcm.kernel_arguments()
        self.sigma = sim.perturbation.image_noise_px
        c, b = sim.camera, sim.belief_camera
        step_time, s_step = (np.inf, sim.s_star) if sim.s_step is None else sim.s_step
        self.plan, plan_off = pack((
            [c.fx, c.fy, c.cx, c.cy, float(c.width), float(c.height)], [b.fx, b.fy, b.cx, b.cy], sim.target.corners,
            sim.u_min, sim.u_max, sim.udot_max, sim.K_s, sim.W_u, sim.W_s, sim.W_rcm, r.Ad_eb, p_tro, path.params,
            sim.s_star, s_step, sim.q_mid,
            [r.L_rod, sim.scenario.dt, f.z_star, f.a_star, f.depth_scale, gain, step_time, sim.posture_gain]))
        self.kernel = pair_step(terms_name(sim.rcm), law_name(sim.controller))
        scalars = (self.nq, self.n_u, self.nx, self.nf, n_rcm,
                   f.depth_code, closed_loop, plane_rcm, const_lambda, path.code, self.sigma > 0.0)
        self.ints = np.concatenate((np.array(scalars, dtype=np.int64), self.off, plan_off))
        self.python_path = path.code == PYTHON_PATH
        self.no_target = np.zeros(3)  # p_tar argument when the kernel evaluates the path
        self.no_noise = np.zeros((len(sim.target.corners), 2))
        self.no_command = np.zeros(self.n_u)  # recorded for no step (behind): never written
        self.stamps = np.zeros(5, dtype=np.int64)  # 3 phase stamps, then the kernel clock's scratch
        self.u_dot = slice(int(self.off[U_DOT]), int(self.off[U_DOT + 1]))

        self.step = self._step_function()

    def _step_function(self):
        """The step as a closure over this run's constants (locals, not attribute look-ups: the
        Python around the kernel is a fifth of a QP step)."""
        plan, model, data, fid = self, self.robot.model, self.robot.data, self.robot.fid_b
        packed, ints, stamps, size, u_dot = self.plan, self.ints, self.stamps, self.size, self.u_dot
        nq, nx, four, sigma = self.nq, self.nx, self.nf == 4, self.sigma
        sim, python_path, no_target, no_noise = self.sim, self.python_path, self.no_target, self.no_noise
        result = self.controller.result
        step = self.kernel.dispatcher  # the compiled pair (no Python wrapper in between)
        joint_jacobians, frame_placement, frame_jacobian = pin.computeJointJacobians, pin.updateFramePlacement, \
            pin.getFrameJacobian
        now, empty, nan, local = time.perf_counter_ns, np.empty, np.nan, pin.ReferenceFrame.LOCAL

        def control_step(u: np.ndarray, t: float, s_prev: np.ndarray | None, clock: list | None = None) -> WorkspaceStep:
            """One control step at state u, time t [s] (``clock``: see ``Simulation.control_step``)."""
            if clock is not None:
                clock.append(now())
            joint_jacobians(model, data, u[:nq] if nx else u)
            H = frame_placement(model, data, fid).homogeneous
            J_pin = frame_jacobian(model, data, fid, local)
            ws = empty(size)
            p_tar = sim.target.position(t) if python_path else no_target
            noise = sim.pixel_noise(no_noise.shape[0]) if sigma > 0.0 else no_noise
            prev = float(s_prev[3]) if four and s_prev is not None else nan
            behind, visible, flag, code, fb_flag = step(ws, packed, ints, H, J_pin, u, float(t), p_tar, noise, prev,
                                                             stamps)
            st = WorkspaceStep(plan, ws, u, behind, visible)
            if not behind:
                st.result = result(ws[u_dot], flag, code, fb_flag)
            if clock is not None:
                if behind:  # like the object path: start, kinematics, RCM
                    clock += stamps[:2].tolist()
                else:
                    clock += stamps[:3].tolist()
                    clock.append(now())
            return st

        return control_step


class WorkspaceStep:
    """One compiled step's results, read from its workspace on demand (the :class:`Step` fields)."""

    __slots__ = ("plan", "ws", "u", "behind", "visible", "result")

    def __init__(self, plan: CompiledStep, ws: np.ndarray, u: np.ndarray, behind: bool, visible: bool):
        self.plan, self.ws, self.u, self.behind, self.visible, self.result = plan, ws, u, behind, visible, None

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
                              sim.robot.L_rod, float(self.ws[p.off[LAM]]), sim.preferred_velocity(self.u))
