"""Each perturbation model does what its docstring says, with the stated statistics."""

import numpy as np
import pandas as pd
import pytest

import rcmbench
from rcmbench.config import PerturbationConfig, validate_scenario
from rcmbench.sim.simulator import Simulation, trocar_error
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import scenario_dict


def sim_with(**pert) -> Simulation:
    return Simulation(validate_scenario(scenario_dict(rcm=RCM_VARIANTS["RCM 2"], perturbation=pert, seed=11)))


def test_image_noise_is_zero_mean_gaussian_with_the_stated_std():
    sigma = 1.5
    sim = sim_with(image_noise_px=sigma)
    u = sim.u0
    k = sim.robot.kinematics(u[:6])
    true_uv = sim.camera.project(sim.camera.to_camera(sim.target.vertices(0.0), k.p_c, k.R))
    d = np.array([sim.control_step(u, 0.0, None).uv - true_uv for _ in range(2000)]).ravel()
    assert abs(d.mean()) < 0.05 * sigma
    assert abs(d.std() - sigma) < 0.03 * sigma
    # Gaussian: about 68.3 % within one sigma, 95.4 % within two
    assert abs(np.mean(np.abs(d) < sigma) - 0.683) < 0.02
    assert abs(np.mean(np.abs(d) < 2 * sigma) - 0.954) < 0.01


def test_noise_stream_restarts_with_each_run():
    sim = sim_with(image_noise_px=1.0)
    a, b = sim.run()[0].frame(), sim.run()[0].frame()
    pd.testing.assert_frame_equal(a.drop(columns="solve_us"), b.drop(columns="solve_us"), check_exact=True)


def test_trocar_error_has_the_stated_size_and_a_uniform_direction():
    pert = PerturbationConfig(trocar_error_mm=2.0)
    rng = np.random.default_rng(0)
    d = np.array([trocar_error(pert, rng) for _ in range(4000)]) * 1e3  # [mm]
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 2.0, rtol=1e-12)
    assert np.all(np.abs(d.mean(axis=0)) < 0.1)
    np.testing.assert_allclose(d.var(axis=0), 4.0 / 3.0, rtol=0.1)


def test_trocar_registration_error_is_felt_by_the_patient_not_by_the_model():
    r = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS["RCM 2"], perturbation={"trocar_offset_mm": [3.0, 0.0, 0.0]}))
    tr = r.trace
    np.testing.assert_allclose(tr[["ptro_x", "ptro_y", "ptro_z"]].iloc[0], tr[["ptro_x", "ptro_y", "ptro_z"]].iloc[-1])
    assert tr["d_pivot"].iloc[0] < 1e-9  # the true pivot starts on the shaft
    assert 2.5 < r.metrics["final_d_pivot_mm"] < 3.5  # the controller holds the believed point instead


def test_depth_bias_scales_only_the_translation_columns():
    nominal, biased = sim_with(), sim_with(depth_bias=1.25)
    k = nominal.robot.kinematics(nominal.u0[:6])
    Xc = nominal.camera.to_camera(nominal.target.vertices(0.0), k.p_c, k.R)
    uv = nominal.camera.project(Xc)
    (s0, J0), (s1, J1) = nominal.features.evaluate(Xc, uv), biased.features.evaluate(Xc, uv)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_allclose(J1[:, :3], J0[:, :3], rtol=1e-12, atol=1e-12)  # rotation [omega]
    # translation columns of the interaction matrix are all proportional to 1/Z
    np.testing.assert_allclose(J1[:, 3:], J0[:, 3:] / 1.25, rtol=1e-9, atol=1e-12)


def test_focal_error_changes_the_controllers_camera_only():
    nominal, wrong = sim_with(), sim_with(focal_error_pct=10.0)
    assert wrong.camera.fx == nominal.camera.fx  # the true camera projects
    assert wrong.belief_camera.fx == pytest.approx(1.1 * nominal.camera.fx)
    assert wrong.features.a_star == pytest.approx(1.21 * nominal.features.a_star)
    s_true = nominal.control_step(nominal.u0, 0.0, None).s
    s_wrong = wrong.control_step(wrong.u0, 0.0, None).s
    np.testing.assert_allclose(s_wrong[[0, 1, 3]], s_true[[0, 1, 3]])  # pixels are measured, not modelled
    assert s_wrong[2] == pytest.approx(1.1 * s_true[2])  # s3 = Z* sqrt(a*/a) uses the believed a*


def test_latency_delays_the_features_the_controller_acts_on():
    sim = sim_with(latency_steps=2)
    sim.reset()
    qs = [sim.u0 + d for d in (0.0, 0.01, 0.02, 0.03)]
    steps = [sim.control_step(q, 0.0, None) for q in qs]
    for i, st in enumerate(steps):
        used = steps[max(0, i - 2)].s
        np.testing.assert_allclose(st.problem.sdot_des, -sim.K_s * (used - sim.s_star))


def test_velocity_limit_scale_scales_the_qp_box():
    a, b = sim_with(), sim_with(velocity_limit_scale=0.5)
    np.testing.assert_allclose(b.udot_max[:6], 0.5 * a.udot_max[:6])


def test_a_zero_perturbation_changes_nothing():
    d = scenario_dict(rcm=RCM_VARIANTS["RCM 2"])
    a = rcmbench.run(d).trace
    b = rcmbench.run({**d, "perturbation": {"image_noise_px": 0.0, "depth_bias": 1.0, "latency_steps": 0}}).trace
    pd.testing.assert_frame_equal(a.drop(columns="solve_us"), b.drop(columns="solve_us"), check_exact=True)


def test_bad_perturbations_are_refused():
    with pytest.raises(rcmbench.ConfigError, match="perturbation.image_noise_px"):
        validate_scenario(scenario_dict(perturbation={"image_noise_px": -1.0}))
    with pytest.raises(rcmbench.ConfigError, match="not both"):
        validate_scenario(scenario_dict(perturbation={"trocar_error_mm": 1.0, "trocar_offset_mm": [1.0, 0.0, 0.0]}))
