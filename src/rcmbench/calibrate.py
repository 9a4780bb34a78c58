"""Calibrate the paper's unstated scene to its stated initial conditions.

The paper states the initial features of Case 1, ``[178.09, 177.69, 139.25, 64.98]`` (target at
``[-50, 525, 5]`` mm), Case 5's initial image position ``[95.83, 95.35]`` px (target at
``[-150, 625, 5]`` mm) and lambda_0 = 0.66, with one initial configuration for every case.
Design choices (robot base pose, scope mount, L_rod, lambda_0, target size) come from a design
scene; the optimiser (``scipy.optimize.least_squares``) then finds the initial joint angles q0,
the camera view angle and the target yaw that reproduce the stated values, within the UR5's
joint limits. :func:`initial_conditions` evaluates any scene against the stated values; the
report prints its residuals for the scene actually used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from rcmbench.config import SceneConfig, StaticTrajectory
from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.scene.target import Target, make_trajectory
from rcmbench.spatial import skew
from rcmbench.units import rad_to_deg
from rcmbench.vision.camera import PinholeCamera
from rcmbench.vision.features import Features2Dof, Features4Dof

CASE1_TARGET = (-50.0, 525.0, 5.0)  # [mm]
CASE1_FEATURES = (178.09, 177.69, 139.25, 64.98)  # [px, px, mm, deg]
CASE1_TOL = (1.0, 1.0, 1.0, 0.5)
CASE5_TARGET = (-150.0, 625.0, 5.0)  # [mm]
CASE5_IMAGE = (95.83, 95.35)  # [px]
CASE5_TOL = (1.5, 1.5)
LAMBDA0 = 0.66
LAMBDA0_TOL = 0.01
Z_STAR = 0.1  # [m]


@dataclass
class Check:
    name: str
    stated: float
    measured: float
    tolerance: float
    unit: str

    @property
    def residual(self) -> float:
        return self.measured - self.stated

    @property
    def ok(self) -> bool:
        return abs(self.residual) <= self.tolerance


def _features(camera: PinholeCamera, target_cfg, k, target_mm, cls):
    """The features ``cls`` of the target (``target_cfg``, centred at ``target_mm``) seen by
    ``camera`` from the kinematic state ``k``."""
    target = Target(target_cfg, make_trajectory(StaticTrajectory(kind="static", position=target_mm), 1.0))
    Xc = camera.to_camera(target.vertices(0.0), k.p_c, k.R_c)
    f = cls(camera, target.width * target.height, Z_STAR)
    return f.evaluate(Xc, camera.project(Xc))[0]


def _straight(robot: LaparoscopeRobot):
    return np.zeros(robot.n_bend) if robot.n_bend else None


def stated_features(camera_cfg, target_cfg, robot: LaparoscopeRobot, q: np.ndarray) -> np.ndarray:
    """Case 1's four features and Case 5's image position at joint angles ``q`` [rad] (the scope
    straight), with a scene's camera and target tables: the values the paper states at q0."""
    k = robot.kinematics(q, _straight(robot))
    camera = PinholeCamera(camera_cfg)
    return np.concatenate((_features(camera, target_cfg, k, CASE1_TARGET, Features4Dof),
                           _features(camera, target_cfg, k, CASE5_TARGET, Features2Dof)))


def camera_pose_error(robot: LaparoscopeRobot, q: np.ndarray, p_ref: np.ndarray, R_ref: np.ndarray):
    """The camera's pose at ``q`` [rad] (scope straight) against ``(p_ref [m], R_ref)``: residuals
    ``[(p_c - p_ref) [mm]; 100 (R_c - R_ref) entries]`` (12,) and their Jacobian (12 x N) from the
    body twists of cJ_c = [J_w; J_v]: ``d p_c = R_c J_v dq``, ``d R_c = R_c [J_w dq]x``."""
    k = robot.kinematics(q, _straight(robot))
    n = robot.nq
    J = np.empty((12, n))
    J[:3] = 1e3 * (k.R_c @ k.cJ_c[3:, :n])
    for j in range(n):
        J[3:, j] = 100.0 * (k.R_c @ skew(k.cJ_c[:3, j])).ravel()
    return np.concatenate(((k.p_c - p_ref) * 1e3, (k.R_c - R_ref).ravel() * 100)), J


def camera_pose_fit(robot: LaparoscopeRobot, p_ref: np.ndarray, R_ref: np.ndarray):
    """(residuals(q), Jacobian(q)) of :func:`camera_pose_error`, as ``least_squares`` takes them."""
    def residuals(q):
        return camera_pose_error(robot, q, p_ref, R_ref)[0]

    def jacobian(q):
        return camera_pose_error(robot, q, p_ref, R_ref)[1]

    return residuals, jacobian


def initial_conditions(scene: SceneConfig) -> dict:
    """The stated initial conditions beside this scene's values, and the plausibility checks."""
    robot = LaparoscopeRobot(scene)
    s = stated_features(scene.camera, scene.target, robot, robot.q0)
    s1, s5 = s[:4], s[4:]
    k = robot.kinematics(robot.q0, _straight(robot))
    if scene.trocar.lambda0 is not None:
        lam0 = scene.trocar.lambda0
    else:
        p_tro = np.asarray(scene.trocar.position) * 1e-3
        lam0 = float(k.z_b @ (p_tro - k.p_b)) / k.L_rod
    names = ("u_c", "v_c", "s3", "alpha")
    units = ("px", "px", "mm", "deg")
    checks = [Check(f"Case 1 {n}", st, float(v), tol, u) for n, st, v, tol, u in zip(names, CASE1_FEATURES, s1, CASE1_TOL, units)]
    checks += [Check(f"Case 5 {n}", st, float(v), tol, "px") for n, st, v, tol in zip(names[:2], CASE5_IMAGE, s5, CASE5_TOL)]
    checks.append(Check("lambda0", LAMBDA0, float(lam0), LAMBDA0_TOL, ""))
    joints = robot.joint_positions(robot.q0)
    q0 = robot.q0
    return {
        "checks": checks,
        "within_joint_limits": bool(np.all(q0 >= robot.q_lower) and np.all(q0 <= robot.q_upper)),
        "lowest_joint_z_mm": float(joints[1:, 2].min() * 1e3),
        "lowest_scope_z_mm": float(min(k.p_b[2], k.p_e[2]) * 1e3),
        "L_rod_mm": float(k.L_rod * 1e3),
        "L_in0_mm": float((1.0 - lam0) * k.L_rod * 1e3),
        "camera_position_mm": [float(x) for x in k.p_c * 1e3],
        "optical_axis_tilt_deg": float(np.degrees(np.arccos(np.clip(-k.R[2, 2], -1.0, 1.0)))),
    }


def plausible(ic: dict) -> bool:
    """Joint angles inside the limits and nothing below the table plane z = 0."""
    return ic["within_joint_limits"] and ic["lowest_joint_z_mm"] > 0.0 and ic["lowest_scope_z_mm"] > 0.0


def _with(scene: SceneConfig, q0_deg, view_angle, yaw) -> SceneConfig:
    d = scene.model_dump()
    d["robot"]["q0"] = tuple(float(x) for x in q0_deg)
    d["camera"]["view_angle"] = float(view_angle)
    d["target"]["yaw"] = float(yaw)
    return SceneConfig.model_validate(d)


def calibrate(design: SceneConfig) -> tuple[SceneConfig, dict]:
    """Solve for q0, view angle and target yaw from the design's values as the initial guess."""
    robot = LaparoscopeRobot(design)
    tol = np.array(CASE1_TOL + CASE5_TOL)
    stated = np.array(CASE1_FEATURES + CASE5_IMAGE)

    n = robot.nq

    def unpack(x):
        return rad_to_deg(x[:n]), x[n], x[n + 1]

    def res(x):  # the arm depends on q0 only: one robot; the view angle sets the focal length, the yaw the target
        camera = design.camera.model_copy(update={"view_angle": float(x[n])})
        target = design.target.model_copy(update={"yaw": float(x[n + 1])})
        return (stated_features(camera, target, robot, x[:n]) - stated) / tol

    x0 = np.concatenate((robot.q0, [design.camera.view_angle, design.target.yaw]))
    lo = np.concatenate((robot.q_lower, [30.0, -180.0]))
    hi = np.concatenate((robot.q_upper, [150.0, 180.0]))
    sol = least_squares(res, np.clip(x0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    q0, va, yaw = unpack(sol.x)
    scene = _with(design, np.round(q0, 6), round(float(va), 6), round(float(yaw), 6))
    return scene, {"cost": float(sol.cost), "nfev": int(sol.nfev), "success": bool(sol.success)}


POSTURE_WEIGHT = 1e-2  # [mm per rad]: how much the fit of another arm prefers its design's q0 (redundancy)


def calibrate_arm(paper: SceneConfig, design: SceneConfig) -> tuple[SceneConfig, dict]:
    """The paper scene on another arm: q0 of ``design``'s arm (its base pose, mount and q0 guess)
    that puts the camera exactly where ``paper`` has it, with the paper's scope length, lambda0,
    camera and target; so the stated initial conditions hold as they do on ``paper``.

    Residuals: the camera position [mm] and orientation (rotation matrix entries x 100) against the
    paper scene's; a 7-DoF arm's redundancy is settled by a small pull towards the design's q0
    (:data:`POSTURE_WEIGHT`), then the pose alone is polished. Joint limits bound the fit."""
    ref = LaparoscopeRobot(paper)
    k_ref = ref.kinematics(ref.q0, np.zeros(ref.n_bend) if ref.n_bend else None)
    d = design.model_dump()
    for key in ("scope", "trocar", "camera", "target"):
        d[key] = paper.model_dump()[key]
    design = SceneConfig.model_validate(d)
    robot = LaparoscopeRobot(design)
    guess = robot.q0.copy()

    pose, pose_jac = camera_pose_fit(robot, k_ref.p_c, k_ref.R_c)
    lo, hi = robot.q_lower + 1e-9, robot.q_upper - 1e-9
    x0 = np.clip(guess, lo, hi)
    posture = POSTURE_WEIGHT * np.eye(robot.nq)
    sol = least_squares(lambda q: np.concatenate((pose(q), POSTURE_WEIGHT * (q - guess))), x0,
                        jac=lambda q: np.vstack((pose_jac(q), posture)), bounds=(lo, hi), xtol=1e-12, ftol=1e-12,
                        gtol=1e-12)
    sol = least_squares(pose, sol.x, jac=pose_jac, bounds=(lo, hi), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    d["robot"]["q0"] = tuple(float(x) for x in np.round(rad_to_deg(sol.x), 6))
    scene = SceneConfig.model_validate(d)
    return scene, {"cost": float(sol.cost), "nfev": int(sol.nfev), "success": bool(sol.success),
                   "camera_error_mm": float(np.linalg.norm(pose(sol.x)[:3]))}


def _fmt(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


def scene_toml(scene: SceneConfig, header: str) -> str:
    """The scene as a TOML document (units as the config: mm, deg), with a comment header."""
    d = scene.model_dump(mode="json")
    lines = [f"# {ln}" if ln else "#" for ln in header.strip().splitlines()]
    lines += ["", f"name = {_fmt(d.pop('name'))}"]
    for table, values in d.items():
        lines += ["", f"[{table}]"]
        for k, v in values.items():
            if v is None:
                continue
            if isinstance(v, dict):
                lines.append(f"{k} = {{ " + ", ".join(f"{a} = {_fmt(b)}" for a, b in v.items()) + " }")
            else:
                lines.append(f"{k} = {_fmt(v)}")
    return "\n".join(lines) + "\n"


def residual_lines(ic: dict) -> list[str]:
    out = []
    for c in ic["checks"]:
        unit = f" {c.unit}" if c.unit else ""
        out.append(
            f"{c.name}: stated {c.stated:g}{unit}, measured {c.measured:.4f}{unit}, "
            f"residual {c.residual:+.4f} (tolerance {c.tolerance:g}) {'ok' if c.ok else 'OUT OF TOLERANCE'}"
        )
    return out




# --------------------------------------------------------------------------------------------
# Design search: which base pose and scope length reproduce the paper's findings
# --------------------------------------------------------------------------------------------
STRAIGHT_DOWN = np.diag([1.0, -1.0, -1.0])  # sR_c: optical axis -z of {s}, u along +x, v along -y


def straight_down_branches(design: SceneConfig, camera_mm=(-110.9, 585.4, 144.25), seeds: int = 24, seed: int = 0) -> list[np.ndarray]:
    """Every distinct inverse-kinematics branch [rad] putting the camera straight down at camera_mm,
    with every joint origin above the table (z > 0)."""
    robot = LaparoscopeRobot(design)
    target = np.asarray(camera_mm) * 1e-3

    res, jac = camera_pose_fit(robot, target, STRAIGHT_DOWN)
    rng = np.random.default_rng(seed)
    guesses = [robot.q0] + [rng.uniform(-np.pi, np.pi, robot.nq) for _ in range(seeds)]
    found: list[np.ndarray] = []
    for g in guesses:
        sol = least_squares(res, g, jac=jac)
        if np.abs(res(sol.x)).max() > 1e-6:
            continue
        q = (sol.x + np.pi) % (2 * np.pi) - np.pi
        if robot.joint_positions(q)[1:, 2].min() <= 0.0 or any(np.allclose(q, f, atol=1e-3) for f in found):
            continue
        found.append(q)
    return found


def score_scene(scene: SceneConfig, cases=None, overrides: dict | None = None) -> list:
    """Run every bundled case (or ``cases``) on ``scene``, each scenario with ``overrides`` (a partial
    scenario mapping) merged in, and return the evaluated claims."""
    from rcmbench.api import run
    from rcmbench.cases import bundled_cases, deep_merge
    from rcmbench.report.claims import RunView, evaluate_claims

    views = {}
    for case in bundled_cases() if cases is None else cases:
        for name, sc in case.scenarios.items():
            d = deep_merge(sc.model_dump(), overrides or {})
            d["scene"] = scene.model_dump()
            r = run(d)
            views[(case.id, name)] = RunView(r.metrics, r.trace)
    return evaluate_claims(views)


def design_search(design: SceneConfig, xs, ys, L_rods, progress=None) -> list[dict]:
    """Grid over base (x, y) [mm] and L_rod [mm], every straight-down IK branch, scored by claims."""
    from rcmbench.cases import bundled_cases

    cases = bundled_cases()  # read and validated once for the whole grid
    rows = []
    for L in L_rods:
        for x in xs:
            for y in ys:
                d = design.model_dump()
                d["robot"]["base"] = {"xyz": (float(x), float(y), 0.0), "rpy": (0.0, 0.0, 0.0)}
                d["scope"]["L_rod"] = float(L)
                base_scene = SceneConfig.model_validate(d)
                for q in straight_down_branches(base_scene):
                    d["robot"]["q0"] = tuple(float(v) for v in rad_to_deg(q))
                    claims = score_scene(SceneConfig.model_validate(d), cases)
                    rows.append({"L_rod_mm": float(L), "base_x_mm": float(x), "base_y_mm": float(y),
                                 "q0_deg": [round(float(v), 2) for v in rad_to_deg(q)],
                                 "passed": sum(c.passed for c in claims), "failed": [c.id for c in claims if not c.passed]})
                    if progress:
                        progress(rows[-1])
    return sorted(rows, key=lambda r: -r["passed"])


# --------------------------------------------------------------------------------------------
# The flexible variant of a calibrated scene
# --------------------------------------------------------------------------------------------
FLEXIBLE_L_BEND = 50.0  # [mm]


def flexible_variant(scene: SceneConfig, L_bend: float = FLEXIBLE_L_BEND) -> SceneConfig:
    """The same robot pose with a flexible scope whose straight pose puts the camera where the rigid
    one was: the rigid shaft shortened by L_bend [mm], the bending section straight at q0, and the
    trocar kept at the same point in {s} (so lambda0 changes with the shorter shaft)."""
    if scene.scope.kind != "rigid":
        raise ValueError("flexible_variant takes a rigid scene")
    robot = LaparoscopeRobot(scene)
    k = robot.kinematics(robot.q0)
    lam0 = scene.trocar.lambda0
    p_tro = (k.p_b + lam0 * k.L_rod * k.z_b) * 1e3 if lam0 is not None else np.asarray(scene.trocar.position)
    d = scene.model_dump()
    d["name"] = f"{scene.name}_flexible"
    d["scope"].update(kind="flexible", L_rod=scene.scope.L_rod - L_bend, L_bend=L_bend)
    d["trocar"] = {"position": tuple(float(x) for x in p_tro), "lambda0": None}
    return SceneConfig.model_validate(d)
