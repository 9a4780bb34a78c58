"""`rcmbench robustness`: a design over the space, every sample run (resumable, on a local pool or
Dask, like a sweep), and its tables and figures.

Writes into ``out``: ``runs/<sample>/run.json`` (one per sample, as a sweep's runs),
``samples.parquet`` (parameters, residuals, each claim's pass and measured text),
``claims_robustness.csv`` (claim, holds fraction, 95 % interval, samples, decisive parameters,
each parameter's first-order index S with its 95 % bootstrap interval),
``robustness.json`` (how it was made: space, N, seed, cases, counts per status) and ``figures/``.
"""

from __future__ import annotations

import json
from pathlib import Path

from rcmbench.outputs import write_file, write_marker, write_with
from rcmbench.robustness.sample import run_sample, sample_spec
from rcmbench.robustness.space import INTEGER, design, load_space, space_text
from rcmbench.robustness.summary import claims_table, figures, samples_table, status_counts
from rcmbench.sweep.execute import execute, load_records
from rcmbench.sweep.pipeline import enter_folder, prepare_folder, sweep_lock
from rcmbench.sweep.spec import sweep_hash

ALL_CASES = ("case1", "case2", "case3", "case4a", "case4b", "case5")


def design_name(space, robot: str) -> str:
    """The design scene of ``space`` for ``robot`` (``paper_design``, ``paper_design_panda``, ...)."""
    return space.design if robot == "ur5" else f"{space.design}_{robot}"


def specs_for(n: int, seed: int, space_path=None, robot: str = "ur5", cases=ALL_CASES) -> list:
    space = load_space(space_path)
    points = design(space, n, seed)
    return [sample_spec(i, {k: (int(v) if k in INTEGER else float(v)) for k, v in row.items()}, seed, design_name(space, robot),
                        tuple(cases)) for i, row in enumerate(points.to_dict("records"))]


def run_robustness(out: Path, samples: int = 2000, seed: int = 0, space_path=None, robot: str = "ur5",
                   cases=ALL_CASES, workers: int | None = None, scheduler=None, progress=None,
                   max_runs: int | None = None, restart: bool = False, command: str = "") -> dict:
    out = Path(out)
    specs = specs_for(samples, seed, space_path, robot, cases)
    digest = prepare_folder(out, specs, restart)
    with sweep_lock(out):
        enter_folder(out, specs, restart, digest)
        meta = {"hash": sweep_hash(specs), "runs": len(specs), "robustness": {
            "samples": samples, "seed": seed, "robot": robot, "cases": list(cases),
            "space": str(space_path or "paper_space (bundled)"), "space_ranges": space_text(load_space(space_path)),
            "command": command}}
        write_file(out / "sweep.json", json.dumps(meta, indent=2) + "\n")
        write_marker(out, "robustness")
        counts = execute(specs, out, workers=workers, scheduler=scheduler, progress=progress, max_runs=max_runs,
                         run_fn=run_sample)
        records = load_records(out, [s.run_id for s in specs])
        df = samples_table(records)
        claims = claims_table(df)
        statuses = status_counts(df)
        write_with(out / "samples.parquet", lambda p: df.to_parquet(p, index=False))
        write_file(out / "claims_robustness.csv", claims.to_csv(index=False))
        write_file(out / "robustness.json", json.dumps({**meta["robustness"], "statuses": statuses,
                                                         "complete": len(records) == len(specs)}, indent=2) + "\n")
        paths = figures(df, claims, out / "figures")
    return {"counts": counts, "samples": df, "claims": claims, "statuses": statuses, "figures": paths,
            "complete": len(records) == len(specs)}
