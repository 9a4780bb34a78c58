"""The compiled step and the object path give bitwise-identical traces and step results."""

import numpy as np
import pytest

from rcmbench.config import ConfigError, validate_scenario
from rcmbench.control.laws import LAWS, law_name
from rcmbench.rcm.kernels import TERMS, terms_name
from rcmbench.registry import CONTROLLERS, RCM_MODELS
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import LINE, scenario_dict


def _pairs():
    out = []
    for label, rcm in RCM_VARIANTS.items():
        for name in CONTROLLERS:
            try:
                validate_scenario(scenario_dict(rcm=rcm, controller=name))
            except ConfigError:
                continue
            out.append((label, name))
    return out


def _runs(d):
    a = Simulation(validate_scenario(d))
    b = Simulation(validate_scenario(d), compiled=False)
    assert a.compiled_step is not None and b.compiled_step is None
    (ta, xa, ra), (tb, xb, rb) = a.run(), b.run()
    return ta, xa, ra, tb, xb, rb


def _assert_same(d):
    ta, xa, ra, tb, xb, rb = _runs(d)
    fa, fb = ta.frame().drop(columns="solve_us"), tb.frame().drop(columns="solve_us")
    assert list(fa.columns) == list(fb.columns) and len(fa) == len(fb)
    np.testing.assert_array_equal(fa.to_numpy(dtype=float), fb.to_numpy(dtype=float))
    assert (xa.reason, xa.t, xa.detail) == (xb.reason, xb.t, xb.detail)
    assert ra.fallback_steps == rb.fallback_steps
    np.testing.assert_array_equal(ra.sigma_max, rb.sigma_max)


@pytest.mark.parametrize("label, name", _pairs())
def test_every_pair_gives_the_same_trace_on_both_paths(label, name):
    _assert_same(scenario_dict(rcm=RCM_VARIANTS[label], controller=name, trajectory=LINE, T=3.0))


@pytest.mark.parametrize("over", [
    {"features": {"set": "2dof"}},
    {"features": {"set": "4dof", "depth": "s3"}},
    {"features": {"set": "4dof", "depth": "desired"}},
    {"perturbation": {"image_noise_px": 0.5, "depth_bias": 1.2, "focal_error_pct": 5.0, "trocar_error_mm": 1.0}},
    {"perturbation": {"velocity_limit_scale": 0.2}},
])
def test_options_and_perturbations_give_the_same_trace_on_both_paths(over):
    over = dict(over)
    _assert_same(_scenario(over.pop("features", "4dof"), over))


WAYPOINTS = {"kind": "waypoints", "times": [0.0, 1.0, 3.0], "interpolation": "pchip",
             "positions": [[-50.0, 525.0, 5.0], [-20.0, 530.0, 8.0], [10.0, 520.0, 5.0]]}
HELIX = {"kind": "helix", "center": [-50.0, 500.0, 5.0], "radius": 25.0, "rise": 5.0}
EIGHT = {"kind": "figure8", "center": [-50.0, 525.0, 5.0], "a": 20.0, "b": 10.0}


@pytest.mark.parametrize("over", [
    {"trajectory": WAYPOINTS},  # evaluated in Python, passed to the kernel
    {"trajectory": HELIX},
    {"trajectory": EIGHT},
    {"trajectory": LINE, "features": {"set": "4dof", "step": {"time": 1.5, "desired": [330.0, 250.0, 100.0, 10.0]}}},
])
def test_paths_and_a_feature_step_give_the_same_trace_on_both_paths(over):
    over = dict(over)
    _assert_same(scenario_dict(features=over.pop("features", "4dof"), T=3.0, **over))


def _scenario(feats, over):
    d = scenario_dict(features=feats, T=3.0, **over)
    if d["features"]["set"] == "4dof":
        d["trajectory"] = LINE
    return d


def test_a_target_behind_the_camera_ends_both_paths_alike():
    d = scenario_dict(trajectory={"kind": "static", "position": [-50.0, 525.0, 900.0]}, T=1.0)
    ta, xa, _, tb, xb, _ = _runs(d)
    assert xa.reason == xb.reason == "target_behind_camera"
    np.testing.assert_array_equal(ta.frame().drop(columns="solve_us").to_numpy(float),
                                  tb.frame().drop(columns="solve_us").to_numpy(float))


def test_step_objects_agree_between_the_paths():
    d = scenario_dict(rcm=RCM_VARIANTS["RCM 3"], controller="qp3", trajectory=LINE)
    a, b = Simulation(validate_scenario(d)), Simulation(validate_scenario(d), compiled=False)
    u = a.u0 + 0.01
    sa, sb = a.control_step(u, 0.5, None), b.control_step(u, 0.5, None)
    for f in ("s", "uv", "J_t", "p_tar", "verts", "Xc"):
        np.testing.assert_array_equal(getattr(sa, f), getattr(sb, f))
    for f in ("p_b", "p_e", "p_c", "R", "R_c", "bJ_b", "eJ_e", "cJ_c", "J_b", "J_e", "q"):
        np.testing.assert_array_equal(getattr(sa.kin, f), getattr(sb.kin, f))
    for f in ("J", "v_des", "p_rcm", "lam"):
        np.testing.assert_array_equal(getattr(sa.terms, f), getattr(sb.terms, f))
    for f in ("J_t", "sdot_des", "J_rcm", "v_rcm_des", "lb", "ub", "J_s", "bJ_b"):
        np.testing.assert_array_equal(getattr(sa.problem, f), getattr(sb.problem, f))
    np.testing.assert_array_equal(sa.result.u_dot, sb.result.u_dot)
    assert (sa.result.status, sa.result.note, sa.visible) == (sb.result.status, sb.result.note, sb.visible)


def test_every_registered_model_and_controller_has_a_compiled_kernel():
    assert {terms_name(RCM_MODELS[k].__new__(RCM_MODELS[k])) for k in RCM_MODELS} == set(TERMS)
    assert {law_name(CONTROLLERS[k]()) for k in CONTROLLERS} == set(LAWS)


def test_flexible_scopes_and_latency_take_the_object_path():
    from rcmbench.config import load_scene, resolve_scene_path

    latency = scenario_dict(perturbation={"latency_steps": 1})
    flexible = scenario_dict(scene=load_scene(resolve_scene_path("paper_flexible", None)).model_dump(mode="json"))
    for d in (latency, flexible):
        assert Simulation(validate_scenario(d)).compiled_step is None


def test_a_controller_without_a_compiled_law_runs_through_its_solve(monkeypatch):
    from rcmbench.control.base import ControlResult
    from rcmbench.control.pseudoinverse import StackedPseudoinverse

    class Still(StackedPseudoinverse):
        law = None

        def solve(self, p):
            return ControlResult(np.zeros(p.n_u))

    monkeypatch.setitem(CONTROLLERS, "pi1", Still)
    sim = Simulation(validate_scenario(scenario_dict(controller="pi1", T=0.5)))
    assert sim.compiled_step is None
    buf, term, _ = sim.run()
    assert term.reason == "completed" and np.all(buf.frame()["dq1"] == 0.0)


def test_the_step_is_composed_per_pair_and_an_unknown_part_is_an_error():
    """No dispatch to fall through: each pair is its own kernel; a part not in the tables raises."""
    from rcmbench.sim.compiled_step import pair_step

    a, b = pair_step("shaft_projection_terms", "qp1_law"), pair_step("shaft_projection_terms", "qp3_law")
    assert a is pair_step("shaft_projection_terms", "qp1_law") and a is not b
    assert a.py_func.__qualname__ == "step_into__shaft_projection_terms__qp1_law"
    with pytest.raises(KeyError):
        pair_step("no_such_terms", "qp1_law")
    with pytest.raises(KeyError):
        pair_step("shaft_projection_terms", "no_such_law")
