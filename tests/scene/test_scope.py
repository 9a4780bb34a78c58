"""The flexible scope: bending kinematics, locked bending = rigid, controllers on a static target."""

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

import rcmbench
from rcmbench.calibrate import flexible_variant, initial_conditions
from rcmbench.config import load_scene, resolve_scene_path, validate_scene
from rcmbench.registry import CONTROLLERS
from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.scene.scope import BendingSection
from rcmbench.variants import PAPER_PAIRS, RCM_VARIANTS
from tests.conftest import LINE, STATIC_2DOF, STATIC_4DOF, rel_err

PAPER = load_scene(resolve_scene_path("paper", None))
FLEX = load_scene(resolve_scene_path("paper_flexible", None))


def camera_pose(robot, x):
    k = robot.kinematics(x[:6], x[6:])
    return pin.SE3(k.R_c, k.p_c)


def test_bending_section_is_straight_at_zero():
    R, p = BendingSection(0.05).pose(np.zeros(2))
    np.testing.assert_allclose(R, np.eye(3))
    np.testing.assert_allclose(p, [0.0, 0.0, 0.05])


@pytest.mark.parametrize("start", ["straight", "random"])
def test_camera_jacobian_with_bending_matches_finite_differences(start):
    robot = LaparoscopeRobot(FLEX)
    rng = np.random.default_rng(4)
    eps = 1e-6
    for i in range(20):
        bend = np.zeros(2) if start == "straight" else rng.uniform(-1.2, 1.2, 2)
        x = np.concatenate((robot.q0 + rng.uniform(-0.3, 0.3, 6), bend))
        J = robot.kinematics(x[:6], x[6:]).cJ_c
        assert J.shape == (6, 8)
        cols = []
        for j in range(8):
            d = np.zeros(8)
            d[j] = eps
            nu = pin.log6(camera_pose(robot, x - d).inverse() * camera_pose(robot, x + d)).vector / (2 * eps)
            cols.append(np.r_[nu[3:], nu[:3]])
        assert rel_err(J, np.column_stack(cols)) <= 1e-5


def test_committed_flexible_scene_is_the_variant_of_the_paper_scene():
    again = flexible_variant(PAPER)
    assert again.scope == FLEX.scope and again.robot == FLEX.robot and again.camera == FLEX.camera
    np.testing.assert_allclose(again.trocar.position, FLEX.trocar.position, atol=1e-6)
    # straight at q0, the camera is where the rigid scope has it: the stated initial conditions hold
    for c in initial_conditions(FLEX)["checks"][:6]:
        assert c.ok, c


LOCKABLE = ["RCM 1 (s-plane)", "RCM 1 (rcm-plane)", "RCM 2 (0)", "RCM 2", "RCM 2 (N_rcm=3)"]


@pytest.mark.parametrize("label", LOCKABLE)
@pytest.mark.parametrize("controller", ["pi1", "pi2", "qp1", "qp2", "qp3"])
def test_locked_bending_reproduces_the_rigid_traces(label, controller):
    rigid = {"name": "r", "scene": PAPER.model_dump(), "T": 4.0, "trajectory": LINE, "rcm": RCM_VARIANTS[label],
             "controller": {"name": controller, "gains": {"K_s": 2.0}}, "limits": {"joint_velocity": 30.0}}
    flex_scene = FLEX.model_dump()
    flex_scene["scope"]["bending_locked"] = True
    flex = {**rigid, "scene": flex_scene}
    ra = rcmbench.run(rigid)
    a, b = ra.trace, rcmbench.run(flex).trace
    assert (b["q7"].abs().max(), b["q8"].abs().max()) == (0.0, 0.0)
    # the two orders of operations differ by round-off, which a pseudoinverse amplifies by the stack's condition
    # number: 1e-16 x cond x 1e3 steps' accumulation, floored at 1e-9 (a run near a singularity, as PI 2 with
    # N_rcm = 3 meets on the paper scene's line, reaches cond 5.8e6 before it levers the shaft out)
    tol = max(1e-9, 1e-13 * ra.metrics["max_condition_number"])
    # lam is a fraction of a different L_rod and pe_* a different shaft end: both differ by definition
    cols = [c for c in a.columns if c not in ("solve_us", "lam", "dlam") and not c.startswith("pe_")]
    x, y = a[cols].to_numpy(dtype=float), b[cols].to_numpy(dtype=float)
    scale = np.maximum(1.0, np.abs(np.nan_to_num(x)).max(axis=0))
    assert np.nanmax(np.abs(x - y) / scale) <= tol


FLEX_PAIRS = [(lbl, c, f) for lbl, c, f in PAPER_PAIRS if c != "ik"]


@pytest.mark.parametrize("label, controller, features", FLEX_PAIRS, ids=lambda x: str(x))
def test_every_controller_and_model_converges_on_a_static_target_with_a_flexible_scope(label, controller, features):
    sc = {"name": "f", "scene": FLEX.model_dump(), "T": 10.0, "trajectory": STATIC_4DOF if features == "4dof" else STATIC_2DOF,
          "features": {"set": features}, "rcm": RCM_VARIANTS[label], "controller": {"name": controller}}
    r = rcmbench.run(sc)
    assert r.termination.reason == "completed"
    m = r.metrics
    for key, tol in (("u_px", 1.0), ("v_px", 1.0), ("s3_mm", 1.0), ("alpha_deg", 0.5)):
        if f"final_abs_feature_error_{key}" in m:
            assert m[f"final_abs_feature_error_{key}"] <= tol, (key, m[f"final_abs_feature_error_{key}"])
    bend = np.degrees(r.trace[["q7", "q8"]].abs().to_numpy())
    assert bend.max() > 0.1  # the bending section takes part
    if controller != "pi1" and controller != "pi2":
        assert bend.max() <= 90.0 + 1e-6  # the QP honours the bending limit


def test_ik_with_a_flexible_scope_is_refused():
    with pytest.raises(rcmbench.ConfigError, match="assumes a rigid scope"):
        rcmbench.validate_scenario({"name": "x", "scene": FLEX.model_dump(), "T": 1.0, "trajectory": LINE,
                                    "rcm": {"model": "rcm2"}, "controller": {"name": "ik"}})
    assert CONTROLLERS.bundled - {"ik"} == {"pi1", "pi2", "qp1", "qp2", "qp3"}


def test_flexible_trace_carries_the_bending_angles_and_the_camera_frame():
    sc = {"name": "f", "scene": FLEX.model_dump(), "T": 2.0, "trajectory": STATIC_4DOF, "rcm": RCM_VARIANTS["RCM 2"],
          "controller": {"name": "qp1"}}
    tr = rcmbench.run(sc).trace
    assert {"q7", "q8", "dq7", "dq8"} <= set(tr.columns)
    last = tr.iloc[-1]
    R_c = last[[f"Rc_{i}{j}" for i in range(1, 4) for j in range(1, 4)]].to_numpy(dtype=float).reshape(3, 3)
    pc, pe = last[["pc_x", "pc_y", "pc_z"]].to_numpy(dtype=float), last[["pe_x", "pe_y", "pe_z"]].to_numpy(dtype=float)
    assert 40.0 < np.linalg.norm(pc - pe) <= 50.0 + 1e-9  # the chord of the 50 mm section
    np.testing.assert_allclose(R_c.T @ R_c, np.eye(3), atol=1e-9)
    assert isinstance(tr, pd.DataFrame) and validate_scene(FLEX.model_dump()).scope.kind == "flexible"
