"""Running a sweep: locally on a process pool, or on a Dask cluster, resumable.

Each finished run is written at once and atomically (``runs/<run_id>/run.json``, and its
``trace.parquet`` when traces are kept), by the process that started the sweep. Running the same
command again skips every run whose ``run.json`` exists, so an interruption (Ctrl-C, a killed
worker, a crashed machine) costs at most the runs in flight. A run that raises is recorded with
its error (status ``error``) and the sweep goes on.
"""

from __future__ import annotations

import json
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable, Iterable

import pandas as pd

from rcmbench.api import json_safe
from rcmbench.sweep.spec import RunSpec


def run_one(spec: RunSpec, runner: Callable | None = None) -> dict:
    """Run one sweep run; never raises. Returns a record (and the trace as Parquet bytes when asked).

    ``runner`` (default ``rcmbench.run``) maps a scenario to a Result.
    """
    from rcmbench.api import run

    run = runner or run
    record = {"run_id": spec.run_id, "motion": spec.motion, "pair": spec.pair, "point": spec.point,
              "repetition": spec.repetition, "seed": spec.seed, "scenario": spec.scenario}
    t0 = time.perf_counter()
    try:
        result = run(spec.scenario)
        record.update(status=result.termination.reason, error=None, metrics=result.metrics)
        if spec.traces:
            import io

            buf = io.BytesIO()
            result.trace.to_parquet(buf, index=False)
            record["_trace"] = buf.getvalue()
    except Exception as e:  # recorded, never fatal to the sweep
        record.update(status="error", error="".join(traceback.format_exception_only(type(e), e)).strip(), metrics={})
    record["wall_s"] = time.perf_counter() - t0
    return record


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def persist(out: Path, record: dict) -> None:
    """Write one finished run: the trace first, then run.json (whose presence marks the run done)."""
    run_dir = out / "runs" / record["run_id"]
    trace = record.pop("_trace", None)
    if trace is not None:
        _atomic_write(run_dir / "trace.parquet", trace)
    _atomic_write(run_dir / "run.json", (json.dumps(json_safe(record), indent=1) + "\n").encode())


def done_ids(out: Path) -> set[str]:
    runs = out / "runs"
    return {p.parent.name for p in runs.glob("*/run.json")} if runs.exists() else set()


def pending(specs: list[RunSpec], out: Path) -> list[RunSpec]:
    done = done_ids(out)
    return [s for s in specs if s.run_id not in done]


def execute(
    specs: list[RunSpec],
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[dict], None] | None = None,
    max_runs: int | None = None,
    run_fn: Callable[[RunSpec], dict] = run_one,
) -> dict:
    """Run every pending spec; returns counts. ``max_runs`` stops after that many (for tests).

    ``workers``: processes of the local pool (default: all cores; 1 runs in this process).
    ``scheduler``: a Dask scheduler address (``tcp://host:8786``) or a ``dask.distributed.Client``.
    """
    out = Path(out)
    todo = pending(specs, out)
    skipped = len(specs) - len(todo)
    if max_runs is not None:
        todo = todo[:max_runs]
    finished = 0

    def take(record: dict) -> None:
        nonlocal finished
        persist(out, record)
        finished += 1
        if progress:
            progress(record)

    if scheduler is not None:
        _execute_dask(todo, scheduler, run_fn, take)
    elif (workers or os.cpu_count() or 1) == 1:
        for spec in todo:
            take(run_fn(spec))
    else:
        _execute_pool(todo, workers or os.cpu_count() or 1, run_fn, take)
    return {"total": len(specs), "skipped": skipped, "finished": finished}


def _execute_pool(todo, workers, run_fn, take) -> None:
    if not todo:
        return
    # the first run in this process: it compiles the kernels once and caches them for the workers
    take(run_fn(todo[0]))
    ex = ProcessPoolExecutor(max_workers=workers)
    try:
        futures = [ex.submit(run_fn, s) for s in todo[1:]]
        for fut in as_completed(futures):
            take(fut.result())
    except BrokenProcessPool as e:
        raise RuntimeError("a worker process died; finished runs are saved, run the same command to resume") from e
    finally:
        ex.shutdown(wait=False, cancel_futures=True)


def _execute_dask(todo, scheduler, run_fn, take) -> None:
    from dask.distributed import Client, as_completed as dask_completed

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = client.map(run_fn, todo, pure=False)
        for fut in dask_completed(futures):
            take(fut.result())
    finally:
        if client is not scheduler:
            client.close()


def load_records(out: Path) -> list[dict]:
    recs = [json.loads(p.read_text()) for p in sorted((Path(out) / "runs").glob("*/run.json"))]
    return sorted(recs, key=lambda r: r["run_id"])


def metrics_table(records: Iterable[dict]) -> pd.DataFrame:
    """One row per run: identity, grid point, status, every metric (tidy)."""
    rows = []
    for r in records:
        row = {"run_id": r["run_id"], "motion": r["motion"], "pair": r["pair"], "repetition": r["repetition"],
               "seed": r["seed"], "status": r["status"], "error": r["error"]}
        row.update({f"grid_{k}": v for k, v in r["point"].items()})
        row.update(r["metrics"] or {})
        rows.append(row)
    return pd.DataFrame(rows)


__all__ = ["execute", "run_one", "persist", "load_records", "metrics_table", "pending"]
