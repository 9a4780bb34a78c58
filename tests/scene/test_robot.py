import numpy as np
import pinocchio as pin
import pytest

from rcmbench.robot_files import urdf_path
from rcmbench.spatial import pin_to_paper_twist_rows
from tests.conftest import central_difference, rel_err

TOL = 1e-5


def test_urdf_comes_from_the_example_robot_data_wheel():
    p = urdf_path("ur5")
    assert p.exists() and p.name == "ur5_robot.urdf"
    assert "example-robot-data" in str(p)


def _random_q(n=20, seed=3):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-np.pi, np.pi, 6) for _ in range(n)]


@pytest.mark.parametrize("point", ["p_b", "p_e"])
def test_linear_jacobians_match_finite_differences(sim, point):
    robot = sim.robot
    jac = {"p_b": "J_b", "p_e": "J_e"}[point]
    for q in _random_q():
        J = getattr(robot.kinematics(q), jac)
        J_fd = central_difference(lambda x: getattr(robot.kinematics(x), point), q)
        assert rel_err(J, J_fd) <= TOL


@pytest.mark.parametrize("which", ["bJ_b", "cJ_c"])
def test_body_jacobians_match_finite_differences(sim, which):
    """Body twist [omega; v] from log(M(q - eps)^-1 M(q + eps)) / (2 eps)."""
    robot = sim.robot

    def pose(q):
        k = robot.kinematics(q)
        p = k.p_b if which == "bJ_b" else k.p_e
        return pin.SE3(k.R, p)

    eps = 1e-6
    for q in _random_q():
        J = getattr(robot.kinematics(q), which)
        cols = []
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = eps
            nu = pin.log6(pose(q - dq).inverse() * pose(q + dq)).vector / (2 * eps)
            cols.append(pin_to_paper_twist_rows(nu[:, None])[:, 0])
        assert rel_err(J, np.column_stack(cols)) <= TOL


def test_shaft_geometry(sim):
    k = sim.robot.kinematics(sim.robot.q0)
    assert np.isclose(np.linalg.norm(k.p_e - k.p_b), sim.robot.L_rod)
    np.testing.assert_allclose(k.R.T @ k.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose((k.p_e - k.p_b) / sim.robot.L_rod, k.z_b, atol=1e-12)


def test_default_scene_camera_pose(sim):
    """The default q0 puts the camera straight down at the pose SPEC section 7 reports."""
    k = sim.robot.kinematics(sim.robot.q0)
    np.testing.assert_allclose(k.p_c * 1e3, [-110.9, 585.4, 144.25], atol=1e-3)
    np.testing.assert_allclose(k.R, np.diag([1.0, -1.0, -1.0]), atol=1e-6)


def test_base_pose_moves_the_whole_arm():
    from rcmbench.config import validate_scene
    from rcmbench.scene.robot import LaparoscopeRobot
    from tests.conftest import default_scene_dict

    d = default_scene_dict()
    a = LaparoscopeRobot(validate_scene(d))
    d["robot"]["base"] = {"xyz": [100.0, -20.0, 30.0], "rpy": [0.0, 0.0, 90.0]}
    b = LaparoscopeRobot(validate_scene(d))
    ka, kb = a.kinematics(a.q0), b.kinematics(b.q0)
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(kb.p_e, Rz @ ka.p_e + [0.1, -0.02, 0.03], atol=1e-12)
    np.testing.assert_allclose(kb.R, Rz @ ka.R, atol=1e-12)
