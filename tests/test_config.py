"""Bad input is refused before anything runs, with the field named and what is allowed."""

import pytest

import rcmbench
from rcmbench.config import ConfigError, bundled_dir, bundled_names, load_scenario, validate_scenario
from tests.conftest import scenario_dict


def problems(d) -> dict[str, str]:
    with pytest.raises(ConfigError) as exc:
        validate_scenario(d)
    return dict(exc.value.problems)


def test_every_bundled_scenario_validates():
    names = bundled_names("scenarios")
    assert names
    for n in names:
        load_scenario(bundled_dir("scenarios") / f"{n}.toml")
        load_scenario(n)  # by name too


def test_typo_in_a_key_names_it_and_lists_the_allowed_keys():
    d = scenario_dict()
    d["controller"]["gian"] = {"K_s": 1.0}
    p = problems(d)
    assert "controller.gian" in p
    assert "allowed: gains, name, options, posture_gain, weights" in p["controller.gian"]


def test_typo_in_a_nested_scene_key():
    d = scenario_dict()
    d["scene"]["scope"]["Lrod"] = d["scene"]["scope"].pop("L_rod")
    p = problems(d)
    assert "scene.scope.Lrod" in p and "L_rod" in p["scene.scope.Lrod"]
    assert "scene.scope.L_rod" in p  # and the real one is missing


def test_wrong_type():
    d = scenario_dict(dt="fast")
    p = problems(d)
    assert "dt" in p and "number" in p["dt"]


@pytest.mark.parametrize("lam", [0.0, 1.0, 1.5, -0.2])
def test_lambda_outside_the_open_unit_interval(lam):
    d = scenario_dict()
    d["scene"]["trocar"] = {"lambda0": lam}
    p = problems(d)
    assert "scene.trocar.lambda0" in p
    assert "greater than 0" in p["scene.trocar.lambda0"] or "less than 1" in p["scene.trocar.lambda0"]


@pytest.mark.parametrize("dt", [0.0, -0.1])
def test_non_positive_dt(dt):
    p = problems(scenario_dict(dt=dt))
    assert "dt" in p and "greater than 0" in p["dt"]


def test_T_must_be_whole_steps():
    p = problems(scenario_dict(T=1.05))
    assert "whole number of steps" in p["(top level)"]


@pytest.mark.parametrize("field, value", [("K_s", -1.0), ("K_rcm", -5.0)])
def test_negative_gains(field, value):
    d = scenario_dict()
    d["controller"]["gains"] = {field: value}
    p = problems(d)
    assert f"controller.gains.{field}" in str(p) and "greater than or equal to 0" in str(p)


@pytest.mark.parametrize("value, where, what", [
    (-1.0, "controller.gains.K_s", "greater than or equal to 0 (got -1.0)"),
    ([1.0, -1.0, 1.0, 1.0], "controller.gains.K_s.1", "greater than or equal to 0 (got -1.0)"),
    ("fast", "controller.gains.K_s", "a valid number (got 'fast')"),
])
def test_a_number_or_numbers_field_reports_the_form_given_only(value, where, what):
    """K_s is a number or one per feature: a bad scalar is not also told it is no tuple, nor a bad tuple
    that it is no number."""
    d = scenario_dict()
    d["controller"]["gains"] = {"K_s": value}
    assert problems(d) == {where: f"Input should be {what}"}


def test_weights_must_be_positive_and_sized():
    d = scenario_dict()
    d["controller"]["weights"] = {"W_s": [1.0, 1.0]}
    assert "controller.weights.W_s needs a scalar or 4 values" in str(problems(d))
    d["controller"]["weights"] = {"W_u": 0.0}
    assert "controller.weights.W_u" in str(problems(d))


def test_unknown_controller_lists_the_registry():
    d = scenario_dict(controller="qp9")
    p = problems(d)
    assert "controller.name" in p and "ik, pi1, pi2, qp1, qp2, qp3" in p["controller.name"]


def test_unknown_rcm_model_lists_the_registry():
    p = problems(scenario_dict(rcm={"model": "rcm4"}))
    assert "rcm.model" in p and "none, rcm1, rcm2, rcm3" in p["rcm.model"]


def test_unknown_trajectory_kind():
    p = problems(scenario_dict(trajectory={"kind": "spiral"}))
    assert "'static', 'line', 'helix', 'waypoints'" in p["trajectory.kind"]  # the key that is wrong
    assert "trajectory.kind" in problems(scenario_dict(trajectory={"start": [0.0, 0.0, 0.0]}))  # or missing


def test_unknown_feature_set():
    p = problems(scenario_dict(features={"set": "6dof"}))
    assert "features.set" in p and "unknown feature set '6dof'; allowed: " in p["features.set"]
    assert "2dof" in p["features.set"] and "4dof" in p["features.set"]


def test_ik_needs_open_loop_rcm2():
    p = problems(scenario_dict(controller="ik", rcm={"model": "rcm2", "closed_loop": True}))
    assert "rcm.closed_loop = false" in str(p)


def test_ik_with_a_flexible_scope_is_refused():
    d = scenario_dict(controller="ik", rcm={"model": "rcm2"})
    d["scene"]["scope"].update(kind="flexible", L_bend=50.0)
    p = problems(d)
    assert "controller 'ik' assumes a rigid scope" in p["(top level)"]
    assert "scene.scope.kind must be 'rigid'" in p["(top level)"]


def test_flexible_scope_needs_its_bending_length():
    d = scenario_dict()
    d["scene"]["scope"]["kind"] = "flexible"
    assert "L_bend" in problems(d)["scene.scope"]
    d["scene"]["scope"].update(kind="rigid", L_bend=30.0)
    assert "apply to kind = 'flexible' only" in problems(d)["scene.scope"]


def test_unknown_bundled_scene():
    d = scenario_dict()
    d["scene"] = "nowhere"
    p = problems(d)
    assert "unknown bundled scene 'nowhere'" in p["scene"] and "default" in p["scene"]
    with pytest.raises(ConfigError) as e:
        validate_scenario(d, source="mine.toml")
    assert e.value.source == "mine.toml"  # the file it came from, not "scenario"


def test_a_name_that_is_no_file_and_no_bundled_scenario_lists_the_bundled_ones():
    with pytest.raises(ConfigError, match="no bundled scenario so named; bundled: .*line_qp1_rcm2"):
        load_scenario("line_qp1_rmc2")


def test_square_target_cannot_define_alpha():
    d = scenario_dict()
    d["scene"]["target"]["height"] = d["scene"]["target"]["width"]
    assert "scene.target" in str(problems(d))


def test_toml_syntax_error_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ConfigError, match="syntax"):
        load_scenario(bad)
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(tmp_path / "missing.toml")


def test_scene_path_relative_to_the_scenario_file(tmp_path):
    (tmp_path / "my_scene.toml").write_text((bundled_dir("scenes") / "default.toml").read_text())
    text = (bundled_dir("scenarios") / "line_qp1_rcm2.toml").read_text().replace('scene = "default"', 'scene = "my_scene.toml"')
    (tmp_path / "s.toml").write_text(text)
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.scene.scope.L_rod == 450.0


def test_api_accepts_mapping_model_and_path():
    d = scenario_dict(T=0.5)
    a = rcmbench.run(d)
    b = rcmbench.run(validate_scenario(d))
    assert a.metrics["steps"] == b.metrics["steps"] == 6
