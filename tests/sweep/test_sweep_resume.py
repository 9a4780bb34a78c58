"""A sweep's resume checks what it reads: a run.json missing the summary's fields, a deleted trace, a
trace copied from another run, a run.json copied from another run (or from another sweep's run of the same id) is run again, a folder
of no run of this sweep is ignored, and the resume says what it did. Tiny sweeps: 2-4 runs, T = 1 s."""

import json
import shutil
import textwrap
from pathlib import Path

import pandas as pd
from typer.testing import CliRunner

from rcmbench.cli import app
from rcmbench.sweep.pipeline import run_sweep
from rcmbench.sweep.resume import survey
from rcmbench.sweep.spec import PairSpec, SweepConfig, expand

runner = CliRunner()


def cfg(traces: bool = False, **over) -> SweepConfig:
    base = dict(name="r", seed=3, motions=["static_2dof"], pairs=[PairSpec(rcm="RCM 2", controller="qp1")],
                grid={"image_noise_px": [0.0, 1.0]}, repetitions=2, overrides={"T": 1.0}, traces=traces)
    base.update(over)
    return SweepConfig(**base)


def swept(tmp_path, traces: bool = False) -> tuple[Path, list, pd.DataFrame]:
    out = tmp_path / "sweep"
    c = cfg(traces)
    res = run_sweep(c, out, workers=1, plots=False)
    assert res["complete"] and len(res["metrics"]) == 4
    return out, expand(c), res["metrics"]


def same_table(a: pd.DataFrame, b: pd.DataFrame) -> None:
    drop = [c for c in a.columns if "step_us" in c]  # wall-clock numbers
    pd.testing.assert_frame_equal(a.drop(columns=drop).sort_values("run_id").reset_index(drop=True),
                                  b.drop(columns=drop).sort_values("run_id").reset_index(drop=True))


def test_a_minimal_run_json_is_run_again_not_a_key_error(tmp_path):
    out, specs, before = swept(tmp_path)
    ids = sorted(s.run_id for s in specs)
    for i in ids[:2]:
        (out / "runs" / i / "run.json").write_text(json.dumps({"run_id": i, "status": "completed"}))
    found = survey(specs, out)
    assert set(found.damaged) == set(ids[:2]) and "lacks motion" in found.damaged[ids[0]]
    assert found.lines()[0].startswith("2 damaged runs run again: ")
    res = run_sweep(cfg(), out, workers=1, plots=False)
    c = res["counts"]
    assert (c["finished"], c["skipped"], len(res["resume"].damaged)) == (2, 2, 2)
    assert res["resume"].lines()[0].startswith("2 damaged runs")
    assert res["complete"]
    same_table(res["metrics"], before)
    assert not survey(specs, out).damaged


def test_a_deleted_or_cut_trace_is_rewritten(tmp_path):
    out, specs, before = swept(tmp_path, traces=True)
    ids = sorted(s.run_id for s in specs)
    (out / "runs" / ids[0] / "trace.parquet").unlink()
    cut = out / "runs" / ids[1] / "trace.parquet"
    cut.write_bytes(cut.read_bytes()[:100])
    kept = (out / "runs" / ids[2] / "trace.parquet").read_bytes()
    res = run_sweep(cfg(traces=True), out, workers=1, plots=False)
    assert (res["counts"]["finished"], len(res["resume"].damaged)) == (2, 2) and res["complete"]
    for i in ids:
        assert pd.read_parquet(out / "runs" / i / "trace.parquet").shape[0] == 11
    assert (out / "runs" / ids[2] / "trace.parquet").read_bytes() == kept  # a sound run is not run again
    same_table(res["metrics"], before)


def test_a_trace_copied_from_another_run_is_found_and_the_run_runs_again(tmp_path):
    """Same shape, same columns, a whole Parquet file: only its fingerprint tells it is another run's."""
    out, specs, before = swept(tmp_path, traces=True)
    ids = sorted(s.run_id for s in specs)
    own = pd.read_parquet(out / "runs" / ids[1] / "trace.parquet")
    shutil.copy(out / "runs" / ids[0] / "trace.parquet", out / "runs" / ids[1] / "trace.parquet")
    assert not pd.read_parquet(out / "runs" / ids[1] / "trace.parquet").equals(own)  # noise 0 vs 1 px: other rows
    found = survey(specs, out)
    assert found.damaged == {ids[1]: "trace.parquet is not the one this run wrote (cut short, changed or another run's)"}
    res = run_sweep(cfg(traces=True), out, workers=1, plots=False)
    assert (res["counts"]["finished"], res["counts"]["skipped"]) == (1, 3) and res["complete"]
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs" / ids[1] / "trace.parquet").drop(columns="solve_us"),
                                  own.drop(columns="solve_us"))
    same_table(res["metrics"], before)
    assert not survey(specs, out).damaged


def test_a_run_json_without_the_trace_fingerprint_runs_again(tmp_path):
    out, specs, _ = swept(tmp_path, traces=True)
    i = sorted(s.run_id for s in specs)[0]
    path = out / "runs" / i / "run.json"
    rec = json.loads(path.read_text())
    del rec["trace_sha256"]
    path.write_text(json.dumps(rec))
    assert "no trace_sha256" in survey(specs, out).damaged[i]


def test_a_run_json_copied_from_another_run_is_run_again_not_a_duplicate_row(tmp_path):
    out, specs, before = swept(tmp_path)
    ids = sorted(s.run_id for s in specs)
    shutil.copy(out / "runs" / ids[0] / "run.json", out / "runs" / ids[1] / "run.json")
    found = survey(specs, out)
    assert found.damaged == {ids[1]: f"run.json is run {ids[0]!r}'s"}
    res = run_sweep(cfg(), out, workers=1, plots=False)
    df = res["metrics"]
    assert res["counts"]["finished"] == 1 and sorted(df["run_id"]) == ids and df["run_id"].is_unique
    same_table(df, before)


def test_a_run_of_another_sweep_with_the_same_id_is_run_again(tmp_path):
    """Same run id, another scenario (another sweep's seed): not this sweep's run."""
    out, specs, before = swept(tmp_path)
    other = tmp_path / "other"
    run_sweep(cfg(seed=4), other, workers=1, plots=False)
    i = sorted(s.run_id for s in specs)[0]
    shutil.copy(other / "runs" / i / "run.json", out / "runs" / i / "run.json")
    assert survey(specs, out).damaged == {i: "run.json is of another scenario or seed than this sweep's run"}
    res = run_sweep(cfg(), out, workers=1, plots=False)
    assert res["counts"]["finished"] == 1
    same_table(res["metrics"], before)


def test_a_folder_of_no_run_of_this_sweep_is_ignored_and_said(tmp_path):
    out, specs, before = swept(tmp_path)
    stray = out / "runs" / "not_a_run_of_it"
    shutil.copytree(out / "runs" / sorted(s.run_id for s in specs)[0], stray)
    res = run_sweep(cfg(), out, workers=1, plots=False)
    assert (res["counts"]["finished"], list(res["resume"].foreign)) == (0, ["not_a_run_of_it"])
    assert "1 folder in runs/ ignored, not of this sweep: not_a_run_of_it" in res["resume"].lines()[0]
    assert stray.is_dir() and len(res["metrics"]) == 4  # left as it was, and not read
    same_table(res["metrics"], before)


def test_the_cli_says_what_the_resume_does(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent("""
        name = "r"
        motions = ["static_2dof"]
        repetitions = 2
        [[pairs]]
        rcm = "RCM 2"
        controller = "qp1"
        [overrides]
        T = 1.0
    """))
    out = tmp_path / "cli"
    first = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--workers", "1"])
    assert first.exit_code == 0, first.output
    run_dir = sorted((out / "runs").iterdir())[0]
    (run_dir / "run.json").write_text("{")
    (out / "runs" / "stray").mkdir()
    res = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--workers", "1"])
    text = " ".join(res.output.split())
    assert res.exit_code == 0, res.output
    assert f"1 damaged run run again: {run_dir.name} (run.json unreadable (JSONDecodeError))" in text, text
    assert "1 folder in runs/ ignored, not of this sweep: stray" in text and "1 runs done now, 1 already done" in text
