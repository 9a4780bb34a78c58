"""The control step, one implementation: :func:`step_into`, compiled per (RCM model, controller) pair.

One step: the arm's kinematics (pinocchio, before the kernel: its pose ``H`` and LOCAL Jacobian
of {b}), the scope's frames (``rigid_scope_terms``; a flexible scope's bending section on top),
the RCM model's terms, the target's path, the camera's view, the feature set with alpha, the
latency line, the box on ``u_dot``, the posture task, the controller's law, and, when the step is
logged, its trace row (``record_pose``, ``record_command``). Every part is the one function of
its module; :func:`pair_step` binds the pair's terms kernel and law into the step
(:func:`rcmbench.jit.specialize`). When the model and the controller both have compiled kernels
(every bundled one) the step compiles as one kernel; otherwise (a part written in plain Python)
the *same* step runs interpreted, calling the compiled parts from Python.

One compiled step serves a rigid and a flexible scope (the bending section runs when the plan has
bending angles, ``nb > 0``). A QP law's fallback is compiled only once a step of the run needs it
(the law's deferred form first, :mod:`rcmbench.control.fallback`; :class:`StepPlan` takes that
step again with the law).

Inputs the kernel cannot make are made before it, in Python, in one place each: pinocchio, a
flexible scope's bending pose and Jacobian (``T_ec``, ``J_bend``), a waypoint path's position, and
the pixel noise (:meth:`~rcmbench.sim.simulator.Simulation.pixel_noise`, one draw per step,
before the view). The results a caller may look at land in one float ``workspace`` per step, laid
out by :func:`layout` and read by name through :class:`Step`. Everything constant over a run
travels in two packed arrays (``plan`` floats, ``ints``), so the kernel's call carries few
arguments (numba's dispatcher unboxes each one: docs/performance.md).

Phases (``rcmbench bench``), stamped inside the kernel on the cycle counter
(:mod:`rcmbench.clock`): kinematics (pinocchio + the scope's frames), RCM (the model's terms),
features (path, view, features, alpha, latency, the box), solve (posture task, the law and the
result object). Trace recording is outside the four.
"""

from __future__ import annotations

import re
import time

import numpy as np
import pinocchio as pin

from rcmbench.clock import ns_per_tick, ticks
from rcmbench.control.base import ControlProblem, command_bounds
from rcmbench.control.fallback import DEFERRED, deferred_form, is_deferred
from rcmbench.control.laws import LAWS
from rcmbench.control.rows import form_for
from rcmbench.jit import Kernel, kernel, source_digest, specialize
from rcmbench.rcm.base import RcmTerms
from rcmbench.rcm.kernels import TERMS
from rcmbench.scene.robot import bent_camera, rigid_scope_terms
from rcmbench.scene.state import KinematicState
from rcmbench.scene.target import PYTHON_PATH, path_position
from rcmbench.sim.plugin_guard import FAULT_FEATURES, FAULT_LAW, FAULT_TERMS, NO_FAULT, PluginGuard
from rcmbench.sim.trace import COMMAND_SLOTS, POSE_SLOTS, TraceBuffer, put, record_command, record_pose
from rcmbench.vision.camera import view
from rcmbench.vision.kernels import FEATURES

# the workspace's parts: the step's results (u_dot last), laid out by :func:`layout`
FIELDS = ("R", "p_b", "p_e", "p_c", "R_c", "bJ", "eJ", "cJ", "J_rcm", "v_rcm", "p_rcm", "lam", "p_tar", "verts", "Xc",
          "uv", "uv_meas", "s", "J_s", "J_t", "lb", "ub", "sdot", "u_pref", "u_dot")
(R_, P_B, P_E, P_C, R_C, BJ, EJ, CJ, J_RCM, V_RCM, P_RCM, LAM, P_TAR, VERTS, XC, UV, UV_MEAS, S, J_S, J_T, LB, UB, SDOT,
 U_PREF, U_DOT) = range(len(FIELDS))


def layout(nq: int, nb: int, n_u: int, n_rcm: int, nf: int, n_vertices: int) -> np.ndarray:
    """Start of each of :data:`FIELDS` in the workspace, and its total length (last entry)."""
    m = n_vertices
    sizes = (9, 3, 3, 3, 9, 6 * nq, 6 * nq, 6 * (nq + nb), n_rcm * n_u, n_rcm, 3, 1, 3, 3 * m, 3 * m, 2 * m, 2 * m, nf,
             6 * nf, nf * n_u, n_u, n_u, nf, n_u, n_u)
    return np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)


# scalar entries of ``ints``; then the workspace offsets (:func:`layout`), the plan's, the trace's
# column offsets (:data:`~rcmbench.sim.trace.POSE_SLOTS`, :data:`~rcmbench.sim.trace.COMMAND_SLOTS`)
# and the indices of the active decision variables (the controller's; locked bending left out)
INTS = ("nq", "nb", "n_u", "nx", "nf", "path_code", "has_noise", "latency", "n_active", "rcm_inequality")
NQ, NB, N_U, NX, NF, PATH_CODE, HAS_NOISE, LATENCY, N_ACTIVE, RCM_INEQUALITY = range(len(INTS))
# the plan's float parts (``rcm_params``, ``feature_params``: the model's and the feature set's
# ``parameters()``); SCALARS holds L_rod [m], dt [s], step time [s], the posture gain K_p [1/s],
# nanoseconds per clock tick
PLAN = ("camera", "corners", "u_min", "u_max", "udot_max", "K_s", "W_u", "W_s", "W_rcm", "Ad_eb", "p_tro",
        "p_tro_true", "path", "s_star", "s_step", "q_mid", "rcm_params", "feature_params", "scalars")
(CAMERA, CORNERS, U_MIN, U_MAX, UDOT_MAX, K_S, W_U, W_S, W_RCM, AD_EB, P_TRO, P_TRO_TRUE, PATH, S_STAR, S_STEP,
 Q_MID, RCM_PARAMS, FEATURE_PARAMS, SCALARS) = range(len(PLAN))
L_ROD, DT, STEP_TIME, POSTURE, NS_PER_TICK = range(5)
N_STAMPS = 5  # entry, after kinematics, RCM, features, law
N_POSE, N_CMD = len(POSE_SLOTS), len(COMMAND_SLOTS)


def pack(parts) -> tuple[np.ndarray, np.ndarray]:
    """Arrays flattened into one float array, and the start of each (last entry: the length)."""
    flat = [np.ravel(np.asarray(a, dtype=float)) for a in parts]
    return np.concatenate(flat), np.concatenate(([0], np.cumsum([a.size for a in flat]))).astype(np.int64)


@kernel
def _insert_zero_columns(J, at, k):
    """J with k zero columns inserted before column ``at`` (``at = cols``: appended)."""
    rows, cols = J.shape
    out = np.zeros((rows, cols + k))
    for i in range(rows):
        for j in range(cols):
            out[i, j if j < at else j + k] = J[i, j]
    return out


@kernel
def delayed(delay, dstate, s, J_s):
    """A latency line of ``L + 1 = delay.shape[0]`` entries: push this step's ``(s, J_s)`` and return
    the oldest kept, ``L`` steps old (the first one until ``L`` steps have passed). ``dstate`` =
    (entries kept, next slot); a row of ``delay`` holds ``s`` then ``J_s`` in C order."""
    size = delay.shape[0]
    nf = s.size
    slot = dstate[1]
    for i in range(nf):
        delay[slot, i] = s[i]
    for i in range(6 * nf):
        delay[slot, nf + i] = J_s.flat[i]
    dstate[1] = (slot + 1) % size
    dstate[0] = min(dstate[0] + 1, size)
    old = (dstate[1] - dstate[0]) % size
    return delay[old, :nf].copy(), delay[old, nf:].copy().reshape(nf, 6)


@kernel
def _columns(A, idx):
    """``A[:, idx]`` (numba's fancy indexing, as a C-ordered copy)."""
    out = np.empty((A.shape[0], idx.size))
    for i in range(A.shape[0]):
        for j in range(idx.size):
            out[i, j] = A[i, idx[j]]
    return out


@kernel
def _entries(x, idx):
    """``x[idx]`` of a vector, as a copy (an element loop: numba's fancy indexing compiles more)."""
    out = np.empty(idx.size)
    for j in range(idx.size):
        out[j] = x[idx[j]]
    return out


# placeholders: :func:`pair_step` binds the run's parts and whether the law is a deferred form
# (another law's codes pass)
apply_terms = apply_law = apply_features = defers = None


def step_into(row, ws, plan, ints, H, J_pin, T_ec, J_bend, u, t, k, p_tar, noise, s_prev, delay, dstate, stamps):
    """One control step into ``ws``, and its trace row into ``row`` when ``k > 0`` (step number k);
    returns ``(behind, visible, exitflag, fallback code, its flag, sigma_max, finite, lambda_geo,
    fault)``. ``fault`` is :data:`~rcmbench.sim.plugin_guard.NO_FAULT`, or which part returned
    arrays of the wrong shape (``FAULT_TERMS``, ``FAULT_FEATURES``, ``FAULT_LAW``): the step
    returns at once, before it writes them anywhere (a plug-in part's, :mod:`rcmbench.sim.plugin_guard`).
    A step composed with a deferred law (``defers``) whose QP failed returns fallback code
    :data:`~rcmbench.control.fallback.DEFERRED` before it writes ``u_dot`` or the trace row, with the
    latency line's counters as they were: the caller takes the step again with the law.

    ``apply_terms`` and ``apply_law`` are the RCM model's terms kernel and the controller's law
    (:func:`pair_step`). ``H``, ``J_pin``: pinocchio's pose and LOCAL Jacobian of {b}; ``T_ec``,
    ``J_bend`` the bending section's pose in {e} and body Jacobian (flexible scope); ``p_tar`` the
    target's position when its path is evaluated in Python; ``noise`` (n, 2) pixel noise [px];
    ``s_prev`` the last step's features (NaN for none); ``delay``, ``dstate`` the latency
    line (:func:`delayed`). ``stamps``: cycle-counter stamps (:data:`N_STAMPS`)."""
    a = len(INTS)
    off = ints[a : a + len(FIELDS) + 1]
    a += len(FIELDS) + 1
    po = ints[a : a + len(PLAN) + 1]
    a += len(PLAN) + 1
    at_pose = ints[a : a + N_POSE]
    at_cmd = ints[a + N_POSE : a + N_POSE + N_CMD]
    active = ints[a + N_POSE + N_CMD : a + N_POSE + N_CMD + ints[N_ACTIVE]]

    def part(i):  # the plan's part i (a view)
        return plan[po[i] : po[i + 1]]

    def keep(i, x):  # the workspace's part i = x, in C order
        put(ws, off[i], x)

    sc = part(SCALARS)
    nq, nb, n_u, nx = ints[NQ], ints[NB], ints[N_U], ints[NX]
    stamps[0] = ticks()
    L_rod = sc[L_ROD]
    # kinematics: the shaft's frames, then the camera's (the tip of the bending section, if any)
    R, p_b, p_e, bJ, eJ = rigid_scope_terms(H, J_pin, L_rod, part(AD_EB).reshape(-1, 6))
    if nb > 0:
        R_c, p_c, cJ = bent_camera(R, p_e, eJ, T_ec, J_bend)
    else:
        R_c, p_c, cJ = R, p_e, eJ
    keep(R_, R)
    keep(P_B, p_b)
    keep(P_E, p_e)
    keep(P_C, p_c)
    keep(R_C, R_c)
    keep(BJ, bJ)
    keep(EJ, eJ)
    keep(CJ, cJ)
    stamps[1] = ticks()
    # the RCM model's terms (over the arm's joints and its extra variables: no bending columns)
    J, v, p_rcm, lam = apply_terms(p_b, p_e, R, bJ, eJ, L_rod, u[nq + nb] if nx else 0.0, part(P_TRO),
                                   part(RCM_PARAMS))
    n_rcm = off[V_RCM + 1] - off[V_RCM]
    if J.shape[0] != n_rcm or J.shape[1] != nq + nx or v.size != n_rcm or p_rcm.size != 3:
        return False, False, 0, 0, 0, np.nan, True, np.nan, FAULT_TERMS
    J = np.ascontiguousarray(J)
    if nb > 0:
        J = _insert_zero_columns(J, nq, nb)
    lam = float(lam)
    keep(J_RCM, J)
    keep(V_RCM, v)
    keep(P_RCM, p_rcm)
    ws[off[LAM]] = lam
    stamps[2] = ticks()
    # the target, the camera's view and the features
    if ints[PATH_CODE] != PYTHON_PATH:
        p_tar = path_position(ints[PATH_CODE], part(PATH), t)
    camera = part(CAMERA)
    verts = p_tar + part(CORNERS).reshape(-1, 3)
    Xc, uv, behind, visible = view(verts, p_c, R_c, camera[0], camera[1], camera[2], camera[3], camera[4], camera[5])
    keep(P_TAR, p_tar)
    keep(VERTS, verts)
    keep(XC, Xc)
    keep(UV, uv)
    s_des = part(S_STEP) if t >= sc[STEP_TIME] else part(S_STAR)
    p_tro_true = part(P_TRO_TRUE)
    if behind:
        lam_geo = np.nan
        if k > 0:
            lam_geo = record_pose(row, at_pose, k, t, u[: nq + nb], lam, s_des, p_b, p_e, p_c, R_c, p_tro_true, p_rcm,
                                  R, p_tar, verts)
        return True, False, 0, 0, 0, np.nan, True, lam_geo, NO_FAULT
    uv_meas = uv + noise if ints[HAS_NOISE] else uv
    s, J_s, J_t = apply_features(Xc, uv_meas, s_prev, part(FEATURE_PARAMS), cJ)
    nf = ints[NF]
    if s.size != nf or J_s.shape[0] != nf or J_s.shape[1] != 6 or J_t.shape[0] != nf or J_t.shape[1] != nq + nb:
        return False, visible, 0, 0, 0, np.nan, True, np.nan, FAULT_FEATURES
    s, J_s, J_t = np.ascontiguousarray(s), np.ascontiguousarray(J_s), np.ascontiguousarray(J_t)
    s_ctrl = s
    kept, slot = dstate[0], dstate[1]  # the latency line's state before this step's entry
    if ints[LATENCY]:  # the controller sees the features (and their J_s) of L steps ago
        s_ctrl, J_s = delayed(delay, dstate, s, J_s)
        J_t = np.dot(J_s, cJ)
    if nx:
        J_t = _insert_zero_columns(J_t, nq + nb, nx)
    keep(UV_MEAS, uv_meas)
    keep(S, s)
    keep(J_S, J_s)
    keep(J_T, J_t)
    # the box and s_dot_des = -K_s (s - s*(t))
    lb, ub, sdot = command_bounds(u, part(U_MIN), part(U_MAX), part(UDOT_MAX), sc[DT],
                                  part(K_S), s_ctrl, s_des)
    keep(LB, lb)
    keep(UB, ub)
    keep(SDOT, sdot)
    stamps[3] = ticks()
    # the posture task's preferred velocity K_p (q_mid - q) on the arm's joints, and the law
    u_pref = np.zeros(n_u)
    if sc[POSTURE] != 0.0:
        q_mid = part(Q_MID)
        for i in range(nq):
            u_pref[i] = sc[POSTURE] * (q_mid[i] - u[i])
    keep(U_PREF, u_pref)
    W_u = part(W_U)
    if active.size < n_u:  # locked bending angles: the law sees the active columns, moves only those
        J_t, J = _columns(J_t, active), _columns(J, active)
        lb, ub = _entries(lb, active), _entries(ub, active)
        W_u, u_pref = _entries(W_u, active), _entries(u_pref, active)
    u_dot, flag, code, fb_flag = apply_law(J_t, J, sdot, v, lb, ub, W_u, part(W_S), part(W_RCM),
                                           J_s, bJ, L_rod, lam, u_pref, ints[RCM_INEQUALITY] != 0)
    stamps[4] = ticks()
    if u_dot.ndim != 1 or u_dot.size != active.size:
        return False, visible, 0, 0, 0, np.nan, True, np.nan, FAULT_LAW
    if defers and code == DEFERRED:  # the law's fallback is needed: the caller takes this step again with it
        dstate[0], dstate[1] = kept, slot
        return False, visible, int(flag), DEFERRED, 0, np.nan, True, np.nan, NO_FAULT
    if active.size < n_u:
        full = np.zeros(n_u)
        for i in range(active.size):
            full[active[i]] = u_dot[i]
        u_dot = full
    keep(U_DOT, u_dot)
    if k <= 0:
        return False, visible, int(flag), int(code), int(fb_flag), np.nan, True, np.nan, NO_FAULT
    lam_geo = record_pose(row, at_pose, k, t, u[: nq + nb], lam, s_des, p_b, p_e, p_c, R_c, p_tro_true, p_rcm, R, p_tar,
                          verts)
    solve_us = (stamps[4] - stamps[3]) * sc[NS_PER_TICK] * 1e-3
    sigma_max, finite = record_command(row, at_cmd, u_dot, nq + nb, s, uv_meas, visible, True, solve_us, J_t, J)
    return False, visible, int(flag), int(code), int(fb_flag), sigma_max, finite, lam_geo, NO_FAULT


_COMPOSED: dict[tuple, Kernel] = {}


def _part_key(fn, bundled: dict) -> str | None:
    """How a compiled part names the composed step: its name among the bundled ones, or, for a
    plug-in's kernel, its module and name with a digest of its module's source (a changed plug-in
    is a new name, never a stale cache); None for a part in plain Python."""
    name = next((k for k, f in bundled.items() if f is fn), None)
    if name is not None:
        return name
    if not isinstance(fn, Kernel):
        return None
    module = fn.py_func.__module__
    return re.sub(r"\W", "_", f"{module}_{fn.py_func.__name__}_{source_digest(module)}")


def _pair_kernel(terms: str, law: str, features: str = "polygon_feature_set", parts: tuple | None = None) -> Kernel:
    """:func:`step_into` composed with the terms kernel, the law and the feature set's function named
    ``terms``, ``law``, ``features`` (bundled names, or ``parts`` given), compiled for those only and
    cached as ``step_into__<terms>__<law>[__<features>]``; an unknown bundled name: KeyError."""
    key = (terms, law, features)
    if key not in _COMPOSED:
        fns = parts or (TERMS[terms], LAWS[law], FEATURES[features])
        suffix = f"{terms}__{law}" + ("" if features == "polygon_feature_set" else f"__{features}")
        _COMPOSED[key] = specialize(step_into, suffix, apply_terms=fns[0], apply_law=fns[1], apply_features=fns[2],
                                    defers=is_deferred(fns[1]))
    return _COMPOSED[key]


def step_parts(model_cls, controller_cls, features_cls, inequality: bool | None = None) -> tuple:
    """The (terms, law, features) functions a pair's step composes, from the three classes: the law
    in its form for the model's kind of RCM rows (``inequality``, the model class's by default)."""
    inequality = model_cls.inequality if inequality is None else inequality
    return model_cls.terms, form_for(controller_cls.law, inequality), features_cls.features


def step_keys(parts: tuple) -> tuple:
    """How the composed step names each part (:func:`_part_key`); a None means that part runs in plain
    Python, so the step is not compiled as one kernel."""
    return _part_key(parts[0], TERMS), _part_key(parts[1], LAWS), _part_key(parts[2], FEATURES)


def composed_parts(model, controller, features, compiled: bool = True, deferred: bool = False) -> tuple[tuple, bool]:
    """The (terms, law, features) a pair's step composes (instances: an RCM model, a controller, a
    feature set), and whether it is one compiled kernel: when all three parts are compiled kernels
    (and ``compiled``). ``deferred``: a compiled step composes the law's deferred form, when it has one
    (:mod:`rcmbench.control.fallback`); a step run by Python always composes the law itself."""
    parts = step_parts(type(model), type(controller), type(features), model.inequality)
    for what, obj, part in (("terms", model, parts[0]), ("law", controller, parts[1]), ("features", features, parts[2])):
        if part is None:
            raise TypeError(f"{type(obj).__name__} needs a {what} function (see its base class)")
    if compiled and deferred:
        first = (parts[0], deferred_form(parts[1]), parts[2])
        if None not in step_keys(first):
            return first, True
    return parts, compiled and None not in step_keys(parts)


def step_of(parts: tuple, one_kernel: bool):
    """The step composing ``parts`` (:func:`composed_parts`): one compiled kernel, or
    :func:`step_into` run by Python with its parts (a part in plain numpy: slower, same
    orchestration)."""
    if one_kernel:
        return _pair_kernel(*step_keys(parts), parts=parts).dispatcher
    return specialize(step_into, "python", compiled=False, apply_terms=parts[0], apply_law=parts[1],
                      apply_features=parts[2], defers=False)


def pair_step(model, controller, features, compiled: bool = True, deferred: bool = False):
    """The step for an RCM model, a controller and a feature set (instances): :func:`composed_parts`,
    :func:`step_of`."""
    return step_of(*composed_parts(model, controller, features, compiled, deferred))


class StepPlan:
    """Everything constant over a run, packed once; :attr:`step` is one control step."""

    def __init__(self, sim, compiled: bool = True):
        """``compiled=False`` runs :func:`step_into` by Python even for compiled parts (a check of
        the orchestration itself, and a debugging aid)."""
        self.sim = sim
        r, f, path = sim.robot, sim.features, sim.target.trajectory
        self.nq, self.nb, self.n_u, self.nx, self.nf = r.nq, sim.nb, sim.n_u, sim.rcm.extra_variables, f.n
        self.n_rcm = sim.W_rcm.size
        self.off = layout(self.nq, self.nb, self.n_u, self.n_rcm, self.nf, len(sim.target.corners))
        self.size = int(self.off[-1])
        self.sigma = sim.perturbation.image_noise_px
        c = sim.camera
        step_time, s_step = (np.inf, sim.s_star) if sim.s_step is None else sim.s_step
        self.plan, plan_off = pack((
            [c.fx, c.fy, c.cx, c.cy, float(c.width), float(c.height)], sim.target.corners,
            sim.u_min, sim.u_max, sim.udot_max, sim.K_s, sim.W_u, sim.W_s, sim.W_rcm, r.Ad_eb, sim.rcm.p_tro, sim.p_tro,
            path.params, sim.s_star, s_step, sim.q_mid, sim.rcm.parameters(), f.parameters(),
            [r.L_rod, sim.scenario.dt, step_time, sim.posture_gain, ns_per_tick()]))
        latency = sim.perturbation.latency_steps
        self.active = np.flatnonzero(sim.active).astype(np.int64)
        if self.active.size < self.n_u and not self.nb:  # the step moves only the active columns of a bending scope
            raise ValueError("only a flexible scope's bending angles can be locked: a rigid scope's step moves every variable")
        scalars = (self.nq, self.nb, self.n_u, self.nx, self.nf, path.code, self.sigma > 0.0, latency,
                   self.active.size, sim.rcm.inequality)
        trace = TraceBuffer(0, self.nq + self.nb, self.nf)  # the run's trace columns
        self.ints = np.concatenate((np.array(scalars, dtype=np.int64), self.off, plan_off, trace.offsets(POSE_SLOTS),
                                    trace.offsets(COMMAND_SLOTS), self.active))
        self.delay = np.zeros((latency + 1, 7 * self.nf))
        self.dstate = np.zeros(2, dtype=np.int64)
        self.compiled = compiled
        parts, one_kernel = composed_parts(sim.rcm, sim.controller, sim.features, compiled, deferred=True)
        self.guard = PluginGuard(sim, parts)  # a plug-in part run by Python is checked at each call
        self.one_kernel = one_kernel
        self.kernel = step_of(parts if one_kernel else self.guard.wrap(parts), one_kernel)
        self.defers = is_deferred(parts[1])  # a compiled step with the law's deferred form: switches at its first fallback
        self.no_command = np.zeros(self.n_u)
        self.step = self._step_function()

    def switch_to_fallback(self):
        """Compose the step with the law's fallback and keep it from now on (after a step whose
        deferred fallback was needed, or to compile it ahead): :attr:`step` takes it; returns the
        kernel."""
        parts, one_kernel = composed_parts(self.sim.rcm, self.sim.controller, self.sim.features, self.compiled)
        self.kernel = step_of(parts if one_kernel else self.guard.wrap(parts), one_kernel)
        self.defers = False
        self.step = self._step_function()
        return self.kernel

    def reset(self) -> None:
        """Empty the latency line."""
        self.dstate[:] = 0

    def probe(self) -> None:
        """Before a compiled step composed with plug-in parts runs: one step at the initial state, by
        Python, with each plug-in part's Python form checked (:class:`~rcmbench.sim.plugin_guard.PluginFault`
        names the part); nothing of it is kept (call :meth:`reset` and the simulation's after it)."""
        if not self.guard or not self.one_kernel:
            return
        parts, _ = composed_parts(self.sim.rcm, self.sim.controller, self.sim.features, False)
        step = step_of(self.guard.wrap(parts, python_forms=True), False)
        self._step_function(step, defers=False)(self.sim.u0.copy(), 0.0, None)

    def _step_function(self, step=None, defers: bool | None = None):
        """The step as a closure over this run's constants (held as locals, not looked up as
        attributes: the Python around the kernel is on every step's path); ``step``, ``defers``:
        another step than :attr:`kernel` (the probe's)."""
        plan, sim = self, self.sim
        model, data, fid, bending = sim.robot.model, sim.robot.data, sim.robot.fid_b, sim.robot.bending
        bending_terms = sim.robot.bending_terms
        packed, ints, size, off = self.plan, self.ints, self.size, self.off
        u_dot = slice(int(off[U_DOT]), int(off[U_DOT + 1]))
        nq, nb, sigma = self.nq, self.nb, self.sigma
        no_features = np.full(self.nf, np.nan)  # s_prev before the first step
        python_path = sim.target.trajectory.code == PYTHON_PATH
        no_target = np.zeros(3)  # p_tar argument when the kernel evaluates the path
        no_noise = np.zeros((len(sim.target.corners), 2))
        T_rigid, J_rigid = np.eye(4), np.zeros((6, 0))
        scratch = np.zeros(1)
        delay, dstate = self.delay, self.dstate
        stamps = np.zeros(N_STAMPS, dtype=np.int64)
        rate = ns_per_tick()
        result = sim.controller.result
        step = self.kernel if step is None else step
        defers = self.defers if defers is None else defers
        joint_jacobians, frame_placement, frame_jacobian = pin.computeJointJacobians, pin.updateFramePlacement, \
            pin.getFrameJacobian
        now, empty, local = time.perf_counter_ns, np.empty, pin.ReferenceFrame.LOCAL

        def control_step(u: np.ndarray, t: float, s_prev: np.ndarray | None, clock: list | None = None, row=None,
                         k: int = 0) -> Step:
            """One control step at state u, time t [s]; with ``row`` (a row of the run's trace, step
            number ``k >= 1``) its trace row too. ``clock``, when given, receives perf_counter_ns
            stamps: start, after kinematics, RCM, features, and the end (the bench's phases)."""
            nonlocal step, defers
            start = now() if clock is not None else 0
            joint_jacobians(model, data, u[:nq] if u.size > nq else u)
            H = frame_placement(model, data, fid).homogeneous
            J_pin = frame_jacobian(model, data, fid, local)
            T_ec, J_bend = (T_rigid, J_rigid) if bending is None else bending_terms(u[nq : nq + nb])
            ws = empty(size)
            p_tar = sim.target.position(t) if python_path else no_target
            noise = sim.pixel_noise(no_noise.shape[0]) if sigma > 0.0 else no_noise
            prev = no_features if s_prev is None else s_prev
            call = now() if clock is not None else 0
            args = (scratch if row is None else row, ws, packed, ints, H, J_pin, T_ec, J_bend, u, float(t),
                    0 if row is None else k, p_tar, noise, prev, delay, dstate, stamps)
            out = step(*args)
            if defers and out[3] == DEFERRED:  # the same step, by the step with the law's fallback (compiled now)
                step, defers = plan.switch_to_fallback(), False
                out = step(*args)
            st = Step(plan, ws, u, out)
            if not st.behind and not st.fault:
                st.command = ws[u_dot]
                st.result = result(st.command, out[2], out[3], out[4])
            if clock is not None:
                end = now()
                s0, s1, s2, s3 = stamps[:4].tolist()
                clock += (start, call + int((s1 - s0) * rate), call + int((s2 - s0) * rate))
                if not st.behind:
                    clock += (call + int((s3 - s0) * rate), end)
            return st

        return control_step


class Step:
    """One step's results, read from its workspace on demand: the kinematic state, the RCM terms,
    the features, the control problem the law solved, the law's command and the controller's
    result (whose ``u_dot`` is the command unless the controller replaced it)."""

    __slots__ = ("plan", "ws", "u", "behind", "visible", "command", "result", "sigma_max", "finite", "lam_geo", "fault")

    def __init__(self, plan: StepPlan, ws: np.ndarray, u: np.ndarray, out: tuple):
        self.plan, self.ws, self.u, self.command, self.result = plan, ws, u, None, None
        self.behind, self.visible, _, _, _, self.sigma_max, self.finite, self.lam_geo, self.fault = out

    def get(self, field: int, cols: int = 0) -> np.ndarray:
        off = self.plan.off
        a = self.ws[off[field] : off[field + 1]].copy()
        return a.reshape(-1, cols) if cols else a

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
        p = self.plan
        return KinematicState(self.u[: p.nq], self.get(P_B), self.get(P_E), self.get(R_, 3), self.get(BJ, p.nq),
                              self.get(EJ, p.nq), self.get(CJ, p.nq + p.nb), p.sim.robot.L_rod, self.get(P_C),
                              self.get(R_C, 3))

    @property
    def terms(self) -> RcmTerms:
        return RcmTerms(J=self.get(J_RCM, self.plan.n_u), v_des=self.get(V_RCM), p_rcm=self.get(P_RCM),
                        lam=float(self.ws[self.plan.off[LAM]]))

    @property
    def problem(self) -> ControlProblem | None:
        """The problem the law solved (over the active variables)."""
        if self.behind:
            return None
        p = self.plan
        sim, a = p.sim, p.active
        return ControlProblem(self.get(J_T, p.n_u)[:, a], self.get(SDOT), self.get(J_RCM, p.n_u)[:, a],
                              self.get(V_RCM), self.get(LB)[a], self.get(UB)[a], sim.W_u[a], sim.W_s, sim.W_rcm,
                              self.get(J_S, 6), self.get(BJ, p.nq), sim.robot.L_rod, float(self.ws[p.off[LAM]]),
                              self.get(U_PREF)[a], bool(sim.rcm.inequality))
