"""RCM 4, the vector-field inequality: its rows, the pairs it runs with, and what the rows guarantee."""

import json

import numpy as np
import pytest

import rcmbench
from rcmbench.config import ConfigError, validate_scenario
from rcmbench.sim.simulator import Simulation
from tests.conftest import LINE, make_sim, random_configurations, scenario_dict

VFI = {"model": "vfi", "r_max": 1.0, "eta": 2.0, "lambda_min": 0.3, "lambda_max": 0.9}
SQUARED = {**VFI, "form": "squared"}
ARM_SCENES = ("paper", "paper_ur10", "paper_panda", "paper_xarm7")  # every bundled arm, calibrated
# how far past r_max the polygon form may end [mm]: the step's corrections converge from inside (measured:
# every run of the tests below and of the report's VFI study ends at or inside r_max)
DISCRETISATION_TOL_MM = 1e-5


def test_the_squared_rows_bound_the_rate_of_the_distance_by_eta_times_the_margin():
    sim = make_sim(rcm=SQUARED)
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


def test_the_squared_forms_overshoot_past_r_max_shrinks_with_the_control_period():
    """A continuous-time bound: the pivot distance leaves r_max by what one period adds (measured)."""
    peaks = []
    for dt in (0.1, 0.01):
        d = scenario_dict(rcm={"model": "vfi", "r_max": 1.0, "form": "squared"}, controller="qp2", trajectory=LINE,
                          T=1.0, dt=dt)
        peaks.append(rcmbench.run(d).metrics["peak_d_pivot_mm"])
    assert peaks[1] < 0.5 * peaks[0]


def test_run_json_records_the_vfi_options_as_the_model_reads_them(tmp_path):
    d = scenario_dict(rcm={"model": "vfi", "r_max": 1.5}, controller="qp1", trajectory=LINE, T=0.3)
    rec = rcmbench.run(d).run_record()["rcm"]
    assert rec["model"] == "vfi" and rec["r_max"] == 1.5
    assert rec["eta"] == 1.0 and rec["form"] == "polygon" and rec["sides"] == 16  # the defaults, filled in
    assert rec["lambda_min"] is None and rec["lambda_max"] is None  # no bound
    assert {"plane", "n_rcm", "closed_loop", "const_lambda"} <= set(rec)
    d["rcm"] = {"model": "vfi", "r_max": 1.5, "form": "squared"}
    assert rcmbench.run(d).run_record()["rcm"]["sides"] is None


def test_the_polygon_rows_bound_the_lateral_offset_inside_the_inscribed_polygon():
    """n_k' J_delta u_dot <= eta (r_max cos(pi/N) - n_k' delta), delta = [x_b'; y_b'] (p_tro - p_b)."""
    sim = make_sim(rcm={**VFI, "sides": 8})
    r, n = 1e-3, np.array([[np.cos(t), np.sin(t)] for t in 2 * np.pi * np.arange(8) / 8])
    for q in random_configurations(sim, n=10, spread=0.05):
        k = sim.robot.kinematics(q)
        terms = sim.rcm.evaluate(k, np.zeros(0))
        delta = (k.R.T @ (sim.rcm.p_tro - k.p_b))[:2]
        lam = k.z_b @ (sim.rcm.p_tro - k.p_b) / k.L_rod
        np.testing.assert_allclose(terms.v_des, np.concatenate([2.0 * (r * np.cos(np.pi / 8) - n @ delta),
                                                                [2.0 * k.L_rod * (lam - 0.3), 2.0 * k.L_rod * (0.9 - lam)]]),
                                   rtol=1e-12, atol=1e-15)
        assert terms.J.shape == (10, 6)


def _large_error_start(scene: str, form: str, r_max: float, controller: str = "qp1") -> dict:
    """From the shaft exactly through the trocar (d = 0), a 30 px, -30 px feature error to close."""
    from rcmbench.config import load_scene, resolve_scene_path

    return scenario_dict(rcm={"model": "vfi", "r_max": r_max, "form": form}, controller=controller,
                         features={"set": "4dof", "desired": [158.0, 98.0, 100.0, 70.0]},
                         trajectory={"kind": "static", "position": [-50.0, 525.0, 5.0]}, T=3.0,
                         scene=load_scene(resolve_scene_path(scene, None)).model_dump(mode="json"),
                         termination={"max_pivot": "none"})


@pytest.mark.parametrize("scene", ARM_SCENES)
def test_from_the_trocar_with_a_large_feature_error_the_polygon_keeps_r_max_and_the_squared_form_does_not(scene):
    for r_max in (0.5, 1.0):
        poly = rcmbench.run(_large_error_start(scene, "polygon", r_max))
        assert poly.trace["d_pivot"].iloc[0] < 1e-9  # the start: the row of the squared form is empty here
        assert poly.termination.reason == "completed"
        assert poly.metrics["peak_d_pivot_mm"] <= r_max + DISCRETISATION_TOL_MM, (scene, r_max)
        assert poly.bound_exceeded == [] and not poly.metrics["bound_exceeded"]
        squared = rcmbench.run(_large_error_start(scene, "squared", r_max))
        assert squared.metrics["peak_d_pivot_mm"] > 3.0 * r_max, (scene, r_max)  # measured 7-21 x r_max
        (past,) = squared.bound_exceeded
        assert past["bound"] == "rcm.r_max" and past["limit"] == r_max
        assert past["peak"] == pytest.approx(squared.metrics["peak_d_pivot_mm"]) and past["time_over_s"] > 0.0


@pytest.mark.parametrize("controller", ["qp2", "qp3"])
def test_every_controller_with_inequalities_keeps_the_polygon(controller):
    r = rcmbench.run(_large_error_start("paper", "polygon", 0.5, controller))
    assert r.metrics["peak_d_pivot_mm"] <= 0.5 + DISCRETISATION_TOL_MM


def test_a_bound_exceeded_is_in_run_json_and_the_summary(tmp_path):
    from rcmbench.run_summary import summary_lines, summary_record

    res = rcmbench.run(_large_error_start("paper", "squared", 1.0))
    assert res.termination.reason == "completed"
    rec = json.loads((res.write(tmp_path / "run") / "run.json").read_text())
    (past,) = rec["bound_exceeded"]
    assert past["bound"] == "rcm.r_max" and past["unit"] == "mm" and past["side"] == "upper"
    assert past["peak"] > 3.0 and past["first_t_s"] == pytest.approx(0.1)
    assert rec["metrics"]["bound_exceeded"] is True
    lines = summary_lines(res)
    assert "past rcm.r_max" in lines[0] and any("bound exceeded:" in line and "rcm.r_max 1 mm: peak" in line for line in lines)
    assert summary_record(res)["bound_exceeded"][0]["bound"] == "rcm.r_max"


def test_an_insertion_bound_exceeded_is_watched_too():
    d = scenario_dict(rcm={"model": "vfi", "r_max": 5.0, "form": "squared", "lambda_max": 0.6601}, controller="qp2",
                      trajectory=LINE, T=2.0)
    sim = Simulation(validate_scenario(d))
    lam0 = float(sim.rcm.projection_lambda(sim.robot.kinematics(sim.u0[: sim.robot.nq])))
    d["rcm"]["lambda_max"] = lam0 - 0.01  # the start is past it already
    res = rcmbench.run(d)
    names = [b["bound"] for b in res.bound_exceeded]
    assert "rcm.lambda_max" in names
    b = res.bound_exceeded[names.index("rcm.lambda_max")]
    assert b["column"] == "lam" and b["peak"] > lam0 - 0.01 and b["first_t_s"] == 0.0


@pytest.mark.parametrize("rcm, dt, message", [
    ({"model": "vfi", "r_max": 1.0, "eta": 20.0}, 0.1, r"rcm.eta \(20 /s\) times dt \(0.1 s\) must be <= 1"),
    ({"model": "vfi", "r_max": 1.0, "form": "squared", "sides": 8}, 0.1, "rcm.sides applies to form"),
    ({"model": "vfi", "r_max": 1.0, "sides": 2}, 0.1, "rcm.sides"),
    ({"model": "vfi", "r_max": 1.0, "form": "round"}, 0.1, "rcm.form"),
])
def test_invalid_polygon_tables_are_refused_naming_the_field(rcm, dt, message):
    with pytest.raises(ConfigError, match=message):
        validate_scenario(scenario_dict(rcm=rcm, dt=dt))


def test_the_squared_form_takes_any_eta():
    validate_scenario(scenario_dict(rcm={"model": "vfi", "r_max": 1.0, "eta": 20.0, "form": "squared"}))


PLUGIN_VFI = '''
import numpy as np
from rcmbench.rcm.vfi import VectorFieldInequality


class PyVfi(VectorFieldInequality):
    """The bundled VFI's Python form as a plug-in: the engine calls its terms and margins through the adapter."""
    label = "py vfi"


class BadMargins(VectorFieldInequality):
    label = "bad margins"

    def margins(self, kin):
        return np.full(3, np.nan)
'''


@pytest.fixture
def plugin_vfi(tmp_path, monkeypatch):
    from rcmbench.registry import RCM_MODELS

    (tmp_path / "pyvfi.py").write_text(PLUGIN_VFI)
    monkeypatch.syspath_prepend(str(tmp_path))
    RCM_MODELS["pyvfi"], RCM_MODELS["badmargins"] = "pyvfi:PyVfi", "pyvfi:BadMargins"
    yield
    del RCM_MODELS["pyvfi"], RCM_MODELS["badmargins"]


def test_a_python_vfi_gets_the_steps_corrections_through_its_margins(plugin_vfi):
    """A plug-in with margins is corrected by the same C++ step: its run is the bundled VFI's (peak inside r_max)."""
    d = _large_error_start("paper", "polygon", 0.5)
    bundled = rcmbench.run(d)
    d["rcm"]["model"] = "pyvfi"
    py = rcmbench.run(d)
    assert py.run_record()["parts"]["rcm_model"]["class"].endswith("PyVfi")
    assert py.metrics["peak_d_pivot_mm"] <= 0.5 + DISCRETISATION_TOL_MM
    np.testing.assert_allclose(py.trace["d_pivot"], bundled.trace["d_pivot"], atol=1e-6)  # mm


def test_a_plugin_whose_margins_are_broken_ends_its_run_naming_them(plugin_vfi):
    d = _large_error_start("paper", "polygon", 0.5)
    d["rcm"]["model"] = "badmargins"
    t = rcmbench.run(d).termination
    assert t.reason == "plugin_error" and "BadMargins.margins returned (3,)" in t.detail, t
