import numpy as np
import pytest

from rcmbench.config import FigureEightTrajectory, HelixTrajectory, LineTrajectory, TargetConfig, WaypointTrajectory
from rcmbench.scene.target import PYTHON_PATH, Target, make_trajectory


def test_line_is_the_papers_equation():
    tr = make_trajectory(LineTrajectory(kind="line", start=(-50, 525, 5), end=(50, 525, 5)), T=10.0)
    np.testing.assert_allclose(tr.position(0.0), [-0.05, 0.525, 0.005])
    np.testing.assert_allclose(tr.position(2.5), [-0.025, 0.525, 0.005])
    np.testing.assert_allclose(tr.position(10.0), [0.05, 0.525, 0.005])


def test_helix_is_the_papers_equation():
    tr = make_trajectory(HelixTrajectory(kind="helix", center=(-150, 525, 5), radius=100, rise=250), T=60.0)
    for t in (0.0, 13.0, 44.2, 60.0):
        a = 2 * np.pi * t / 60.0
        expected = np.array([-150 + 100 * np.cos(a), 525 + 100 * np.sin(a), 5 + 250 * t / 60.0]) * 1e-3
        np.testing.assert_allclose(tr.position(t), expected, atol=1e-15)


@pytest.mark.parametrize("interp", ["linear", "pchip", "cubic"])
def test_waypoints_pass_through_their_points(interp):
    P = [(0, 0, 0), (10, 0, 5), (10, 20, 5)]
    tr = make_trajectory(WaypointTrajectory(kind="waypoints", times=(0, 1, 3), positions=P, interpolation=interp), T=3)
    for t, p in zip((0, 1, 3), P):
        np.testing.assert_allclose(tr.position(t), np.array(p) * 1e-3, atol=1e-15)
    np.testing.assert_allclose(tr.position(5.0), np.array(P[-1]) * 1e-3, atol=1e-15)


def test_rectangle_vertices():
    tr = make_trajectory(LineTrajectory(kind="line", start=(0, 0, 0), end=(0, 0, 0)), T=1)
    tgt = Target(TargetConfig(width=40, height=20, yaw=30), tr)
    V = tgt.vertices(0.0)
    np.testing.assert_allclose(V.mean(axis=0), 0, atol=1e-15)
    sides = np.linalg.norm(np.diff(np.vstack((V, V[:1])), axis=0), axis=1)
    np.testing.assert_allclose(sides, [0.02, 0.04, 0.02, 0.04])
    long_side = V[1] - V[2]
    assert np.isclose(np.degrees(np.arctan2(long_side[1], long_side[0])), 30.0)


def test_the_compiled_paths_are_numpys_expressions_bit_for_bit():
    """Line, helix and figure eight evaluate in one kernel with numpy's own sin/cos: the same bits
    as the numpy expressions of their docstrings, for any t (clamped or not)."""
    line = make_trajectory(LineTrajectory(kind="line", start=(1, 2, 3), end=(40, -7, 100.3)), T=7.3)
    helix = make_trajectory(HelixTrajectory(kind="helix", center=(1, 2, 3), radius=33.3, rise=12.7, turns=2.0,
                                            phase=17.0), T=60.0)
    eight = make_trajectory(FigureEightTrajectory(kind="figure8", center=(1, 2, 3), a=30.0, b=20.0, turns=1.5),
                            T=20.0)
    for t in np.concatenate((np.linspace(-1.0, 80.0, 997), np.random.default_rng(3).uniform(-5, 80, 1000))):
        t = float(t)
        p = line.p1 + (line.pK - line.p1) * (min(max(t, 0.0), line.T) / line.T)
        assert np.array_equal(line.position(t), p)
        a = helix.w * t + helix.phi
        p = helix.c + np.array([helix.r * np.cos(a), helix.r * np.sin(a), helix.rise * t / helix.T])
        assert np.array_equal(helix.position(t), p)
        p = eight.c + np.array([eight.a * np.sin(eight.w * t), 0.5 * eight.b * np.sin(2.0 * eight.w * t), 0.0])
        assert np.array_equal(eight.position(t), p)


def test_only_waypoint_paths_are_evaluated_in_python():
    tr = make_trajectory(WaypointTrajectory(kind="waypoints", times=(0, 1), positions=[(0, 0, 0), (1, 1, 1)]), T=1)
    assert tr.code == PYTHON_PATH
    line = make_trajectory(LineTrajectory(kind="line", start=(0, 0, 0), end=(1, 1, 1)), T=1)
    assert line.code != PYTHON_PATH and line.params.size == 7
