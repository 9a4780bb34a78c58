"""Options for every part: ``[rcm] options``, ``[controller] options`` and ``[features] options`` are
checked against the names the part declares (``option_defaults``): a name it does not read is refused,
naming it and the allowed ones, before anything runs. A part gets its options, defaults overlaid with
the scenario's, and run.json records them with each part's class and the distribution that ships it."""

import json
from importlib.metadata import version

import numpy as np
import pytest

import rcmbench
from rcmbench.config import ConfigError, validate_scenario
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.vision.features import Features4Dof, polygon_feature_set
from tests.conftest import LINE, scenario_dict
from tests.test_inputs import LINE as LINE_FILE
from tests.test_inputs import refused, sub


def _with(kind: str, name: str, options: dict) -> dict:
    if kind == "controller":
        d = scenario_dict(controller=name, trajectory=LINE, T=1.0)
        d["controller"]["options"] = options
    elif kind == "features":
        d = scenario_dict(features={"set": name, "options": options}, trajectory=LINE, T=1.0)
    else:
        d = scenario_dict(rcm={"model": name, "n_rcm": 2, "closed_loop": True, "options": options}, T=1.0)
    return d


@pytest.mark.parametrize("kind, registry, name", [("controller", CONTROLLERS, n) for n in sorted(CONTROLLERS.bundled)]
                         + [("features", FEATURE_SETS, n) for n in sorted(FEATURE_SETS.bundled)])
def test_a_bundled_part_has_no_options_and_refuses_any(kind, registry, name):
    assert registry[name].option_defaults == {}
    with pytest.raises(ConfigError, match=rf"{kind}\.options\.gain is not an option of .*'{name}' \(its options: none\)"):
        validate_scenario(_with(kind, name, {"gain": 2.0}))


def test_an_rcm_options_table_is_checked_against_the_models_names():
    with pytest.raises(ConfigError, match=r"rcm.options does not apply to rcm model 'rcm2'"):
        validate_scenario(_with("rcm", "rcm2", {"gain": 2.0}))


def test_a_bad_option_in_a_file_is_one_line_and_exit_2(tmp_path):
    text = sub(LINE_FILE, 'name = "qp1"', 'name = "qp1"\noptions = { damping = 0.1 }')
    refused(tmp_path, text, "controller.options.damping is not an option of controller 'qp1'")


def scaled_alpha(Xc, uv, s_prev, params, cJ_c, options):
    """The 4-DoF features with alpha's gain scaled by ``options["alpha_weight"]`` (a plug-in's set)."""
    s, J_s, J_t = polygon_feature_set(Xc, uv, s_prev, params, cJ_c)
    w = options["alpha_weight"]
    s, J_s, J_t = s.copy(), J_s.copy(), J_t.copy()
    s[3], J_s[3], J_t[3] = w * s[3], w * J_s[3], w * J_t[3]
    return s, J_s, J_t


class ScaledAlpha(Features4Dof):
    features = staticmethod(scaled_alpha)
    option_defaults = {"alpha_weight": 1.0}


ScaledAlpha.__module__ = "tests_scaled_alpha"  # a plug-in's module (not rcmbench's): the engine's adapter runs it


@pytest.fixture
def scaled(monkeypatch):
    monkeypatch.setitem(FEATURE_SETS, "scaled_alpha", ScaledAlpha)
    return "scaled_alpha"


def test_a_feature_sets_options_reach_its_function_with_defaults(scaled):
    bundled = rcmbench.run(scenario_dict(trajectory=LINE, T=1.0)).trace
    default = rcmbench.run(_with("features", scaled, {})).trace
    doubled = rcmbench.run(_with("features", scaled, {"alpha_weight": 2.0})).trace
    cols = [c for c in bundled.columns if c != "solve_us"]
    np.testing.assert_allclose(default[cols].to_numpy(float), bundled[cols].to_numpy(float), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(doubled["s4"].iloc[0], 2.0 * bundled["s4"].iloc[0], rtol=1e-12)
    with pytest.raises(ConfigError, match=r"features.options.gain is not an option of feature set 'scaled_alpha' "
                                          r"\(its options: alpha_weight\)"):
        validate_scenario(_with("features", scaled, {"gain": 1.0}))


def test_run_json_records_the_options_and_where_each_part_comes_from(scaled, tmp_path):
    r = rcmbench.run(_with("features", scaled, {"alpha_weight": 2.0}))
    r.write(tmp_path / "run")
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["feature_options"]["options"] == {"alpha_weight": 2.0}
    assert info["controller"]["options"] == {}
    parts = info["parts"]
    assert parts["controller"] == {"name": "qp1", "class": "rcmbench.control.qp:EqualityQp", "distribution": "rcmbench",
                                   "version": version("rcmbench")}
    assert parts["feature_set"]["class"] == "tests_scaled_alpha:ScaledAlpha"
    assert parts["rcm_model"]["distribution"] == "rcmbench" and parts["rcm_model"]["version"] == version("rcmbench")


@pytest.mark.skipif("dls" not in CONTROLLERS, reason="the example plug-in (examples/plugin) is not installed")
def test_the_example_plugins_damping_option_changes_its_command_and_is_recorded(tmp_path):
    base = rcmbench.run(_with("controller", "dls", {}))
    damped = rcmbench.run(_with("controller", "dls", {"damping": 1.0}))
    a, b = base.trace["dq1"].to_numpy(), damped.trace["dq1"].to_numpy()
    assert not np.allclose(a, b, rtol=1e-6, atol=0.0)  # mu = 1 px/s damps the task's rows visibly
    damped.write(tmp_path / "run")
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["controller"]["options"] == {"damping": 1.0}
    part = info["parts"]["controller"]
    assert part["distribution"] == "rcmbench-example-plugin" and part["version"] == version("rcmbench-example-plugin")
    assert part["class"] == "rcmbench_example_plugin.dls:DampedLeastSquares"
    with pytest.raises(ConfigError, match=r"controller.options.mu is not an option of controller 'dls' "
                                          r"\(its options: damping\)"):
        validate_scenario(_with("controller", "dls", {"mu": 1.0}))
