"""Sweeps: resumable, deterministic, the same on Dask as locally, errors recorded, bad files refused."""

import functools
import json
import shutil

import numpy as np
import pandas as pd
import pytest

from rcmbench.config import ConfigError
from rcmbench.registry import CONTROLLERS
from rcmbench.sweep.execute import execute, load_records, metrics_table, run_one
from rcmbench.sweep.pipeline import matrix_config, rerun, run_matrix, run_sweep
from rcmbench.sweep.spec import SweepConfig, expand, load_sweep, run_seed
from rcmbench.variants import RCM_VARIANTS

WALL_CLOCK = ["median_step_us"]

SWEEP = {
    "name": "t",
    "seed": 3,
    "repetitions": 2,
    "motions": ["line", "static_2dof"],
    "pairs": [{"rcm": "RCM 2", "controller": "qp1"}, {"rcm": "RCM 3", "controller": "pi2"}],
    "grid": {"image_noise_px": [0.0, 1.5], "trocar_error_mm": [0.0, 2.0]},
    "overrides": {"T": 1.0},
}


def cfg(**over) -> SweepConfig:
    d = json.loads(json.dumps(SWEEP))
    d.update(over)
    return SweepConfig.model_validate(d)


def table(out) -> pd.DataFrame:
    return metrics_table(load_records(out)).drop(columns=WALL_CLOCK).sort_values("run_id").reset_index(drop=True)


def test_expansion_and_seeds():
    specs = expand(cfg())
    assert len(specs) == 2 * 2 * 4 * 2
    assert len({s.run_id for s in specs}) == len(specs)
    assert len({s.seed for s in specs}) == len(specs)
    s = specs[5]
    assert s.seed == run_seed(3, s.run_id) == s.scenario["seed"]
    # a seed depends on the run alone, not on what else is in the sweep
    fewer = expand(cfg(motions=["static_2dof"]))
    same = {x.run_id: x.seed for x in specs}
    assert all(same[x.run_id] == x.seed for x in fewer)


def test_resume_after_interruption_gives_the_uninterrupted_table(tmp_path):
    full, parts = tmp_path / "full", tmp_path / "parts"
    run_sweep(cfg(), full, workers=1, plots=False)
    first = run_sweep(cfg(), parts, workers=1, max_runs=5, plots=False)
    assert first["counts"]["finished"] == 5 and not first["complete"]
    shutil.rmtree(parts / "runs" / sorted(p.name for p in (parts / "runs").iterdir())[0])  # a run lost in flight
    (parts / "runs" / "stale.tmp123").write_text("partial")  # a half-written file left behind
    second = run_sweep(cfg(), parts, workers=2, plots=False)
    assert second["complete"] and second["counts"]["skipped"] == 4
    a, b = table(full), table(parts)
    assert list(a["run_id"]) == list(b["run_id"]) and b["run_id"].is_unique
    pd.testing.assert_frame_equal(a, b)


def test_same_sweep_twice_gives_identical_metrics(tmp_path):
    run_sweep(cfg(), tmp_path / "a", workers=2, plots=False)
    run_sweep(cfg(), tmp_path / "b", workers=1, plots=False)
    pd.testing.assert_frame_equal(table(tmp_path / "a"), table(tmp_path / "b"))


def test_dask_path_gives_the_local_metrics(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    c = cfg(motions=["static_2dof"], repetitions=1)
    run_sweep(c, tmp_path / "local", workers=1, plots=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        # the address string, as `rcmbench sweep --scheduler tcp://HOST:8786` passes it
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        run_sweep(c, tmp_path / "dask", scheduler=cluster.scheduler_address, plots=False)
    pd.testing.assert_frame_equal(table(tmp_path / "local"), table(tmp_path / "dask"))


def _runner_that_raises_for_one_point(scenario):
    import rcmbench

    if scenario["perturbation"].get("trocar_error_mm") == 2.0 and scenario["name"].endswith("r1") and "line" in scenario["name"]:
        raise RuntimeError("boom")
    return rcmbench.run(scenario)


def test_a_run_that_raises_is_recorded_and_the_sweep_goes_on(tmp_path):
    run_fn = functools.partial(run_one, runner=_runner_that_raises_for_one_point)
    res = run_sweep(cfg(), tmp_path, workers=1, run_fn=run_fn, plots=False)
    df = res["metrics"]
    assert res["complete"] and len(df) == 32
    bad = df[df["status"] == "error"]
    assert len(bad) == 4 and (bad["error"] == "RuntimeError: boom").all()
    assert (df["status"] != "error").sum() == 28


def test_run_one_records_an_exception_instead_of_raising():
    spec = expand(cfg())[0]
    broken = type(spec)(**{**spec.__dict__, "scenario": {**spec.scenario, "T": -1.0}})
    rec = run_one(broken)
    assert rec["status"] == "error" and "T" in rec["error"]


def test_any_single_run_can_be_rerun_alone(tmp_path):
    c = cfg(motions=["static_2dof"], repetitions=1, traces=True)
    run_sweep(c, tmp_path, workers=2, plots=False)
    rid = [s.run_id for s in expand(c) if s.point == {"image_noise_px": 1.5, "trocar_error_mm": 2.0}][0]
    again = rerun(tmp_path, rid, expand(c)).trace
    saved = pd.read_parquet(tmp_path / "runs" / rid / "trace.parquet")
    pd.testing.assert_frame_equal(saved.drop(columns="solve_us"), again.drop(columns="solve_us"))


def test_summary_and_plots_are_written(tmp_path):
    res = run_sweep(cfg(repetitions=3), tmp_path, workers=2)
    s = pd.read_parquet(tmp_path / "summary.parquet")
    assert len(s) == 2 * 2 * 4
    for col in ("failure_rate", "peak_d_pivot_mm_median", "peak_d_pivot_mm_iqr", "peak_d_pivot_mm_worst"):
        assert col in s
    assert (tmp_path / "summary.csv").exists() and (tmp_path / "summary.md").read_text().startswith("| motion")
    assert {p.name for p in res["plots"]} >= {"peak_d_pivot_mm__image_noise_px.png", "peak_d_pivot_mm__trocar_error_mm.png"}
    # trocar error raises the pivot distance the patient feels
    g = s[(s["motion"] == "static_2dof") & (s["grid_image_noise_px"] == 0.0) & (s["pair"] == "RCM 2 / qp1")]
    assert g.loc[g["grid_trocar_error_mm"] == 2.0, "final_d_pivot_mm_median"].item() > 0.5
    assert g.loc[g["grid_trocar_error_mm"] == 0.0, "final_d_pivot_mm_median"].item() < 0.5
    index = pd.read_csv(tmp_path / "index.csv")
    assert list(index.columns) == ["case", "run", "path", "rcm", "controller", "status"] and len(index) == 48


@pytest.mark.parametrize(
    "change, field",
    [
        ({"motions": ["spiral"]}, "motions"),
        ({"pairs": [{"rcm": "RCM 9", "controller": "qp1"}]}, "pairs.0.rcm"),
        ({"grid": {"image_noise": [1.0]}}, "grid"),
        ({"grid": {"image_noise_px": []}}, "grid"),
        ({"repetitions": 0}, "repetitions"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_bad_sweep_files_name_the_field(tmp_path, change, field):
    import tomllib  # noqa: F401  (the file format)

    d = {**SWEEP, **change}
    path = tmp_path / "s.toml"
    path.write_text(_toml(d))
    with pytest.raises(ConfigError) as e:
        load_sweep(path)
    assert field in dict(e.value.problems), e.value.problems


def test_values_out_of_range_and_invalid_pairs_are_refused_before_running():
    with pytest.raises(ConfigError, match="image_noise_px"):
        expand(cfg(grid={"image_noise_px": [-1.0]}))
    with pytest.raises(ConfigError, match="ik"):
        expand(cfg(pairs=[{"rcm": "RCM 3", "controller": "ik"}]))


def _toml(d: dict) -> str:
    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif k == "pairs":
            continue
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    for p in d.get("pairs", []):
        lines.append("[[pairs]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in p.items()]
    for name, t in tables:
        lines.append(f"[{name}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"


def test_matrix_covers_every_valid_pair_and_draws_heatmaps(tmp_path):
    c = matrix_config(("line",))
    bundled = [p for p in c.pairs if p.controller in CONTROLLERS.bundled and p.rcm in RCM_VARIANTS]
    assert len(bundled) == 49  # 9 paper variants x 5 general laws, IK with RCM 2 (0), the VFI with QP 1-3
    res = run_matrix(tmp_path, ("static_2dof",), workers=2, overrides={"T": 0.5})
    df = res["metrics"]
    assert len(df) == len(c.pairs) and set(df["motion"]) == {"static_2dof"}
    for stem in ("metrics.parquet", "metrics.csv", "metrics.md"):
        assert (tmp_path / stem).exists()
    names = {p.name for p in res["heatmaps"]}
    assert names >= {f"heatmap_{m}.png" for m in ("peak_d_pivot_mm", "final_feature_error", "failed", "median_step_us")}
    assert np.isfinite(df["peak_d_pivot_mm"]).all()


def test_bundled_sweeps_expand():
    from rcmbench.config import bundled_names

    names = bundled_names("sweeps")
    assert {"image_noise", "trocar_error", "latency_dt"} <= set(names)
    for n in names:
        assert expand(load_sweep(n))


def _killer(spec):
    """Kills its worker process on one run (as an OOM killer or a crash would), once."""
    import os

    marker = os.environ["RCMBENCH_TEST_KILL_MARKER"]
    if spec.point == {"image_noise_px": 1.5, "trocar_error_mm": 2.0} and spec.repetition == 1 and spec.motion == "line":
        if not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)
    return run_one(spec)


def _kill_named(spec):
    """Kills its worker on the run named by RCMBENCH_TEST_KILL_ID, every time."""
    import os

    if spec.run_id == os.environ["RCMBENCH_TEST_KILL_ID"]:
        os._exit(1)
    return run_one(spec)


def test_a_pools_first_run_goes_to_a_worker_whose_death_costs_only_that_run(tmp_path, monkeypatch):
    specs = expand(cfg())[:3]
    monkeypatch.setenv("RCMBENCH_TEST_KILL_ID", specs[0].run_id)
    c = execute(specs, tmp_path, workers=2, run_fn=_kill_named)  # the pool's first run: it runs alone, on a worker
    recs = {r["run_id"]: r["status"] for r in load_records(tmp_path)}
    assert c["finished"] == 3 and recs == {specs[0].run_id: "worker_died", specs[1].run_id: "completed",
                                           specs[2].run_id: "completed"}


def test_a_killed_worker_costs_only_its_run_which_is_recorded_and_retried_on_resume(tmp_path, monkeypatch):
    monkeypatch.setenv("RCMBENCH_TEST_KILL_MARKER", str(tmp_path / "killed"))
    first = run_sweep(cfg(), tmp_path / "out", workers=2, run_fn=_killer, plots=False)  # no exception: the sweep goes on
    df = first["metrics"]
    assert len(df) == 32 and first["complete"]
    lost = df[df["status"] == "worker_died"]
    assert len(lost) == 1 and lost["run_id"].iloc[0].endswith("r1") and "died" in lost["error"].iloc[0]
    assert (df.drop(lost.index)["status"] == "completed").all()
    assert first["summary"]["failure_rate"].max() > 0  # counted as a failure, never as a success
    res = run_sweep(cfg(), tmp_path / "out", workers=2, plots=False)
    assert res["counts"]["skipped"] == 31 and res["counts"]["finished"] == 1  # only the lost run again
    run_sweep(cfg(), tmp_path / "ref", workers=1, plots=False)
    pd.testing.assert_frame_equal(table(tmp_path / "out"), table(tmp_path / "ref"))


def test_every_grid_key_has_an_axis_label_with_its_unit():
    from rcmbench.sweep.spec import GRID_KEYS
    from rcmbench.sweep.summary import GRID_LABELS

    assert set(GRID_KEYS) == set(GRID_LABELS)
    assert all("[" in v and "]" in v for v in GRID_LABELS.values())


def test_heatmaps_share_one_colour_scale_per_metric():
    from matplotlib.colors import LogNorm

    from rcmbench.sweep.summary import HEATMAPS, heatmap_norm

    d = heatmap_norm("peak_d_pivot_mm", np.array([0.01, 0.3, 25.0, np.nan]))
    assert isinstance(d, LogNorm) and (d.vmin, d.vmax) == (0.01, 25.0)
    f = heatmap_norm("failed", np.zeros(5))  # all completed: still 0-1, so zero stays white
    assert (f.vmin, f.vmax) == (0.0, 1.0) and f(0.0) == 0.0
    e = heatmap_norm("final_feature_error", np.array([0.5, 0.52]))  # a 4 % spread is not the whole range
    assert (e.vmin, e.vmax) == (0.0, 1.0)
    t = heatmap_norm("median_step_us", np.array([10.0, 10.4]))
    assert (t.vmin, t.vmax) == (0.0, 10.4)
    assert all("[" not in label and "(" in label for label, _ in HEATMAPS.values())  # units in words


def test_heatmap_cells_are_labelled_only_where_the_value_fits():
    import matplotlib.pyplot as plt

    from rcmbench.sweep.summary import _labels_fit

    M = np.array([[0.123, 25.0], [3.5, np.nan]])
    fig, ax = plt.subplots(figsize=(4, 3))
    assert _labels_fit(ax, M)  # two by two cells on a 4 x 3 inch panel
    assert not _labels_fit(ax, np.full((60, 60), 0.123))  # 60 x 60 cells: ~4 pt each, too small
    plt.close(fig)


def _matrix_metrics(motions=("line", "helix", "figure8")) -> pd.DataFrame:
    """A metrics table of the full matrix's size (every bundled pair on each motion), values spread
    over decades as a matrix's are."""
    pairs = [p for p in matrix_config(("line",)).pairs if p.controller in CONTROLLERS.bundled and p.rcm in RCM_VARIANTS]
    rng = np.random.default_rng(0)
    rows = []
    for m in motions:
        for p in pairs:
            rows.append({"motion": m, "pair": f"{p.rcm} / {p.controller}", "status": "completed",
                         "peak_d_pivot_mm": 10 ** rng.uniform(-3, 2), "median_step_us": rng.uniform(5, 60),
                         **{f"final_abs_feature_error_{f}": rng.uniform(0, 5) for f in ("u_px", "v_px", "s3_mm", "alpha_deg")}})
    return pd.DataFrame(rows)


def test_heatmaps_of_the_full_matrix_label_their_cells_at_the_minimum_font_size(tmp_path, monkeypatch):
    from rcmbench.report.figures import FONT_PT
    from rcmbench.sweep.summary import matrix_heatmaps
    from tests.report.figure_checks import catch, small_texts

    figs = catch(monkeypatch, "rcmbench.sweep.summary")
    matrix_heatmaps(_matrix_metrics(), tmp_path)
    assert set(figs) == {f"heatmap_{m}" for m in ("peak_d_pivot_mm", "final_feature_error", "failed", "median_step_us")}
    for name, fig in figs.items():
        assert not small_texts(fig), (name, small_texts(fig)[:3])
        cells = [t for ax in fig.axes for t in ax.texts]
        assert len(cells) == 3 * 49 and all(t.get_fontsize() >= FONT_PT for t in cells), name  # every cell labelled


def test_sweep_plots_write_no_text_below_the_minimum_size(tmp_path, monkeypatch):
    from rcmbench.sweep.summary import summarize, sweep_plots
    from tests.report.figure_checks import catch, small_texts

    df = _matrix_metrics(("line", "static_2dof")).iloc[::10].copy()
    df = pd.concat([df.assign(grid_image_noise_px=v, peak_d_pivot_mm=df["peak_d_pivot_mm"] * (1 + v)) for v in (0.0, 1.0, 2.0)])
    figs = catch(monkeypatch, "rcmbench.sweep.summary")
    sweep_plots(summarize(df), tmp_path)
    assert "peak_d_pivot_mm__image_noise_px" in figs
    for name, fig in figs.items():
        assert not small_texts(fig), (name, small_texts(fig)[:3])
