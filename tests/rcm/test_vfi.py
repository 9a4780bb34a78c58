"""RCM 4, the vector-field inequality: its rows, the pairs it runs with, and what the rows guarantee."""

import numpy as np
import pytest

import rcmbench
from rcmbench.config import ConfigError, validate_scenario
from rcmbench.sim.simulator import Simulation
from tests.conftest import LINE, make_sim, random_configurations, scenario_dict

VFI = {"model": "vfi", "r_max": 1.0, "eta": 2.0, "lambda_min": 0.3, "lambda_max": 0.9}


def test_the_rows_bound_the_rate_of_the_distance_by_eta_times_the_margin():
    sim = make_sim(rcm=VFI)
    r = 1e-3
    for q in random_configurations(sim, n=10, spread=0.05):
        k = sim.robot.kinematics(q)
        terms = sim.rcm.evaluate(k, np.zeros(0))
        w = sim.rcm.p_tro - k.p_b
        a = k.z_b @ w
        D = float(np.sum((w - a * k.z_b) ** 2))
        lam = a / k.L_rod
        np.testing.assert_allclose(terms.v_des, [2.0 * (r * r - D) / (2 * r), 2.0 * k.L_rod * (lam - 0.3),
                                                 2.0 * k.L_rod * (0.9 - lam)], rtol=1e-12, atol=1e-15)
        assert np.isclose(terms.lam, lam) and terms.J.shape == (3, 6)
        np.testing.assert_allclose(terms.p_rcm, k.p_b + a * k.z_b, atol=1e-15)


@pytest.mark.parametrize("controller", ["pi1", "pi2"])  # (ik refuses any model but open-loop rcm2 first)
def test_controllers_without_inequalities_are_refused_saying_why(controller):
    with pytest.raises(ConfigError, match="inequality rows.*accept inequalities: qp1, qp2, qp3"):
        validate_scenario(scenario_dict(rcm=VFI, controller=controller))


@pytest.mark.parametrize("rcm, message", [
    ({"model": "vfi"}, "rcm.r_max is required"),
    ({"model": "vfi", "r_max": 1.0, "closed_loop": True}, "do not apply to vfi"),
    ({"model": "vfi", "r_max": 1.0, "lambda_min": 0.8, "lambda_max": 0.5}, "must be below"),
    ({"model": "rcm2", "r_max": 1.0}, "rcm.r_max does not apply to rcm model 'rcm2'"),
])
def test_invalid_vfi_tables_are_refused_naming_the_field(rcm, message):
    with pytest.raises(ConfigError, match=message):
        validate_scenario(scenario_dict(rcm=rcm))


@pytest.mark.parametrize("controller", ["qp1", "qp2", "qp3"])
def test_every_step_satisfies_its_linearised_rows(controller):
    """What the VFI guarantees each step: J_rcm u_dot <= v (the rows' bounds), within daqp's tolerance."""
    sim = Simulation(validate_scenario(scenario_dict(rcm=VFI, controller=controller, trajectory=LINE, T=3.0)))
    u, s_prev, dt = sim.u0.copy(), None, sim.scenario.dt
    for i in range(sim.n_steps - 1):
        st = sim.control_step(u, i * dt, s_prev)
        p = st.problem
        assert p.rcm_inequality
        assert np.all(p.J_rcm @ st.result.u_dot <= p.v_rcm_des + 1e-9), i
        u, s_prev = u + st.result.u_dot * dt, st.s


def test_the_overshoot_past_r_max_shrinks_with_the_control_period():
    """A first-order bound: the pivot distance leaves r_max by what one period adds (measured)."""
    peaks = []
    for dt in (0.1, 0.01):
        d = scenario_dict(rcm={"model": "vfi", "r_max": 1.0}, controller="qp2", trajectory=LINE, T=1.0, dt=dt)
        peaks.append(rcmbench.run(d).metrics["peak_d_pivot_mm"])
    assert peaks[1] < 0.5 * peaks[0]


def test_run_json_records_the_vfi_options(tmp_path):
    d = scenario_dict(rcm={"model": "vfi", "r_max": 1.5}, controller="qp1", trajectory=LINE, T=0.3)
    rec = rcmbench.run(d).run_record()["rcm"]
    assert rec["model"] == "vfi" and rec["r_max"] == 1.5
    assert rec["eta"] is None and rec["lambda_min"] is None and rec["lambda_max"] is None  # defaults / no bound
    assert {"plane", "n_rcm", "closed_loop", "const_lambda"} <= set(rec)
