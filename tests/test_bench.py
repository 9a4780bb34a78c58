"""`rcmbench bench` runs and writes its JSON (timings are printed, never asserted)."""

import json

from typer.testing import CliRunner

from rcmbench.bench import NUMPY_LAW, PHASES, NumpyPi1, pair_scenarios
from rcmbench.cli import app
from rcmbench.registry import CONTROLLERS


def test_bench_runs_every_pair_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    res = CliRunner().invoke(app, ["bench", "--steps", "20", "--warmup", "5", "--throughput-seconds", "0.2", "--json", str(out)])
    assert res.exit_code == 0, res.output
    r = json.loads(out.read_text())
    with NumpyPi1():  # the bench's plug-in law in plain numpy, beside every registered controller
        pairs = pair_scenarios()
        names = set(CONTROLLERS)
    assert r["robots"] == ["ur5", "panda"]
    assert NUMPY_LAW in names and NUMPY_LAW not in CONTROLLERS  # registered for the bench's time only
    assert len(r["pairs"]) == 2 * len(pairs) and {p["controller"] for p in r["pairs"]} == names
    assert {p["robot"] for p in r["pairs"]} == {"ur5", "panda"}
    for p in r["pairs"]:
        assert p["steps"] == 20
        assert all(p[f"{ph}_us"] > 0 for ph in PHASES)
        assert p["ratio_to_pink"] > 0
    assert r["pink"]["ur5"]["median_us"] > 0 and r["pink"]["panda"]["median_us"] > 0
    assert r["case1_run_ms"] > 0 and all(v > 0 for v in r["throughput_steps_per_s_per_core"].values())
    targets = {t["target"] for t in r["targets"]}
    assert targets >= {"QP 1 + closed-loop RCM 2 median <= 3.5 us (UR5)", "every controller median <= 100 us (every arm)",
                       ">= 150000 control steps/s per core, the loop in the engine (panda)",
                       "every QP controller's ratio to pink.solve_ik <= 0.1 (ur5)"}, targets
    assert any(t.startswith("a plug-in law in plain numpy") for t in targets), targets
    assert "pink.solve_ik on the panda (one frame task, daqp): median" in res.output
    shown = " ".join(res.output.split())  # the terminal wraps long lines
    for t in r["targets"]:
        assert " ".join(t["target"].split()) in shown and isinstance(t["met"], bool)
    # the summary by default: one row per (arm, controller), not one per pair
    assert "x pink" in res.output and "kinematics" not in res.output
    assert len(res.output.splitlines()) < 80, len(res.output.splitlines())


def test_bench_all_prints_every_pair(tmp_path):
    res = CliRunner().invoke(app, ["bench", "--steps", "10", "--warmup", "0", "--throughput-seconds", "0.1", "--robot",
                                   "ur5", "--all", "--json", str(tmp_path / "b.json")])
    assert res.exit_code == 0, res.output
    assert "kinematics" in res.output and "RCM 2 (N_rcm=3)" in res.output


def test_pairs_cover_every_valid_model_controller_combination():
    pairs = {(lbl, name) for lbl, name, _ in pair_scenarios() if name in CONTROLLERS.bundled}
    assert ("RCM 2 (0)", "ik") in pairs and ("RCM 2", "ik") not in pairs
    # every paper variant with the five general laws, IK with RCM 2 (0), the VFI with QP 1-3
    assert len(pairs) == 9 * 5 + 1 + 3


def test_profile_option_prints_a_profile():
    res = CliRunner().invoke(app, ["bench", "--profile", "RCM 2/qp1", "--steps", "50"])
    assert res.exit_code == 0, res.output
    shown = " ".join(res.output.split())  # the terminal wraps long lines
    assert "engine phases [us]: kinematics" in shown and "tottime" in shown
    bad = CliRunner().invoke(app, ["bench", "--profile", "RCM 9/qp1"])
    assert bad.exit_code == 2
