"""Running a sweep: locally on a process pool, or on a Dask cluster, resumable.

Each finished run is written at once, by the process that started the sweep, as one atomic
folder ``runs/<run_id>/`` (``run.json``, and ``trace.parquet`` when traces are kept; see
:func:`rcmbench.outputs.write_folder`). Running the same command again skips every run whose
``run.json`` is there, so an interruption (Ctrl-C, a killed process, a crashed machine) costs at
most the runs in flight. A run that raises is recorded with its error (status ``error``) and the
sweep goes on. A worker process that dies (killed, out of memory, a crash in compiled code) costs
only the run it held: that run is recorded as ``worker_died`` and run again on resume, and a new
worker takes its place. Local workers exit when the process that started them is gone.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
import traceback
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Callable, Iterable

import pandas as pd

from rcmbench.api import json_safe
from rcmbench.outputs import write_folder
from rcmbench.sweep.spec import RunSpec

RETRY_STATUSES = ("worker_died",)  # recorded, counted as failed, and run again on resume
SCHEDULER_TIMEOUT_S = 5.0


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached."""


def run_one(spec: RunSpec, runner: Callable | None = None) -> dict:
    """Run one sweep run; never raises. Returns a record (and the trace as Parquet bytes when asked).

    The record is the run's ``run.json`` (:meth:`rcmbench.api.Result.run_record`) plus the sweep's
    keys: ``run_id``, ``motion``, ``pair``, ``point``, ``repetition``, ``seed``, ``scenario``,
    ``status``, ``error``, ``wall_s``. ``runner`` (default ``rcmbench.run``) maps a scenario to a Result.
    """
    from rcmbench.api import run

    run = runner or run
    record = {"run_id": spec.run_id, "motion": spec.motion, "pair": spec.pair, "point": spec.point,
              "repetition": spec.repetition, "seed": spec.seed, "scenario": spec.scenario}
    t0 = time.perf_counter()
    try:
        result = run(spec.scenario)
        record = {**result.run_record(), **record}
        record.update(status=result.termination.reason, error=None, metrics=result.metrics)
        if spec.traces:
            import io

            buf = io.BytesIO()
            result.write_trace(buf)
            record["_trace"] = buf.getvalue()
    except Exception as e:  # recorded, never fatal to the sweep
        record.update(status="error", error="".join(traceback.format_exception_only(type(e), e)).strip(), metrics={})
    record["wall_s"] = time.perf_counter() - t0
    return record


def failed_record(spec: RunSpec, status: str, error: str) -> dict:
    """The record of a run that produced no result (its worker died, its task was lost)."""
    return {"run_id": spec.run_id, "motion": spec.motion, "pair": spec.pair, "point": spec.point,
            "repetition": spec.repetition, "seed": spec.seed, "scenario": spec.scenario, "status": status,
            "error": error, "metrics": {}, "wall_s": float("nan")}


def persist(out: Path, record: dict) -> None:
    """Write one finished run as one atomic folder (its run.json marks the run done)."""
    trace = record.pop("_trace", None)

    def fill(folder: Path) -> None:
        if trace is not None:
            (folder / "trace.parquet").write_bytes(trace)
        (folder / "run.json").write_text(json.dumps(json_safe(record), indent=1) + "\n")

    write_folder(out / "runs" / record["run_id"], fill)


def read_record(path: Path) -> dict | None:
    """A saved run.json, or None when it is unreadable (then the run counts as not done)."""
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) and "run_id" in rec and "status" in rec else None


def done_ids(out: Path) -> set[str]:
    """Ids of the runs saved in ``out/runs`` that need not run again."""
    runs = Path(out) / "runs"
    if not runs.is_dir():
        return set()
    done = set()
    for d in runs.iterdir():
        if d.name.startswith("."):  # a temporary folder of a write in flight
            continue
        rec = read_record(d / "run.json")
        if rec is not None and rec["status"] not in RETRY_STATUSES:
            done.add(d.name)
    return done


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
    runner: "Runner | None" = None,
) -> dict:
    """Run every pending spec; returns counts. ``max_runs`` stops after that many (for tests).

    ``workers``: processes of the local pool (default: all cores; 1 runs in this process).
    ``scheduler``: a Dask scheduler address (``tcp://host:8786``) or a ``dask.distributed.Client``.
    ``runner``: a :func:`runner` kept open across calls (its workers stay up between batches).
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

    if runner is not None:
        runner.run(todo, run_fn, take)
    else:
        with open_runner(workers, scheduler) as r:
            r.run(todo, run_fn, take)
    return {"total": len(specs), "skipped": skipped, "finished": finished}


class Runner:
    """Runs specs and hands each record to ``take`` as it finishes (in this process, on a local pool,
    or on Dask)."""

    def run(self, todo: list[RunSpec], run_fn: Callable[[RunSpec], dict], take: Callable[[dict], None]) -> None:
        for spec in todo:
            take(run_fn(spec))

    def close(self) -> None:
        pass


@contextlib.contextmanager
def open_runner(workers: int | None = None, scheduler=None):
    """The runner for ``workers`` local processes or a Dask ``scheduler``, closed on exit."""
    if scheduler is not None:
        r: Runner = DaskRunner(scheduler)
    elif (workers or os.cpu_count() or 1) == 1:
        r = Runner()
    else:
        r = PoolRunner(workers or os.cpu_count() or 1)
    try:
        yield r
    finally:
        r.close()


def _exit_with_parent(parent: int, stop) -> None:
    """Pool worker initializer: end this worker as soon as the process that started it is gone or sets
    ``stop`` (an interrupted sweep: the worker's run is dropped, the parent writes every result), and
    leave Ctrl-C to the parent. A terminal's Ctrl-C reaches the whole process group: a worker that took
    it mid-run handed it back as the run's result, or died with a traceback; and an executor shut down
    while interrupted could leave a worker waiting for work while its parent waited for it to exit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent and not stop.wait(0.5):
            pass
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="rcmbench-parent-watch").start()


@contextlib.contextmanager
def _forked():
    """Ctrl-C held back while a process may be forked (an executor's first submit, multiprocessing's
    resource tracker): Python runs its SIGINT handler in the main thread, also inside the at-fork hooks,
    where it drops the KeyboardInterrupt, and a worker forked then would take it before its initializer
    ignores it. A Ctrl-C meanwhile is raised once the fork is done."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if previous in (signal.default_int_handler, signal.SIG_DFL):
                raise KeyboardInterrupt
            if callable(previous):
                previous(signal.SIGINT, None)


def _worker(stop) -> ProcessPoolExecutor:
    """One worker process of its own: its death breaks only its own executor, so the run it held is known.
    (Its queues may start multiprocessing's resource tracker, a fork: under :func:`_forked` too.)"""
    with _forked():
        return ProcessPoolExecutor(max_workers=1, initializer=_exit_with_parent, initargs=(os.getpid(), stop))


class PoolRunner(Runner):
    """Local worker processes, one executor each (kept between calls of :meth:`run`)."""

    def __init__(self, workers: int):
        import multiprocessing

        self.workers = workers
        self.pool: list[ProcessPoolExecutor] = []
        with _forked():  # the event's semaphore may start multiprocessing's resource tracker (a fork)
            self.stop = multiprocessing.Event()  # set when interrupted: every worker exits at once

    def run(self, todo, run_fn, take) -> None:
        if not todo:
            return
        queue = deque(todo)
        # a new pool's first run goes alone, on a worker (a crash there costs that run only): it compiles the
        # kernels once and caches them, and the other workers load them instead of compiling them each
        warm = not self.pool
        if warm:
            self.pool = [_worker(self.stop) for _ in range(self.workers)]
        pool = self.pool
        running: dict = {}  # future -> (worker index, spec)

        def submit(i: int) -> None:
            if queue:
                spec = queue.popleft()
                with _forked():
                    running[pool[i].submit(run_fn, spec)] = (i, spec)

        try:
            for i in range(1 if warm else len(pool)):
                submit(i)
            while running:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    i, spec = running.pop(fut)
                    try:
                        record = fut.result()
                    except BrokenProcessPool:
                        record = failed_record(spec, "worker_died", "the worker process died during this run (killed or "
                                                                    "crashed); it runs again when the sweep is resumed")
                        pool[i].shutdown(wait=False, cancel_futures=True)
                        pool[i] = _worker(self.stop)
                    except Exception as e:  # e.g. a record that cannot be pickled back
                        record = failed_record(spec, "error", "".join(traceback.format_exception_only(type(e), e)).strip())
                    take(record)
                    submit(i)
                    if warm:  # the kernels are cached now: every other worker starts
                        warm = False
                        for j in range(1, len(pool)):
                            submit(j)
        except BaseException:  # interrupted (or broken): the workers go now, mid-run or idle, and are waited for
            self.stop.set()
            self.close(wait=True)
            raise

    def close(self, wait: bool = False) -> None:
        """Shut the workers down (``wait``: until they are gone, so nothing of the pool is left for the
        interpreter's exit to race with)."""
        for ex in self.pool:
            ex.shutdown(wait=wait, cancel_futures=True)
        self.pool = []


def connect(scheduler):
    """A ``dask.distributed.Client`` for an address (SchedulerError within a few seconds if unreachable)."""
    from dask.distributed import Client

    if isinstance(scheduler, Client):
        return scheduler
    try:
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as e:
        raise SchedulerError(f"cannot reach the Dask scheduler at {scheduler} within {SCHEDULER_TIMEOUT_S:g} s "
                             f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else 'no answer'})") from None


class DaskRunner(Runner):
    """The tasks of a Dask cluster (a client connected once, closed with the runner unless it was given)."""

    def __init__(self, scheduler):
        self.scheduler = scheduler
        self.client = connect(scheduler)

    def run(self, todo, run_fn, take) -> None:
        from dask.distributed import as_completed as dask_completed

        futures = self.client.map(run_fn, todo, pure=False)
        spec_of = {f.key: s for f, s in zip(futures, todo)}
        for fut in dask_completed(futures):
            try:
                record = fut.result()
            except Exception as e:  # KilledWorker: the task's workers kept dying; CancelledError, ...
                record = failed_record(spec_of[fut.key], "worker_died", f"lost on the cluster ({type(e).__name__}: {e}); "
                                                                        "it runs again when the sweep is resumed")
            take(record)

    def close(self) -> None:
        if self.client is not self.scheduler:
            with contextlib.suppress(Exception):
                self.client.close()


def load_records(out: Path, ids: Iterable[str] | None = None) -> list[dict]:
    """The saved records (of ``ids`` when given), by run id; unreadable ones are left out."""
    runs = Path(out) / "runs"
    names = sorted(ids) if ids is not None else sorted(d.name for d in runs.iterdir() if not d.name.startswith(".")) \
        if runs.is_dir() else []
    recs = [read_record(runs / n / "run.json") for n in names]
    return sorted((r for r in recs if r is not None), key=lambda r: r["run_id"])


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


__all__ = ["Runner", "SchedulerError", "execute", "load_records", "metrics_table", "open_runner", "pending", "persist", "run_one"]
