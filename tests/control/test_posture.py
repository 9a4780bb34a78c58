"""The posture task (controller.posture_gain): served last, it moves only what the tasks leave free."""

import numpy as np
import pytest

import rcmbench
from rcmbench.config import load_scene, resolve_scene_path
from rcmbench.control.pseudoinverse import null_space_pseudoinverse, stacked_pseudoinverse
from rcmbench.registry import CONTROLLERS
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import RCM_VARIANTS

STATIC = {"kind": "static", "position": [-50.0, 525.0, 5.0]}


def scenario(arm: str, controller: str, posture: float, rcm=None, T: float = 10.0) -> dict:
    scene = load_scene(resolve_scene_path("paper" if arm == "ur5" else f"paper_{arm}", None)).model_dump()
    rcm = rcm or RCM_VARIANTS["RCM 2 (0)" if controller == "ik" else "RCM 2"]
    return {"name": f"{arm}/{controller}/{posture}", "scene": scene, "T": T, "trajectory": STATIC, "rcm": rcm,
            "controller": {"name": controller, "gains": {"K_s": 1.0, "K_rcm": 5.0}, "posture_gain": posture}}


@pytest.mark.parametrize("law", [stacked_pseudoinverse, null_space_pseudoinverse])
def test_the_pseudoinverse_laws_put_the_posture_in_the_null_space_of_both_tasks(law):
    rng = np.random.default_rng(4)
    for _ in range(20):
        J_t, J_rcm = rng.normal(size=(4, 7)), rng.normal(size=(2, 7))
        sdot, v = rng.normal(size=4), rng.normal(size=2)
        u0 = law(J_t, J_rcm, sdot, v, np.zeros(7))
        u1 = law(J_t, J_rcm, sdot, v, rng.normal(size=7))
        np.testing.assert_allclose(J_t @ u1, J_t @ u0, atol=1e-9)  # the task is served as before
        np.testing.assert_allclose(J_rcm @ u1, J_rcm @ u0, atol=1e-9)  # and the RCM
        assert np.linalg.norm(u1 - u0) > 1e-3  # the one free direction moved


def test_on_a_six_joint_arm_with_six_rows_the_posture_changes_nothing():
    a = rcmbench.run(scenario("ur5", "pi1", 0.0)).trace
    b = rcmbench.run(scenario("ur5", "pi1", 2.0)).trace
    q = [f"q{i}" for i in range(1, 7)]
    np.testing.assert_allclose(b[q].to_numpy(), a[q].to_numpy(), atol=1e-9)


@pytest.mark.parametrize("controller", sorted(k for k in CONTROLLERS if CONTROLLERS[k].serves_posture))
def test_on_the_panda_the_posture_centres_the_joints_and_keeps_the_tasks(controller):
    runs = {}
    for gain in (0.0, 0.5):
        sim = Simulation(rcmbench.validate_scenario(scenario("panda", controller, gain)))
        r = rcmbench.run(sim.scenario)
        assert r.termination.reason == "completed"
        assert r.metrics["final_abs_feature_error_u_px"] <= 1.0 and r.metrics["final_abs_feature_error_v_px"] <= 1.0
        if controller != "ik":  # the faster joint motion costs pivot accuracy (second order), held under 1 mm here
            assert r.metrics["peak_d_pivot_mm"] <= 1.0
        q = r.trace[[f"q{i}" for i in range(1, 8)]].to_numpy()
        runs[gain] = np.abs(q[-1] - sim.q_mid[:7]).sum()
    assert runs[0.5] < runs[0.0] - 0.01, runs  # closer to the middle of the joint ranges [rad]


def test_the_posture_is_refused_when_negative():
    d = scenario("panda", "qp1", -1.0)
    with pytest.raises(rcmbench.ConfigError, match="posture_gain"):
        rcmbench.validate_scenario(d)
