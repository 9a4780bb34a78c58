"""The committed paper scene meets the paper's stated initial conditions, and the command reproduces it."""

import numpy as np
import pytest

from rcmbench.calibrate import calibrate, camera_pose_error, initial_conditions, plausible
from rcmbench.config import load_scene, resolve_scene_path
from rcmbench.robot_files import BUNDLED_ARMS
from rcmbench.scene.robot import LaparoscopeRobot
from tests.conftest import central_difference, rel_err


def test_committed_scene_meets_every_stated_initial_condition():
    ic = initial_conditions(load_scene(resolve_scene_path("paper", None)))
    names = [c.name for c in ic["checks"]]
    assert names == ["Case 1 u_c", "Case 1 v_c", "Case 1 s3", "Case 1 alpha", "Case 5 u_c", "Case 5 v_c", "lambda0"]
    for c in ic["checks"]:
        assert c.ok, (c.name, c.measured, c.stated)
    assert plausible(ic)
    assert 0.0 < ic["L_in0_mm"] < ic["L_rod_mm"]


def test_calibrate_reproduces_the_committed_scene():
    design = load_scene(resolve_scene_path("paper_design", None))
    committed = load_scene(resolve_scene_path("paper", None))
    scene, info = calibrate(design)
    assert info["success"]
    np.testing.assert_allclose(scene.robot.q0, committed.robot.q0, atol=1e-4)
    assert abs(scene.camera.view_angle - committed.camera.view_angle) < 1e-4
    assert abs(scene.target.yaw - committed.target.yaw) < 1e-4
    for field in ("base", "model"):
        assert getattr(scene.robot, field) == getattr(committed.robot, field)
    assert scene.scope == committed.scope and scene.trocar == committed.trocar


def test_calibration_fixes_a_perturbed_guess():
    design = load_scene(resolve_scene_path("paper_design", None)).model_dump()
    design["robot"]["q0"] = [q + 1.0 for q in design["robot"]["q0"]]
    design["camera"]["view_angle"] = 90.0
    from rcmbench.config import SceneConfig

    scene, _ = calibrate(SceneConfig.model_validate(design))
    assert all(c.ok for c in initial_conditions(scene)["checks"])


@pytest.mark.parametrize("arm", sorted(BUNDLED_ARMS))
def test_the_camera_pose_errors_jacobian_matches_finite_differences(arm):
    """The analytic Jacobian the IK branch search and the arm calibration hand to the optimiser."""
    scene = load_scene(resolve_scene_path("paper" if arm == "ur5" else f"paper_{arm}", None))
    robot = LaparoscopeRobot(scene)
    rng = np.random.default_rng(3)
    R_ref = np.diag([1.0, -1.0, -1.0])
    for _ in range(20):
        q = robot.q0 + rng.uniform(-0.5, 0.5, robot.nq)
        _, J = camera_pose_error(robot, q, np.array([0.1, 0.5, 0.2]), R_ref)
        fd = central_difference(lambda x: camera_pose_error(robot, x, np.array([0.1, 0.5, 0.2]), R_ref)[0], q)
        assert rel_err(J, fd) <= 1e-6


def test_calibrate_without_out_prints_the_fitted_q0_and_the_residuals():
    from typer.testing import CliRunner

    from rcmbench.cli import app
    from rcmbench.config import load_scene, resolve_scene_path

    res = CliRunner().invoke(app, ["calibrate"])
    assert res.exit_code == 0, res.output
    import re

    text = " ".join(res.output.split())  # the line may wrap at the terminal's width
    q0 = [float(v) for v in re.search(r"fitted q0 \[deg\]: \[([^\]]*)\]", text).group(1).split(",")]
    committed = load_scene(resolve_scene_path("paper", None)).robot.q0
    assert len(q0) == len(committed) and max(abs(a - b) for a, b in zip(q0, committed)) < 1e-3
    assert "Case 1 u_c: stated" in res.output and "residual" in res.output
