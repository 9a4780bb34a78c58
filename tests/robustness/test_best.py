"""The best set-up search: its objective, determinism across workers and resumption, its outputs,
the warm start and the conflicts it reports."""

import json

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rcmbench.calibrate import initial_conditions
from rcmbench.cli import app
from rcmbench.config import load_scene
from rcmbench.report.claims import CLAIM_IDS
from rcmbench.robustness.best import RETRIES, conflicts, run_search, score_of, start_points
from rcmbench.robustness.sample import run_sample
from rcmbench.robustness.space import PARAMETERS, load_space, space_text
from rcmbench.sweep.pipeline import SweepFolderError

CASES = ("case1",)
TRIALS, BATCH = 6, 3


def _table(out):
    return pd.read_parquet(out / "trials.parquet").drop(columns=["wall_s"])


@pytest.fixture(scope="module")
def search(tmp_path_factory):
    out = tmp_path_factory.mktemp("best") / "one"
    return out, run_search(out, trials=TRIALS, seed=3, batch=BATCH, cases=CASES, workers=1)


claims = st.dictionaries(st.sampled_from(CLAIM_IDS), st.tuples(st.booleans(), st.floats(-5.0, 5.0)), min_size=1)


@settings(max_examples=200, deadline=None)
@given(claims, claims)
def test_one_more_claim_always_outweighs_any_margins(a, b):
    def as_claims(d):
        return {k: {"pass": p, "margin": abs(m) if p else -abs(m)} for k, (p, m) in d.items()}

    na, nb = sum(p for p, _ in a.values()), sum(p for p, _ in b.values())
    sa, sb = score_of(as_claims(a)), score_of(as_claims(b))
    if na > nb:
        assert sa > sb
    assert na - 0.5 < sa < na + 0.5


def test_a_search_writes_its_best_set_up_calibrated(search):
    out, res = search
    assert res["complete"] and sum(res["statuses"].values()) == TRIALS
    df = _table(out)
    assert list(df["sample"]) == [f"s{i:05d}" for i in range(TRIALS)]
    info = json.loads((out / "best.json").read_text())
    best = df.loc[df["score"].idxmax()]
    assert info["best"]["trial"] == best["sample"] and info["best"]["score"] == pytest.approx(best["score"])
    assert info["best"]["claims_passed"] == best["claims passed"]
    space = load_space()
    for k, (lo, hi) in space.parameters.items():
        assert lo <= info["best"]["parameters"][k] <= hi, k
    scene = load_scene(out / "best_scene.toml")
    assert all(c.ok for c in initial_conditions(scene)["checks"])  # the best trial's scene, calibrated again
    assert (out / "figures" / "search_progress.png").stat().st_size > 5000
    table = pd.read_csv(out / "conflicts.csv")
    assert list(table.columns)[:2] == ["claim", "other"] and list(table.columns)[-1] == "space"
    assert info["space_ranges"] == space_text(space) and (table["space"] == space_text(space)).all()  # over what


def test_the_trials_do_not_depend_on_workers_or_on_an_interruption(search, tmp_path):
    out, _ = search
    part = tmp_path / "extended"
    first = run_search(part, trials=4, seed=3, batch=BATCH, cases=CASES, workers=1)  # stopped after 4 of 6
    assert len(first["table"]) == 4
    again = run_search(part, trials=TRIALS, seed=3, batch=BATCH, cases=CASES, workers=2)
    assert again["counts"]["finished"] == TRIALS - 4
    pd.testing.assert_frame_equal(_table(part), _table(out))


def _kill_trial_1(spec):
    """Kills its worker on trial s00001 (as an OOM killer would): always, or once when a marker file is named."""
    import os

    marker = os.environ.get("RCMBENCH_TEST_KILL_ONCE")
    if spec.run_id == "s00001" and not (marker and os.path.exists(marker)):
        if marker:
            open(marker, "w").close()
        os._exit(1)
    return run_sample(spec)


def test_a_trial_whose_worker_dies_runs_again_and_never_scores_for_the_sampler(search, tmp_path, monkeypatch):
    out, _ = search
    lost = run_search(tmp_path / "a", trials=TRIALS, seed=3, batch=BATCH, cases=CASES, workers=2, run_fn=_kill_trial_1)
    assert lost["stopped_at"] == ["s00001"] and not lost["complete"]  # died 1 + RETRIES times: no batch asked after it
    assert list(lost["table"]["sample"]) == ["s00000", "s00001", "s00002"] and lost["statuses"]["worker_died"] == 1
    assert json.loads((tmp_path / "a" / "best.json").read_text())["stopped_at"] == ["s00001"]
    res = run_search(tmp_path / "a", trials=TRIALS, seed=3, batch=BATCH, cases=CASES, workers=2)  # resumed
    assert res["complete"] and res["stopped_at"] == [] and res["counts"]["finished"] == TRIALS - 2
    pd.testing.assert_frame_equal(_table(tmp_path / "a"), _table(out))  # the trials a clean search asks and scores

    assert RETRIES >= 1
    monkeypatch.setenv("RCMBENCH_TEST_KILL_ONCE", str(tmp_path / "killed"))
    once = run_search(tmp_path / "b", trials=TRIALS, seed=3, batch=BATCH, cases=CASES, workers=2, run_fn=_kill_trial_1)
    assert (tmp_path / "killed").exists() and once["complete"] and once["counts"]["finished"] == TRIALS  # counted once
    pd.testing.assert_frame_equal(_table(tmp_path / "b"), _table(out))


def test_a_search_on_dask_asks_and_scores_the_same_trials(search, tmp_path):
    from dask.distributed import Client, LocalCluster

    out, _ = search
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_search(tmp_path / "dask", trials=TRIALS, seed=3, batch=BATCH, cases=CASES, scheduler=client)
    pd.testing.assert_frame_equal(_table(tmp_path / "dask"), _table(out))


def test_another_seed_asks_other_trials_and_needs_restart_in_the_same_folder(search, tmp_path):
    out, _ = search
    with pytest.raises(SweepFolderError, match="restart"):
        run_search(out, trials=TRIALS, seed=4, batch=BATCH, cases=CASES, workers=1)
    other = tmp_path / "other"
    run_search(other, trials=BATCH + 1, seed=4, batch=BATCH, cases=CASES, workers=1)
    run_search(other, trials=2, seed=5, batch=BATCH, cases=CASES, workers=1, restart=True)
    df = _table(other)
    assert list(df["sample"]) == ["s00000", "s00001"]  # the other search's trials are gone
    assert not np.allclose(df["base_x [mm]"], _table(out)["base_x [mm]"].iloc[:2])


def test_the_warm_start_takes_the_best_samples_inside_the_space(tmp_path):
    space = load_space()
    cols = {k: f"{k} [{PARAMETERS[k]}]" for k in space.parameters}
    mid = {c: float(np.mean(space.parameters[k])) for k, c in cols.items()}
    rows = []
    for i, (status, n_pass, bx) in enumerate([("scored", 3, -300.0), ("scored", 5, -200.0), ("no_branch", 0, -250.0),
                                              ("scored", 9, -900.0), ("scored", 4, -150.0)]):
        row = {"sample": f"s{i:05d}", "status": status, **mid, cols["base_x"]: bx}
        row.update({f"{c} pass": float(j < n_pass) if status == "scored" else np.nan for j, c in enumerate(CLAIM_IDS)})
        rows.append(row)
    pd.DataFrame(rows).to_parquet(tmp_path / "samples.parquet")
    points = start_points(tmp_path, space, 2)
    assert [p["base_x"] for p in points] == [-200.0, -150.0]  # 9 claims but outside the space: left out
    assert isinstance(points[0]["ik_branch"], int)
    assert start_points(tmp_path / "none", space, 2) == []
    rows[4].update({f"{c} pass": float(j < 5) for j, c in enumerate(CLAIM_IDS)})
    for row, m in zip(rows, (0.9, 0.1, 0.0, 0.9, 0.4)):  # with margins: between equal counts, the wider margins
        row.update({f"{c} margin": m if row[f"{c} pass"] == 1.0 else -0.5 for c in CLAIM_IDS})
    pd.DataFrame(rows).to_parquet(tmp_path / "samples.parquet")
    assert [p["base_x"] for p in start_points(tmp_path, space, 3)] == [-150.0, -200.0, -300.0]


def test_conflicts_name_the_parameter_that_separates_two_claims():
    rng = np.random.default_rng(0)
    x, z = rng.uniform(0.0, 1.0, 400), rng.uniform(0.0, 1.0, 400)
    df = pd.DataFrame({"sample": range(400), "status": "scored", "base_x [mm]": x, "K_s [1/s]": z,
                       "C1.1 pass": (x > 0.6).astype(float), "C1.2 pass": (x < 0.4).astype(float),
                       "C1.3 pass": (z > 0.5).astype(float)})
    c = conflicts(df, ["C1.1"])
    first = c.iloc[0]
    assert first["other"] == "C1.2" and first["both_hold"] == 0 and first["parameter"] == "base_x [mm]"
    assert first["claim_mean"] > 0.6 > 0.4 > first["other_mean"]


def test_bad_options_are_refused_before_anything_runs(tmp_path):
    r = CliRunner().invoke(app, ["best-setup", "--out", str(tmp_path / "x"), "--robot", "nope"])
    assert r.exit_code == 2 and "--robot" in r.output and "ur5" in r.output
    assert not (tmp_path / "x").exists()


def test_the_report_says_what_the_search_found(search, tmp_path):
    import shutil

    from rcmbench.cases import bundled_cases
    from rcmbench.reproduce import reproduce
    from rcmbench.robustness.pipeline import run_robustness

    out, res = search
    rob = tmp_path / "rob"
    run_robustness(rob, samples=2, seed=7, cases=CASES, workers=1)
    shutil.copytree(out, rob / "best")
    reproduce(tmp_path / "rep", cases=[c for c in bundled_cases() if c.id == "case1"], replays=False, robustness=rob)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "### The best set-up found in that space" in md
    b = res["best"]
    assert f"Best: trial {b['trial']}, {b['claims_passed']} of {len(b['claims'])} claims" in md
    assert f"({TRIALS} trials, TPE seed 3" in md
    assert f"drawn from {space_text(load_space())})" in md  # the space it was searched over, named


def test_without_optuna_the_command_says_which_extra_to_install(tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "optuna" else real(name, *a))
    r = CliRunner().invoke(app, ["best-setup", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "rcmbench[search]" in r.output
