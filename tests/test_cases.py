import tomllib

import pytest

from rcmbench.cases import bundled_cases, deep_merge, load_case
from rcmbench.config import ConfigError, bundled_dir

CASE_IDS = ["case1", "case2", "case3", "case4a", "case4b", "case5"]


def test_bundled_cases_are_the_papers():
    cases = bundled_cases()
    assert [c.id for c in cases] == CASE_IDS
    assert sum(len(c.scenarios) for c in cases) == 2 + 2 + 5 + 6 + 3 + 4


def test_one_scene_and_one_set_of_gains_weights_limits_for_every_run():
    scenarios = [sc for c in bundled_cases() for sc in c.scenarios.values()]
    first = scenarios[0]
    for sc in scenarios:
        assert sc.scene == first.scene
        assert sc.controller.gains == first.controller.gains
        assert sc.controller.weights == first.controller.weights
        assert sc.limits == first.limits
        assert sc.dt == first.dt == 0.1
    assert first.scene.name == "paper"


def test_case_runs_use_the_papers_models_and_controllers():
    c = {x.id: x for x in bundled_cases()}
    assert {s.rcm.plane for s in c["case1"].scenarios.values()} == {"s", "rcm"}
    assert {s.rcm.n_rcm for s in c["case2"].scenarios.values()} == {2, 3}
    assert {s.controller.name for s in c["case4a"].scenarios.values()} == {"ik", "pi1", "pi2", "qp1", "qp2", "qp3"}
    assert {s.controller.name for s in c["case4b"].scenarios.values()} == {"pi1", "qp1", "ik"}
    assert c["case4b"].scenarios["qp1"].T == 60.0 and c["case4b"].scenarios["qp1"].trajectory.kind == "helix"
    assert all(s.features.set == "2dof" and s.T == 5.0 for s in c["case5"].scenarios.values())


def test_deep_merge():
    assert deep_merge({"a": {"b": 1, "c": 2}, "d": 1}, {"a": {"c": 3}}) == {"a": {"b": 1, "c": 3}, "d": 1}


def _write_case(tmp_path, body: str):
    (tmp_path / "common.toml").write_text((bundled_dir("cases") / "common.toml").read_text())
    p = tmp_path / "case9.toml"
    p.write_text(body)
    return p


GOOD = """
case = "case9"
title = "t"
[defaults]
T = 1.0
trajectory = { kind = "static", position = [-50.0, 525.0, 5.0] }
controller = { name = "qp1" }
[[runs]]
name = "a"
label = "A"
rcm = { model = "rcm2" }
"""


def test_a_case_file_loads_with_the_common_table(tmp_path):
    case = load_case(_write_case(tmp_path, GOOD))
    common = tomllib.loads((bundled_dir("cases") / "common.toml").read_text())
    assert case.scenarios["a"].controller.gains.K_s == common["controller"]["gains"]["K_s"]


def test_bad_key_in_a_run_is_named(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_case(_write_case(tmp_path, GOOD + 'rcm_gain = 3.0\n'))
    assert "rcm_gain" in str(e.value) and "run a" in str(e.value)


def test_unknown_snapshot_run_is_named(tmp_path):
    with pytest.raises(ConfigError, match="unknown run 'b'"):
        load_case(_write_case(tmp_path, GOOD + '[[snapshots]]\nrun = "b"\ntimes = [0.0]\n'))


def test_duplicate_run_names_are_refused(tmp_path):
    dup = GOOD + '[[runs]]\nname = "a"\nlabel = "again"\nrcm = { model = "rcm2" }\n'
    with pytest.raises(ConfigError, match="unique"):
        load_case(_write_case(tmp_path, dup))
