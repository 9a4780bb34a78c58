"""A sweep end to end: expand, execute (resumable), then tables and plots from every saved run."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from pathlib import Path

import pandas as pd

from rcmbench.config import ConfigError, validate_scenario
from rcmbench.motions import MOTIONS, motion_scenario
from rcmbench.registry import CONTROLLERS
from rcmbench.sweep.execute import connect, execute, metrics_table, run_one
from rcmbench.sweep.resume import survey
from rcmbench.outputs import OutputError, check_output_folder, write_file, write_marker
from rcmbench.sweep.spec import PairSpec, SweepConfig, expand, sweep_hash
from rcmbench.sweep.summary import matrix_heatmaps, summarize, sweep_plots, write_tables
from rcmbench.variants import all_variants

MATRIX_MOTIONS = tuple(MOTIONS)  # every named motion


class SweepFolderError(OutputError):
    """An output folder a sweep cannot use: somebody else's, another sweep's, or in use."""


SWEEP_OUTPUTS = ("runs", "rerun", "plots", "heatmaps", "sweep.json", "index.csv") + tuple(
    f"{stem}.{ext}" for stem in ("metrics", "summary") for ext in ("parquet", "csv", "md"))


def prepare_folder(out: Path, specs: list, restart: bool = False, digest: str | None = None) -> str:
    """Check ``out`` for this sweep before anything runs (nothing is written); returns the sweep's hash
    (``digest``, when the caller has computed :func:`sweep_hash` already).

    A new or empty folder is taken; a folder of this same sweep is resumed; a folder of another
    sweep (its ``sweep.json`` hash differs: the file was edited) is refused unless ``restart``
    (then :func:`run_sweep` removes what the sweep wrote there); any other non-empty folder is refused."""
    out = Path(out)
    digest = digest or sweep_hash(specs)
    try:
        check_output_folder(out, "sweep", refresh=True,
                            also_ours=lambda d: (d / "sweep.json").is_file() or (d / ".lock").is_file())
    except OutputError as e:
        raise SweepFolderError(e.path, e.message) from None
    old = _saved_hash(out)
    if old is not None and old != digest and not restart:
        raise SweepFolderError(
            out, "holds the runs of a different sweep (the sweep file that made them resolved to other runs, seeds "
            "or scenarios: was it edited?); pass --restart to discard them and start again, or choose another --out")
    return digest


def _saved_hash(out: Path) -> str | None:
    """The hash in ``out/sweep.json``; "" for a sweep.json without one or unreadable; None for none."""
    meta = Path(out) / "sweep.json"
    if not meta.is_file():
        return None
    try:
        return str(json.loads(meta.read_text()).get("hash") or "")
    except (OSError, ValueError, AttributeError):
        return ""


def _discard(out: Path) -> None:
    """Remove what a sweep writes in ``out`` (for --restart); nothing else."""
    for name in SWEEP_OUTPUTS:
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


@contextlib.contextmanager
def sweep_lock(out: Path):
    """Hold ``out/.lock`` while a sweep writes there: a second sweep into the same folder is refused."""
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    fh = open(out / ".lock", "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            who = fh.read().strip() or "another process"
            raise SweepFolderError(out, f"another sweep is writing into this folder ({who}); wait for it or choose "
                                        "another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}\n")
        fh.flush()
        yield
    finally:
        fh.close()


def enter_folder(out: Path, specs: list, restart: bool, digest: str) -> None:
    """Inside :func:`sweep_lock`: check ``out`` again, now that no other sweep can write there, and
    discard what another sweep wrote there (``restart``)."""
    prepare_folder(out, specs, restart, digest)
    if _saved_hash(out) not in (None, digest):
        _discard(out)


@contextlib.contextmanager
def _reached(scheduler):
    """A Dask scheduler address connected to (SchedulerError if it cannot be reached) before a sweep
    takes its folder, and closed after; a client or None as given."""
    if not isinstance(scheduler, str):
        yield scheduler
        return
    client = connect(scheduler)
    try:
        yield client
    finally:
        client.close()


def run_sweep(cfg: SweepConfig, out: Path, workers: int | None = None, scheduler=None, progress=None,
              max_runs: int | None = None, run_fn=run_one, plots: bool = True, specs=None, restart: bool = False) -> dict:
    """``specs``: ``expand(cfg)`` when the caller has it already (every scenario validated once).

    Refuses (SweepFolderError) a folder it cannot use, before any run (:func:`prepare_folder`)."""
    out = Path(out)
    specs = expand(cfg) if specs is None else specs
    digest = prepare_folder(out, specs, restart)
    with _reached(scheduler) as scheduler, sweep_lock(out):
        enter_folder(out, specs, restart, digest)
        write_file(out / "sweep.json", json.dumps({"hash": digest, "runs": len(specs), "sweep": cfg.model_dump(mode="json")},
                                                  indent=2) + "\n")
        write_marker(out, "sweep")
        found = survey(specs, out)  # what resuming does: damaged runs run again, foreign folders ignored
        counts = execute(specs, out, workers=workers, scheduler=scheduler, progress=progress, max_runs=max_runs,
                         run_fn=run_fn, found=found)
        saved = survey(specs, out).valid  # sound runs only: a damaged one left (max_runs) is not read
        records = [saved[k] for k in sorted(saved)]
        df = metrics_table(records)
        result = {"counts": counts, "metrics": df, "complete": len(records) == len(specs), "resume": found}
        write_tables(df, out, "metrics")
        index = pd.DataFrame({
            "case": cfg.name, "run": df["run_id"], "path": "runs/" + df["run_id"],
            "rcm": [r["scenario"]["rcm"]["model"] for r in records],
            "controller": [r["scenario"]["controller"]["name"] for r in records], "status": df["status"],
        })
        write_file(out / "index.csv", index.to_csv(index=False))
        summary = summarize(df)
        write_tables(summary, out, "summary")
        result["summary"] = summary
        if plots and cfg.grid:
            result["plots"] = sweep_plots(summary, out / "plots")
    return result


def matrix_config(motions=MATRIX_MOTIONS, name: str = "matrix", overrides: dict | None = None,
                  controllers: list[str] | None = None, variants: list[str] | None = None) -> SweepConfig:
    """Every valid (RCM variant, controller) pair on each motion, nominal world, one repetition
    (only the ``controllers`` and RCM ``variants`` named, when given; plug-ins included)."""
    known = all_variants()
    for what, names, allowed in (("controller", controllers, list(CONTROLLERS)), ("rcm", variants, list(known))):
        bad = [n for n in names or () if n not in allowed]
        if bad:
            raise ConfigError("matrix", [(what, f"unknown {what}(s) {bad}; allowed: {', '.join(allowed)}")])
    unusable = CONTROLLERS.broken()  # a plug-in that cannot be used: refused when named, else left out
    named = [n for n in controllers or () if n in unusable]
    if named:
        raise ConfigError("matrix", [("controller", unusable[n]) for n in named])
    pairs = []
    for label, rcm in known.items():
        if variants and label not in variants:
            continue
        for ctrl in CONTROLLERS:
            if controllers and ctrl not in controllers or ctrl in unusable:
                continue
            try:
                validate_scenario(motion_scenario("line", rcm, ctrl))
            except ConfigError:
                continue
            pairs.append(PairSpec(rcm=label, controller=ctrl))
    bad = [m for m in motions if m not in MOTIONS]
    if bad or not motions:
        what = f"unknown motion(s) {bad}" if bad else "no motion given"
        raise ConfigError("matrix", [("motions", f"{what}; allowed: {', '.join(MOTIONS)}")])
    if not pairs:
        raise ConfigError("matrix", [("pairs", f"no valid pair of the RCM variants {variants or 'all'} and the "
                                               f"controllers {controllers or 'all'} (rcmbench list shows which run together)")])
    return SweepConfig(name=name, motions=list(motions), pairs=pairs, overrides=overrides or {})


def run_matrix(out: Path, motions=MATRIX_MOTIONS, workers: int | None = None, scheduler=None, progress=None,
               overrides: dict | None = None, specs=None, restart: bool = False, config: SweepConfig | None = None) -> dict:
    config = config or matrix_config(motions, overrides=overrides)
    res = run_sweep(config, out, workers, scheduler, progress, plots=False, specs=specs, restart=restart)
    res["heatmaps"] = matrix_heatmaps(res["metrics"], Path(out) / "heatmaps", list(motions))
    return res


def rerun(out: Path, run_id: str, specs: list):
    """Run one run of this sweep again, alone (same seed, same trace), from the sweep file's own
    scenario; ``run_id`` must be one of ``specs`` and ``out`` this sweep's folder (SweepFolderError)."""
    from rcmbench.api import run

    by_id = {s.run_id: s for s in specs}
    if run_id not in by_id:
        raise SweepFolderError(out, f"--rerun: '{run_id}' is not a run of this sweep; its run ids are the folder "
                                    f"names under {Path(out) / 'runs'} (and the 'run' column of index.csv)")
    old = _saved_hash(out)
    if old is None:
        raise SweepFolderError(Path(out) / "sweep.json", "missing; --rerun needs the folder this sweep wrote")
    if old != sweep_hash(specs):
        raise SweepFolderError(out, "holds the runs of a different sweep; --rerun re-runs a run of the sweep that made it")
    return run(by_id[run_id].scenario)
