"""Cases run into run folders: ``out/<case>/<run>/`` each, a row of ``index.csv`` each (SPEC section 9:
case, run, path, rcm, controller, status). A run that raises is recorded with its error, never fatal."""

from __future__ import annotations

import traceback
from pathlib import Path

import pandas as pd

from rcmbench.api import run
from rcmbench.cases import Case

INDEX_COLUMNS = ["case", "run", "path", "rcm", "controller", "status"]


def run_cases(cases: list[Case], out: Path | None, progress=None):
    """Run every case's runs (into ``out``, unless None); ``progress(name)`` after each run, whatever
    its outcome. Returns ``(results, errors, index rows)``, results and errors keyed by (case, run)."""
    results, errors, rows = {}, {}, []
    for case in cases:
        for name, sc in case.scenarios.items():
            status = ""
            try:
                r = run(sc)
                if out is not None:
                    r.write(out / case.id / name)
                results[(case.id, name)] = r
                status = r.termination.reason
            except Exception as e:  # a broken run is recorded, never fatal
                errors[(case.id, name)] = "".join(traceback.format_exception_only(type(e), e)).strip()
                status = f"error: {errors[(case.id, name)]}"
            rows.append({"case": case.id, "run": name, "path": f"{case.id}/{name}", "rcm": sc.rcm.model,
                         "controller": sc.controller.name, "status": status})
            if progress is not None:
                progress(f"{case.id}/{name}")
    return results, errors, rows


def write_index(rows: list[dict], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows, columns=INDEX_COLUMNS).to_csv(out / "index.csv", index=False)
