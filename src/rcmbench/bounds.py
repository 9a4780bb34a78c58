"""The bounds a run's RCM model declares, watched over its trace (SPEC section 5).

A model may promise to keep a trace column within a limit (:class:`rcmbench.rcm.base.DeclaredBound`: the
VFI's r_max on d_pivot [mm], its insertion bounds on lambda_geo). A run that goes past one is not a clean
success whatever its termination: it carries ``bound_exceeded`` in run.json, the summary and the report,
each entry with the bound, its limit, the peak past it (in the column's unit) and the time spent past it
[s] (steps past it x dt).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from rcmbench.registry import RCM_MODELS


def exceeded_bounds(scenario, trace: pd.DataFrame) -> list[dict]:
    """One record per declared bound the trace goes past: ``bound`` (the [rcm] field), ``column``, ``limit``,
    ``unit``, ``side`` ("upper" / "lower"), ``peak`` (the worst value), ``time_over_s``, ``first_t_s``."""
    out = []
    for b in RCM_MODELS[scenario.rcm.model].declared_bounds(scenario.rcm):
        if b.column not in trace:
            continue
        v = trace[b.column].to_numpy(dtype=float)
        ok = np.isfinite(v)
        over = ok & ((v > b.limit) if b.upper else (v < b.limit))
        if not over.any():
            continue
        out.append({"bound": b.name, "column": b.column, "limit": b.limit, "unit": b.unit,
                    "side": "upper" if b.upper else "lower",
                    "peak": float(v[ok].max() if b.upper else v[ok].min()),
                    "time_over_s": float(over.sum() * scenario.dt),
                    "first_t_s": float(trace["t"].to_numpy()[np.argmax(over)])})
    return out


def exceeded_text(records: list[dict]) -> str:
    """``rcm.r_max 1 mm: peak 8.230 mm, 2.3 s past it`` for each record, joined by ``; ``."""
    unit = lambda r: "" if r["unit"] == "1" else f" {r['unit']}"  # noqa: E731
    return "; ".join(f"{r['bound']} {r['limit']:g}{unit(r)}: peak {r['peak']:.3f}{unit(r)}, "
                     f"{r['time_over_s']:.1f} s past it" for r in records)
