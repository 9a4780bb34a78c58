"""A sweep end to end: expand, execute (resumable), then tables and plots from every saved run."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from rcmbench.config import ConfigError, validate_scenario
from rcmbench.motions import MOTIONS, motion_scenario
from rcmbench.registry import CONTROLLERS
from rcmbench.sweep.execute import execute, load_records, metrics_table, run_one
from rcmbench.sweep.spec import PairSpec, SweepConfig, expand
from rcmbench.sweep.summary import matrix_heatmaps, summarize, sweep_plots, write_tables
from rcmbench.variants import RCM_VARIANTS

MATRIX_MOTIONS = ("line", "helix", "static_2dof", "figure8", "step")


def run_sweep(cfg: SweepConfig, out: Path, workers: int | None = None, scheduler=None, progress=None,
              max_runs: int | None = None, run_fn=run_one, plots: bool = True, specs=None) -> dict:
    """``specs``: ``expand(cfg)`` when the caller has it already (every scenario validated once)."""
    out = Path(out)
    specs = expand(cfg) if specs is None else specs
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps(cfg.model_dump(mode="json"), indent=2) + "\n")
    counts = execute(specs, out, workers=workers, scheduler=scheduler, progress=progress, max_runs=max_runs, run_fn=run_fn)
    ids = {s.run_id for s in specs}
    records = [r for r in load_records(out) if r["run_id"] in ids]
    df = metrics_table(records)
    result = {"counts": counts, "metrics": df, "complete": len(records) == len(specs)}
    write_tables(df, out, "metrics")
    pd.DataFrame({
        "case": cfg.name, "run": df["run_id"], "path": "runs/" + df["run_id"],
        "rcm": [r["scenario"]["rcm"]["model"] for r in records],
        "controller": [r["scenario"]["controller"]["name"] for r in records], "status": df["status"],
    }).to_csv(out / "index.csv", index=False)
    summary = summarize(df)
    write_tables(summary, out, "summary")
    result["summary"] = summary
    if plots and cfg.grid:
        result["plots"] = sweep_plots(summary, out / "plots")
    return result


def matrix_config(motions=MATRIX_MOTIONS, name: str = "matrix", overrides: dict | None = None) -> SweepConfig:
    """Every valid (RCM variant, controller) pair on each motion, nominal world, one repetition."""
    pairs = []
    for label, rcm in RCM_VARIANTS.items():
        for ctrl in CONTROLLERS:
            try:
                validate_scenario(motion_scenario("line", rcm, ctrl))
            except ConfigError:
                continue
            pairs.append(PairSpec(rcm=label, controller=ctrl))
    bad = [m for m in motions if m not in MOTIONS]
    if bad:
        raise ConfigError("matrix", [("motions", f"unknown motion(s) {bad}; allowed: {', '.join(MOTIONS)}")])
    return SweepConfig(name=name, motions=list(motions), pairs=pairs, overrides=overrides or {})


def run_matrix(out: Path, motions=MATRIX_MOTIONS, workers: int | None = None, scheduler=None, progress=None,
               overrides: dict | None = None, specs=None) -> dict:
    res = run_sweep(matrix_config(motions, overrides=overrides), out, workers, scheduler, progress, plots=False, specs=specs)
    res["heatmaps"] = matrix_heatmaps(res["metrics"], Path(out) / "heatmaps", list(motions))
    return res


def rerun(out: Path, run_id: str):
    """Run one saved sweep run again, alone, from its recorded scenario (same seed, same trace)."""
    from rcmbench.api import run

    rec = json.loads((Path(out) / "runs" / run_id / "run.json").read_text())
    return run(rec["scenario"])
