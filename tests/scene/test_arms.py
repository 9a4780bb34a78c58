"""Every bundled arm (and a user's URDF): joints and limits, Jacobians against finite differences,
its paper scene's initial conditions, and every model x controller pair servoing a static target."""

import numpy as np
import pinocchio as pin
import pytest

import rcmbench
from rcmbench.calibrate import initial_conditions, plausible
from rcmbench.config import (
    ConfigError,
    load_scene,
    resolve_scene_path,
    validate_scenario,
    validate_scene,
)
from rcmbench.registry import CONTROLLERS
from rcmbench.robot_files import BUNDLED_ARMS, arm_spec, urdf_path
from rcmbench.scene.robot import LaparoscopeRobot, arm_model
from rcmbench.spatial import pin_to_paper_twist_rows
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import central_difference, rel_err

ARMS = list(BUNDLED_ARMS)
TOL = 1e-5


def paper_scene(arm: str):
    return load_scene(resolve_scene_path("paper" if arm == "ur5" else f"paper_{arm}", None))


def random_q(robot: LaparoscopeRobot, n: int = 20, seed: int = 3) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.q_lower, -np.pi), np.minimum(robot.q_upper, np.pi)
    return [rng.uniform(lo, hi) for _ in range(n)]


@pytest.mark.parametrize("arm", ARMS)
def test_the_urdf_joints_and_limits_are_pinocchios(arm):
    spec = arm_spec(arm)
    model = arm_model(spec)
    assert [model.names[i] for i in range(1, model.njoints)] == [j.name for j in spec.joints]
    np.testing.assert_allclose(np.degrees(model.lowerPositionLimit), [j.lower_deg for j in spec.joints])
    np.testing.assert_allclose(np.degrees(model.upperPositionLimit), [j.upper_deg for j in spec.joints])
    assert model.nq == {"ur5": 6, "ur10": 6, "panda": 7, "xarm7": 7}[arm]
    assert urdf_path(arm).is_file() and "example-robot-data" in str(urdf_path(arm))


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("point", ["p_b", "p_e"])
def test_linear_jacobians_match_finite_differences(arm, point):
    robot = LaparoscopeRobot(paper_scene(arm))
    jac = {"p_b": "J_b", "p_e": "J_e"}[point]
    for q in random_q(robot):
        J = getattr(robot.kinematics(q), jac)
        assert J.shape == (3, robot.nq)
        assert rel_err(J, central_difference(lambda x: getattr(robot.kinematics(x), point), q)) <= TOL


@pytest.mark.parametrize("arm", ARMS)
def test_body_jacobian_matches_finite_differences(arm):
    robot = LaparoscopeRobot(paper_scene(arm))
    eps = 1e-6
    for q in random_q(robot):
        J = robot.kinematics(q).bJ_b
        cols = []
        for i in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[i] = eps
            a, b = robot.kinematics(q - dq), robot.kinematics(q + dq)
            nu = pin.log6(pin.SE3(a.R, a.p_b).inverse() * pin.SE3(b.R, b.p_b)).vector / (2 * eps)
            cols.append(pin_to_paper_twist_rows(nu[:, None])[:, 0])
        assert rel_err(J, np.column_stack(cols)) <= TOL


@pytest.mark.parametrize("arm", ARMS)
def test_each_arms_paper_scene_meets_the_stated_initial_conditions(arm):
    ic = initial_conditions(paper_scene(arm))
    assert all(c.ok for c in ic["checks"]), [(c.name, c.residual) for c in ic["checks"] if not c.ok]
    assert plausible(ic)
    ref = initial_conditions(paper_scene("ur5"))
    np.testing.assert_allclose(ic["camera_position_mm"], ref["camera_position_mm"], atol=1e-3)


def _pairs():
    for label, rcm in RCM_VARIANTS.items():
        for name in CONTROLLERS:
            yield label, rcm, name


STATIC = {"kind": "static", "position": [-50.0, 525.0, 5.0]}
STATIC_2DOF = {"kind": "static", "position": [-150.0, 625.0, 5.0]}


@pytest.mark.parametrize("arm", ARMS)
def test_every_valid_pair_servos_a_static_target_on_every_arm(arm):
    """On the arm's own best set-up (the UR5's paper scene; best_NAME for the others: the UR5's set-up is not
    theirs, and on it the xArm 7's PI 1 leaves 2.8 px), a target held still: every valid pair converges within 10 s
    (1 px, 1 px, 1 mm, 0.5 deg), and the closed-loop models hold the pivot. RCM 2 with N_rcm = 3 holds
    the insertion, and so does RCM 3 with constant lambda: they servo the 2-DoF features (as in the
    paper's Case 5): the 4-DoF task's s3 needs the scope to slide, and no controller converges it there."""
    scene = (paper_scene(arm) if arm == "ur5" else load_scene(resolve_scene_path(f"best_{arm}", None))).model_dump()
    ran = 0
    for label, rcm, name in _pairs():
        fixed_insertion = (rcm["model"] == "rcm2" and rcm["n_rcm"] == 3) or rcm.get("const_lambda", False)
        d = {"name": f"{arm}:{label}:{name}", "scene": scene, "T": 10.0, "trajectory": STATIC_2DOF if fixed_insertion else STATIC,
             "features": {"set": "2dof" if fixed_insertion else "4dof"}, "rcm": rcm,
             "controller": {"name": name, "gains": {"K_s": 1.0, "K_rcm": 5.0}},
             # no lateral bound: the open-loop s-plane's drift (C1.2's subject, measured there) passes 10 mm on
             # the xArm 7 at 2.9 s; the convergence is what this test checks
             "termination": {"max_pivot": "none"}}
        try:
            sc = validate_scenario(d)
        except ConfigError:
            continue
        r = rcmbench.run(sc)
        ran += 1
        assert r.termination.reason == "completed", (label, name, r.termination)
        m = r.metrics
        for key, tol in (("u_px", 1.0), ("v_px", 1.0), ("s3_mm", 1.0), ("alpha_deg", 0.5)):
            if f"final_abs_feature_error_{key}" in m:
                assert m[f"final_abs_feature_error_{key}"] <= tol, (label, name, key, m[f"final_abs_feature_error_{key}"])
        if rcm.get("closed_loop") and (rcm["model"] == "rcm2" or rcm["n_rcm"] == 3):
            assert m["peak_d_pivot_mm"] <= 1.0, (label, name, m["peak_d_pivot_mm"])
        assert list(r.trace.columns[2 : 2 + sc.scene.robot.n_joints]) == [f"q{i}" for i in range(1, len(sc.scene.robot.q0) + 1)]
    assert ran >= 40


def test_a_user_urdf_with_its_flange_and_locked_joints_runs(tmp_path):
    """The Panda through ``model = "urdf"``: the same arm as the bundled one."""
    d = paper_scene("panda").model_dump()
    d["robot"].update(model="urdf", urdf=str(urdf_path("panda")), flange="panda_link8",
                      locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    user, bundled = LaparoscopeRobot(validate_scene(d)), LaparoscopeRobot(paper_scene("panda"))
    ka, kb = user.kinematics(user.q0), bundled.kinematics(bundled.q0)
    np.testing.assert_allclose(ka.p_e, kb.p_e, atol=1e-12)
    np.testing.assert_allclose(ka.bJ_b, kb.bJ_b, atol=1e-12)


@pytest.mark.parametrize("change, word", [
    ({"model": "kuka"}, "unknown arm 'kuka'"),
    ({"model": "urdf"}, "needs urdf"),
    ({"flange": "no_such_frame"}, "flange 'no_such_frame'"),
    ({"locked_joints": ["elbow"]}, "locked joint(s) ['elbow']"),
    ({"q0": [0.0] * 6}, "q0 needs 7 values"),
])
def test_bad_arms_are_refused_naming_the_field(change, word):
    d = paper_scene("panda").model_dump()
    d["robot"].update(change)
    with pytest.raises(ConfigError) as e:
        validate_scene(d)
    assert any(f.startswith("robot") and word in m for f, m in e.value.problems), e.value.problems


def test_a_urdf_that_is_not_one_is_refused(tmp_path):
    f = tmp_path / "arm.urdf"
    f.write_text("<notarobot/>")
    d = paper_scene("ur5").model_dump()
    d["robot"].update(model="urdf", urdf=str(f), flange="tool0")
    with pytest.raises(ConfigError, match="not a URDF"):
        validate_scene(d)


@pytest.mark.parametrize("arm", [a for a in ARMS if a != "ur5"])
def test_calibrate_robot_reproduces_the_committed_scene(arm):
    from rcmbench.calibrate import calibrate_arm

    scene, info = calibrate_arm(paper_scene("ur5"), load_scene(resolve_scene_path(f"paper_design_{arm}", None)))
    committed = paper_scene(arm)
    assert info["camera_error_mm"] < 1e-6
    np.testing.assert_allclose(scene.robot.q0, committed.robot.q0, atol=1e-4)
    assert scene.robot.base == committed.robot.base and scene.scope == committed.scope
    assert scene.trocar == committed.trocar and scene.camera == committed.camera and scene.target == committed.target


@pytest.mark.parametrize("arm", ["ur10", "panda", "xarm7"])
def test_each_arms_adopted_best_set_up_meets_the_stated_initial_conditions(arm):
    """data/robustness/best_setups.toml names each arm's own best set-up (scenes/best_NAME.toml, calibrated):
    the stated initial features and lambda0 hold on it, the pose is plausible, and its settings validate."""
    from rcmbench.cases import best_cases, best_setups, bundled_cases

    best = best_setups()[arm]
    scene = load_scene(resolve_scene_path(best["scene"], None))
    assert scene.robot.model == arm
    ic = initial_conditions(scene)
    assert all(c.ok for c in ic["checks"]) and plausible(ic), [(c.name, c.residual) for c in ic["checks"]]
    (case,) = best_cases([c for c in bundled_cases() if c.id == "case1"], arm)
    sc = next(iter(case.scenarios.values()))
    gains = best["overrides"]["controller"]["gains"]
    assert sc.controller.gains.K_s == gains["K_s"] and sc.scene.robot.model == arm
