"""Running a sweep: locally on a process pool, or on a Dask cluster, resumable.

Each finished run is written at once, by the process that started the sweep, as one atomic
folder ``runs/<run_id>/`` (``run.json``, and ``trace.parquet`` when traces are kept; see
:func:`rcmbench.outputs.write_folder`). Running the same command again skips every run whose
saved folder is sound (:mod:`rcmbench.sweep.resume`: a damaged one runs again), so an interruption (Ctrl-C, a killed process, a crashed machine) costs at
most the runs in flight. A run that raises is recorded with its error (status ``error``) and the
sweep goes on. A worker process that dies (killed, out of memory, a crash in compiled code) costs
only the run it held: that run is recorded as ``worker_died`` and run again on resume, and a new
worker takes its place. Local workers exit when the process that started them is gone. A local worker
whose run is still going :data:`KILL_GRACE_S` past its ``termination.max_wall_s`` (its own clock could
not end it: compiled code that never returns) is killed, and the run recorded ``wall_time_exceeded``
without a trace (not run again on resume: it would hang again).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import json
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from multiprocessing import connection
from multiprocessing.reduction import ForkingPickler
from pathlib import Path
from typing import Callable, Iterable

import pandas as pd

from rcmbench.api import json_safe
from rcmbench.outputs import write_folder
from rcmbench.sim.wall_clock import KILL_GRACE_S, overdue
from rcmbench.sweep.resume import Survey, survey
from rcmbench.sweep.spec import RunSpec

RETRY_STATUSES = ("worker_died",)  # recorded, counted as failed, and run again on resume
SCHEDULER_TIMEOUT_S = 5.0
PARENT_POLL_S = 0.2  # a worker notices its parent's death within this [s]
STOP_S = 5.0  # a worker asked to exit, then killed, is waited for at most this long, each time [s]
WAIT_S = 1.0  # the pool's wait on its workers' pipes and processes wakes at least this often [s]
MAX_EMPTY_DEATHS = 10  # per worker: more deaths in a row before any run ends is an error, not a loss
WORKER_DIED = "the worker process died during this run (killed or crashed); it runs again when the sweep is resumed"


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


def overdue_record(spec: RunSpec) -> dict:
    """The record of a run whose worker was killed :data:`KILL_GRACE_S` past its max_wall_s."""
    rec = failed_record(spec, "wall_time_exceeded",
                        f"the run {overdue(spec.scenario['termination']['max_wall_s'])}: its worker was killed, "
                        "without a trace")
    rec["no_trace"] = True
    return rec


def persist(out: Path, record: dict) -> None:
    """Write one finished run as one atomic folder (its run.json marks the run done)."""
    trace = record.pop("_trace", None)
    if trace is not None:  # the trace's fingerprint: resume knows this run's trace from any other file
        record["trace_sha256"] = hashlib.sha256(trace).hexdigest()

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


def pending(specs: list[RunSpec], out: Path, found: Survey | None = None) -> list[RunSpec]:
    """The specs to run: every one without a sound saved run (:func:`rcmbench.sweep.resume.survey`:
    missing, damaged, or of a status run again on resume); ``found``: the survey, when made already."""
    done = (found or survey(specs, out)).done(RETRY_STATUSES)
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
    found: Survey | None = None,
) -> dict:
    """Run every pending spec; returns counts. ``max_runs`` stops after that many (for tests).

    ``workers``: processes of the local pool (default: all cores; 1 runs in this process).
    ``scheduler``: a Dask scheduler address (``tcp://host:8786``) or a ``dask.distributed.Client``.
    ``runner``: a :func:`runner` kept open across calls (its workers stay up between batches).
    ``found``: the folder's :func:`~rcmbench.sweep.resume.survey`, when the caller has made it.
    """
    out = Path(out)
    todo = pending(specs, out, found)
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


def _watch_parent(parent: int) -> None:
    """End this worker (``os._exit``) within :data:`PARENT_POLL_S` of its parent's death: it polls
    ``os.getppid()``, which takes no lock a killed process could hold."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def _die_with_parent(parent: int) -> None:
    """Linux: the kernel kills this worker when its parent dies (``PR_SET_PDEATHSIG``), even mid-way
    through compiled code that holds the GIL; elsewhere :func:`_watch_parent` alone does it. (The
    signal follows the thread that forked: asked only of workers forked by the main thread.)"""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)


def _serve(conn, parent: int, inherited: list, main_thread: bool) -> None:
    """A pool worker's loop: receive ``(run_fn, spec)``, send back ``run_fn(spec)``'s record, until
    told to stop (``None``), the pipe closes or the parent is gone. Ctrl-C is left to the parent (a
    terminal's reaches the whole process group; a worker that took it mid-run handed it back as the
    run's result, or died with a traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for c in inherited:  # the other workers' pipe ends, copied by the fork: each worker holds only its own
        with contextlib.suppress(OSError):
            c.close()
    if main_thread:
        _die_with_parent(parent)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="rcmbench-parent-watch").start()
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            os._exit(0)
        if task is None:
            os._exit(0)
        run_fn, spec = task
        try:
            record = run_fn(spec)
        except BaseException as e:  # run_one never raises; another run_fn might
            record = failed_record(spec, "error", _one_line(e))
        try:
            conn.send(record)  # pickled first, then written: an unpicklable record writes nothing
        except (EOFError, OSError):
            os._exit(0)
        except Exception as e:
            conn.send(failed_record(spec, "error", f"its record could not be sent back ({_one_line(e)})"))


def _has_message(conn) -> bool:
    """Whether something waits to be read on ``conn`` (a record that came in since the last wait: read
    on the next pass, never killed for); a broken pipe counts, its worker's end is read there too."""
    try:
        return conn.poll(0)
    except (EOFError, OSError):
        return True


def _one_line(e: BaseException) -> str:
    return "".join(traceback.format_exception_only(type(e), e)).strip()


@contextlib.contextmanager
def _forked():
    """Ctrl-C held back while a worker is forked: Python runs its SIGINT handler in the main thread,
    also inside the at-fork hooks, where it drops the KeyboardInterrupt, and a worker forked then
    would take it before it ignores it. A Ctrl-C meanwhile is raised once the fork is done."""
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


class _Worker:
    """One worker process, its end of a duplex pipe, and the spec it holds (None when idle)."""

    def __init__(self, ctx, others: list):
        conn, child = ctx.Pipe(duplex=True)
        self.process = ctx.Process(target=_serve, args=(child, os.getpid(), [w.conn for w in others],
                                                           threading.current_thread() is threading.main_thread()),
                                   daemon=True, name="rcmbench-worker")
        try:
            with _forked():  # a Ctrl-C during the fork is raised here: the worker started goes at once
                self.process.start()
        except BaseException:
            if self.process.pid is not None:
                self.process.kill()
                self.process.join(STOP_S)
            conn.close()
            raise
        finally:
            child.close()
        self.conn = conn
        self.spec: RunSpec | None = None
        self.deadline = math.inf  # time.monotonic() past which its run is killed [s]

    def give(self, payload: bytes, spec: RunSpec) -> bool:
        """Hand it a pickled task; False when it is gone (the spec is not started)."""
        try:
            self.conn.send_bytes(payload)
        except OSError:
            return False
        self.spec = spec
        limit = (spec.scenario.get("termination") or {}).get("max_wall_s")
        self.deadline = time.monotonic() + limit + KILL_GRACE_S if isinstance(limit, (int, float)) else math.inf
        return True

    def end(self, kill: bool) -> None:
        """Stop it: ask it to exit (or kill it) and wait for it, within :data:`STOP_S`; a killed process
        holds nothing the parent waits on."""
        if not kill:
            with contextlib.suppress(OSError):
                self.conn.send(None)
            self.process.join(STOP_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(STOP_S)
        self.conn.close()


class PoolRunner(Runner):
    """Local worker processes, each fed one spec at a time over its own pipe (kept between calls of
    :meth:`run`).

    Nothing is shared with a worker but its pipe: the parent waits on the pipes and the processes'
    sentinels (:func:`multiprocessing.connection.wait`), so a worker killed at any moment costs the
    run it held (recorded as ``worker_died``) and is replaced; stopping kills the workers, which
    cannot make the parent wait on anything a dead process holds; and each worker exits when its
    parent is gone (:func:`_die_with_parent`, :func:`_watch_parent`), releasing the folder's lock."""

    def __init__(self, workers: int):
        import multiprocessing

        self.workers = workers
        self.ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() \
            else multiprocessing.get_context()
        self.pool: list[_Worker] = []

    def _spawn(self) -> _Worker:
        return _Worker(self.ctx, self.pool)

    def run(self, todo, run_fn, take) -> None:
        if not todo:
            return
        queue = deque(todo)
        empty_deaths = 0  # workers that died without running anything, since the last record
        try:
            while queue or any(w.spec is not None for w in self.pool):
                while len(self.pool) < self.workers:
                    self.pool.append(self._spawn())
                for w in self.pool:
                    if w.spec is None and queue:
                        spec = queue.popleft()
                        try:
                            payload = ForkingPickler.dumps((run_fn, spec))
                        except Exception as e:
                            take(failed_record(spec, "error", f"the run could not be sent to a worker ({_one_line(e)})"))
                            continue
                        if not w.give(payload, spec):
                            queue.appendleft(spec)  # not started: the worker died idle; replaced below
                busy = [w for w in self.pool if w.spec is not None]
                wait = min([WAIT_S] + [max(w.deadline - time.monotonic(), 0.0) for w in busy])
                ready = set(connection.wait([w.conn for w in busy] + [w.process.sentinel for w in self.pool], wait))
                for w in list(self.pool):
                    ended = w.process.sentinel in ready
                    record = None
                    if w.spec is not None and (ended or w.conn in ready):
                        try:
                            record = w.conn.recv()
                        except Exception:  # EOF, or a message cut short: the worker died during this run
                            record = failed_record(w.spec, "worker_died", WORKER_DIED)
                        w.spec = None
                        empty_deaths = 0
                    if ended:  # replaced on the next pass
                        w.end(kill=True)
                        self.pool.remove(w)
                        if record is None:
                            empty_deaths += 1
                            if empty_deaths > MAX_EMPTY_DEATHS * self.workers:
                                raise RuntimeError(f"the worker processes keep dying before they run anything "
                                                   f"({empty_deaths} in a row)")
                    if record is not None:
                        take(record)
                for w in list(self.pool):  # a run its own clock could not end: its worker goes, the run is recorded
                    if w.spec is not None and time.monotonic() > w.deadline and not _has_message(w.conn):
                        spec, w.spec = w.spec, None
                        w.end(kill=True)
                        self.pool.remove(w)
                        take(overdue_record(spec))
        except BaseException:  # interrupted (or broken): the workers go now, mid-run or idle, and are waited for
            self.close(kill=True)
            raise

    def close(self, kill: bool = False) -> None:
        """End the workers (``kill``: at once, mid-run or idle), each waited for within :data:`STOP_S`."""
        pool, self.pool = self.pool, []
        if kill:
            for w in pool:  # every SIGKILL first, then the waits: the bound does not grow with the pool
                with contextlib.suppress(OSError):
                    w.process.kill()
        for w in pool:
            w.end(kill)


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
    """The saved records (of ``ids`` when given), by run id; unreadable ones, and a record whose run id
    is not its folder's, are left out (a sweep reads only :func:`rcmbench.sweep.resume.survey`'s sound ones)."""
    runs = Path(out) / "runs"
    names = sorted(ids) if ids is not None else sorted(d.name for d in runs.iterdir() if not d.name.startswith(".")) \
        if runs.is_dir() else []
    recs = [(n, read_record(runs / n / "run.json")) for n in names]
    # a record copied from another run's folder is not this folder's run (it had made a duplicate row)
    return sorted((r for n, r in recs if r is not None and r["run_id"] == n), key=lambda r: r["run_id"])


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
