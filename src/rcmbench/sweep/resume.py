"""What a sweep folder's saved runs are worth when the sweep resumes: each checked against the run
of this sweep it claims to be.

A saved run counts as done only when ``runs/<run_id>/run.json`` reads as a JSON object holding every
field the sweep's tables read (:data:`FIELDS`), its ``run_id`` is its folder's name, its seed and
scenario are those this sweep gives that run (what :func:`~rcmbench.sweep.spec.sweep_hash` covers,
run by run: a run.json from another sweep or another run is not this run), and, when the sweep keeps
traces and the run produced one, ``trace.parquet`` is the file this run wrote: its SHA-256 is the
``trace_sha256`` its run.json recorded (a trace cut short, changed, or copied from another run is not;
a run.json without it, of a sweep saved before rcmbench recorded it, runs again). A run that fails any of these is *damaged* and runs again; a folder under ``runs/`` whose
name is no run of this sweep is *foreign*: never read, left as it is, and said.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

FIELDS = {"run_id": str, "status": str, "motion": str, "pair": str, "repetition": int, "seed": int, "point": dict,
          "scenario": dict}  # what metrics_table, index.csv and the robustness tables read, and its type
NO_RESULT = ("error", "worker_died")  # statuses of a run that produced no trace


@dataclass
class Survey:
    """The saved runs of a sweep folder, sorted out against the sweep's runs."""

    valid: dict[str, dict] = field(default_factory=dict)  # run id -> its record (sound, whatever its status)
    damaged: dict[str, str] = field(default_factory=dict)  # run id -> why it runs again
    foreign: dict[str, str] = field(default_factory=dict)  # folder under runs/ -> why it is not read

    def done(self, retry: tuple[str, ...] = ()) -> set[str]:
        """Ids of the sound runs whose status is not one of ``retry``."""
        return {k for k, r in self.valid.items() if r["status"] not in retry}

    def lines(self) -> list[str]:
        """What resuming does about the folder, one line per kind (nothing when all is sound)."""
        out = []
        if self.damaged:
            n = len(self.damaged)
            out.append(f"{n} damaged run{'s' if n > 1 else ''} run again: " + _listed(self.damaged))
        if self.foreign:
            n = len(self.foreign)
            out.append(f"{n} folder{'s' if n > 1 else ''} in runs/ ignored, not of this sweep: " + _listed(self.foreign))
        return out


def _listed(why: dict[str, str], shown: int = 5) -> str:
    items = [f"{k} ({v})" for k, v in sorted(why.items())[:shown]]
    return "; ".join(items) + (f"; and {len(why) - shown} more" if len(why) > shown else "")


def _trace_differs(path: Path, sha256: object) -> str:
    """Why ``path`` is not the trace whose SHA-256 is ``sha256`` ("" when it is)."""
    if not isinstance(sha256, str):
        return "run.json has no trace_sha256 (a sweep saved before traces were fingerprinted)"
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:  # missing, a folder, unreadable
        return "trace.parquet missing"
    return "" if digest == sha256 else "trace.parquet is not the one this run wrote (cut short, changed or another run's)"


def read_run(folder: Path, spec) -> tuple[dict | None, str]:
    """The saved run in ``folder`` as ``spec``'s finished run: (its record, ""), or (None, why it is not)."""
    try:
        rec = json.loads((folder / "run.json").read_text())
    except FileNotFoundError:
        return None, "no run.json"
    except (OSError, ValueError) as e:
        return None, f"run.json unreadable ({type(e).__name__})"
    if not isinstance(rec, dict):
        return None, "run.json is not an object"
    missing = [k for k in FIELDS if k not in rec]
    if missing:
        return None, f"run.json lacks {', '.join(missing)}"
    wrong = [k for k, kind in FIELDS.items() if not isinstance(rec[k], kind) or (kind is int and isinstance(rec[k], bool))]
    if wrong:
        return None, f"run.json has {', '.join(wrong)} of the wrong type"
    if rec["run_id"] != spec.run_id:
        return None, f"run.json is run {rec['run_id']!r}'s"
    if rec["seed"] != spec.seed or rec["scenario"] != spec.scenario:
        return None, "run.json is of another scenario or seed than this sweep's run"
    if not isinstance(rec.get("metrics", {}), (dict, type(None))) or not isinstance(rec.get("error"), (str, type(None))):
        return None, "run.json has metrics or error of the wrong type"
    if spec.traces and rec["status"] not in NO_RESULT and not rec.get("no_trace"):  # (a run killed past its limit)
        why = _trace_differs(folder / "trace.parquet", rec.get("trace_sha256"))
        if why:
            return None, why
    rec.setdefault("metrics", {})
    rec.setdefault("error", None)
    return rec, ""


def survey(specs: list, out: Path) -> Survey:
    """Every folder under ``out/runs`` checked against ``specs`` (:func:`read_run`)."""
    s = Survey()
    runs = Path(out) / "runs"
    if not runs.is_dir():
        return s
    by_id = {sp.run_id: sp for sp in specs}
    for d in sorted(runs.iterdir()):
        if d.name.startswith("."):  # a temporary folder of a write in flight
            continue
        spec = by_id.get(d.name)
        if spec is None:
            s.foreign[d.name] = "no run of this sweep has that id"
            continue
        rec, why = read_run(d, spec)
        if rec is not None:
            s.valid[d.name] = rec
        else:
            s.damaged[d.name] = why
    return s


__all__ = ["FIELDS", "Survey", "read_run", "survey"]
