import json

from typer.testing import CliRunner

from rcmbench.cli import app
from rcmbench.config import bundled_dir, bundled_names

runner = CliRunner()


def test_run_writes_trace_and_json_and_prints_the_summary(tmp_path):
    res = runner.invoke(app, ["run", str(bundled_dir("scenarios") / "line_qp1_rcm2.toml"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "d_pivot" in res.output and "completed at 10.0 s" in res.output and "alpha" in res.output
    assert (tmp_path / "trace.parquet").exists()
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["controller"]["name"] == "qp1" and info["termination"]["reason"] == "completed"
    v = info["versions"]  # what built the engine and the CPU that computed the run (results differ by round-off only)
    e = v["compiler"]["engine"]
    assert e["build_type"] and e["cxx_compiler"] and e["pinocchio"].count(".") == 2 and e["daqp"] and e["eigen"]
    assert "-march" not in e["cxx_flags"] and "fast-math" not in e["cxx_flags"]
    assert "blas" in v["compiler"]["scipy_blas"].lower() and v["cpu"]["machine"] and v["cpu"]["model"]


def test_bad_scenario_exits_2_naming_the_field(tmp_path):
    text = (bundled_dir("scenarios") / "line_qp1_rcm2.toml").read_text().replace('name = "qp1"', 'name = "qp7"')
    f = tmp_path / "bad.toml"
    f.write_text(text)
    res = runner.invoke(app, ["run", str(f), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2
    assert "controller.name" in res.output and "qp7" in res.output
    assert not (tmp_path / "out").exists()


def test_run_that_stops_early_exits_1(tmp_path):
    text = (bundled_dir("scenarios") / "static_2dof_rcm3_qp1.toml").read_text().replace(
        "position = [-150.0, 625.0, 5.0]", "position = [400.0, 625.0, 5.0]"
    )
    f = tmp_path / "lost.toml"
    f.write_text(text)
    res = runner.invoke(app, ["run", str(f), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1
    assert json.loads((tmp_path / "out" / "run.json").read_text())["termination"]["reason"] == "target_lost"


def test_list_shows_the_registries_and_bundled_scenarios():
    res = runner.invoke(app, ["list"])
    assert res.exit_code == 0
    for word in ("rcm1", "rcm2", "rcm3", "pi1", "pi2", "qp1", "qp2", "qp3", "ik", "4dof", "2dof", "default", "panda",
                 "xarm7", "ur10", "panda_link8", "paper_xarm7"):
        assert word in res.output
    for n in bundled_names("scenarios"):
        assert n in res.output


def test_every_bundled_example_scenario_runs_to_completion(tmp_path):
    for n in bundled_names("scenarios"):
        res = runner.invoke(app, ["run", n, "--out", str(tmp_path / n)])
        assert res.exit_code == 0, res.output
        assert json.loads((tmp_path / n / "run.json").read_text())["termination"]["reason"] == "completed"
