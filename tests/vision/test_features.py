import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcmbench.config import CameraConfig
from rcmbench.registry import FEATURE_SETS
from rcmbench.vision.camera import PinholeCamera
from rcmbench.vision.features import Features4Dof, unwrap_half_turn
from tests.conftest import central_difference, make_sim, random_configurations, rel_err

CAM = PinholeCamera(CameraConfig(view_angle=96.3))
W, H, ZSTAR = 0.04, 0.02, 0.1


def rectangle_in_camera(depth: float, theta_deg: float, offset=(0.0, 0.0)) -> np.ndarray:
    """A W x H rectangle parallel to the image plane, long side at theta in the image."""
    c, s = np.cos(np.radians(theta_deg)), np.sin(np.radians(theta_deg))
    local = np.array([[W / 2, -H / 2], [W / 2, H / 2], [-W / 2, H / 2], [-W / 2, -H / 2]])
    xy = local @ np.array([[c, s], [-s, c]]) + offset
    return np.column_stack((xy, np.full(4, depth)))


@given(theta=st.floats(-89.0, 89.0), depth=st.floats(0.05, 0.3))
@settings(max_examples=50, deadline=None)
def test_parallel_centred_target_gives_centre_depth_and_angle(theta, depth):
    f = Features4Dof(CAM, W * H, ZSTAR)
    Xc = rectangle_in_camera(depth, theta)
    s, _ = f.evaluate(Xc, CAM.project(Xc))
    np.testing.assert_allclose(s, [128.0, 128.0, depth * 1e3, theta], atol=1e-9)


def test_desired_pose_gives_desired_features():
    f = Features4Dof(CAM, W * H, ZSTAR)
    Xc = rectangle_in_camera(ZSTAR, 70.0)
    s, _ = f.evaluate(Xc, CAM.project(Xc))
    np.testing.assert_allclose(s, [128.0, 128.0, 100.0, 70.0], atol=1e-9)


def test_camera_looking_down_sees_minus_yaw(sim):
    """Camera optical axis -z of {s}, u along +x, v along -y: a yaw of -64.98 deg reads 64.98 deg."""
    R = np.diag([1.0, -1.0, -1.0])
    V = sim.target.corners + np.array([0.0, 0.5, 0.0])
    Xc = CAM.to_camera(V, np.array([0.0, 0.5, ZSTAR]), R)
    s, _ = sim.features.evaluate(Xc, CAM.project(Xc))
    np.testing.assert_allclose(s, [128.0, 128.0, 100.0, 64.98], atol=1e-9)


def test_default_scene_initial_features_are_near_the_papers(sim):
    s = sim.features.evaluate(*_view(sim, sim.robot.q0))[0]
    assert np.all(np.abs(s - [178.09, 177.69, 139.25, 64.98]) <= [0.1, 0.1, 0.01, 0.01])


def _view(sim, q):
    k = sim.robot.kinematics(q)
    Xc = sim.camera.to_camera(sim.target.vertices(0.0), k.p_c, k.R)
    return Xc, sim.camera.project(Xc)


@pytest.mark.parametrize("feature_set", sorted(FEATURE_SETS))
@pytest.mark.parametrize("depth", ["true"])
def test_J_t_matches_finite_differences(feature_set, depth):
    sim = make_sim(features=feature_set)
    for q in random_configurations(sim, n=20):
        Xc, uv = _view(sim, q)
        s0, J_s = sim.features.evaluate(Xc, uv)
        J_t = J_s @ sim.robot.kinematics(q).cJ_c

        def s_of(x):
            return sim.features.evaluate(*_view(sim, x), s0)[0]

        assert rel_err(J_t, central_difference(s_of, q)) <= 1e-5


@pytest.mark.parametrize("feature_set", sorted(FEATURE_SETS))
def test_small_camera_motion_changes_s_as_J_t_predicts(feature_set):
    sim = make_sim(features=feature_set)
    q = sim.robot.q0
    s0, J_s = sim.features.evaluate(*_view(sim, q))
    J_t = J_s @ sim.robot.kinematics(q).cJ_c
    dq = np.array([1e-4, -2e-4, 1.5e-4, 1e-4, -1e-4, 2e-4])
    s1, _ = sim.features.evaluate(*_view(sim, q + dq), s0)
    pred = J_t @ dq
    assert np.linalg.norm(s1 - s0 - pred) <= 1e-3 * np.linalg.norm(pred)


@pytest.mark.parametrize("depth", ["s3", "desired"])
def test_estimated_depth_options_change_only_the_translation_part(depth):
    sim_true = make_sim()
    sim_est = make_sim(features={"set": "4dof", "depth": depth})
    q = sim_true.robot.q0 + np.array([0.1, -0.05, 0.08, 0.1, 0.05, -0.1])  # target tilted in the image
    Xc, uv = _view(sim_true, q)
    s_a, Ja = sim_true.features.evaluate(Xc, uv)
    s_b, Jb = sim_est.features.evaluate(Xc, uv)
    np.testing.assert_array_equal(s_a, s_b)
    np.testing.assert_allclose(Ja[:, :3], Jb[:, :3], atol=1e-12)  # rotation columns need no depth
    assert not np.allclose(Ja[:, 3:], Jb[:, 3:])


def test_s3_depth_estimate_is_exact_for_a_parallel_target(sim):
    """s3 = Z* sqrt(a*/a) is the depth when the target is parallel to the image plane."""
    sim_est = make_sim(features={"set": "4dof", "depth": "s3"})
    Xc, uv = _view(sim, sim.robot.q0)
    J_est, J_true = sim_est.features.evaluate(Xc, uv)[1], sim.features.evaluate(Xc, uv)[1]
    assert rel_err(J_est, J_true) <= 1e-9


def test_alpha_is_unwrapped_over_time():
    assert unwrap_half_turn(-89.0, 88.0) == 91.0
    assert unwrap_half_turn(89.0, -88.0) == -91.0
    assert unwrap_half_turn(10.0, 190.0) == 190.0
    assert unwrap_half_turn(10.0, float("nan")) == 10.0
    f = Features4Dof(CAM, W * H, ZSTAR)
    prev = None
    for theta in np.arange(80.0, 100.0, 1.0):  # through the atan2 branch at 90 deg
        Xc = rectangle_in_camera(0.1, theta)
        s, _ = f.evaluate(Xc, CAM.project(Xc), prev)
        assert np.isclose(s[3], theta)
        prev = s


def test_visibility():
    Xc = rectangle_in_camera(0.1, 0.0)
    assert CAM.visible(Xc, CAM.project(Xc))
    far = rectangle_in_camera(0.1, 0.0, offset=(0.2, 0.0))
    assert not CAM.visible(far, CAM.project(far))
    behind = rectangle_in_camera(-0.1, 0.0)
    assert not CAM.visible(behind, CAM.project(behind))


def test_intrinsics_from_view_angle():
    assert np.isclose(CAM.fx, 128.0 / np.tan(np.radians(96.3) / 2))
    assert CAM.cx == CAM.cy == 128.0


@pytest.mark.parametrize("feature_set", sorted(FEATURE_SETS))
@pytest.mark.parametrize("controller", ["qp1", "pi1"])
def test_every_feature_set_converges_on_a_static_target(feature_set, controller):
    """Its desired values (the set's defaults) are reached within its static band by a bundled QP and PI."""
    import rcmbench
    from tests.conftest import STATIC_2DOF, STATIC_4DOF, scenario_dict

    target = STATIC_2DOF if len(FEATURE_SETS[feature_set].names) <= 2 else STATIC_4DOF
    r = rcmbench.run(scenario_dict(features=feature_set, controller=controller, trajectory=target, T=10.0))
    assert r.termination.reason == "completed" and r.metrics["features_converged"], r.metrics
