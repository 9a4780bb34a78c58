"""How far a reference run moves when its inputs move by round-off: the basis of its tolerances.

A run is perturbed by ``REL`` (1e-12) relative in each of its inputs in turn: the initial joint
angles q0, the trocar's λ0, the target's path (every position on it) and the gain K_s. The largest
change of each trace column over those perturbations is the run's *sensitivity* in that column
(its unit's). A different CPU changes the results of the same operations by round-off (another
BLAS kernel, another vectorisation: ~1e-16 relative per operation), which a run amplifies as it
amplifies these perturbations; so a reference's tolerance is set above its measured sensitivity
(tests/sim/test_reference.py) and checked to stay far below anything physical.

    .venv/bin/python tests/data/sensitivity.py      # prints each reference run's sensitivity per column
"""

from __future__ import annotations

import copy

import numpy as np
import pandas as pd

import rcmbench

REL = 1e-12  # relative size of each input perturbation


def _scaled(values, rel: float):
    return [_scaled(v, rel) if isinstance(v, (list, tuple)) else float(v) * (1.0 + rel) for v in values]


def perturbations(d: dict, rel: float = REL) -> dict[str, dict]:
    """The scenario ``d`` (a mapping) with one input scaled by (1 + rel) each: q0, λ0, the target path, K_s."""
    out = {}
    q = copy.deepcopy(d)
    q["scene"]["robot"]["q0"] = _scaled(q["scene"]["robot"]["q0"], rel)
    out["q0"] = q
    lam = copy.deepcopy(d)
    trocar = lam["scene"]["trocar"]
    if trocar.get("lambda0") is not None:
        trocar["lambda0"] = float(trocar["lambda0"]) * (1.0 + rel)
        out["lambda0"] = lam
    path = copy.deepcopy(d)
    traj = path["trajectory"]
    moved = [k for k in ("start", "end", "position", "positions", "center") if traj.get(k) is not None]
    for k in moved:
        traj[k] = _scaled(traj[k], rel)
    if moved:
        out["target path"] = path
    gains = (d.get("controller") or {}).get("gains") or {}
    if gains.get("K_s") is not None:
        ks = copy.deepcopy(d)
        ks["controller"]["gains"]["K_s"] = float(gains["K_s"]) * (1.0 + rel)
        out["K_s"] = ks
    return out


def column_change(a: pd.DataFrame, b: pd.DataFrame, columns) -> dict[str, float]:
    """Largest |a - b| per column (NaN where both are NaN counts as no change; a row count change is inf)."""
    out = {}
    for c in columns:
        x, y = a[c].to_numpy(float), b[c].to_numpy(float)
        if len(x) != len(y) or not np.array_equal(np.isnan(x), np.isnan(y)):
            out[c] = float("inf")
        else:
            out[c] = float(np.abs(np.nan_to_num(x) - np.nan_to_num(y)).max()) if len(x) else 0.0
    return out


def sensitivity(d: dict, columns, base: pd.DataFrame | None = None) -> dict[str, float]:
    """Per column (of ``columns`` that the run's trace has), the largest change of the trace over
    :func:`perturbations` of ``d``."""
    base = rcmbench.run(d).trace if base is None else base
    columns = [c for c in columns if c in base.columns]
    worst = dict.fromkeys(columns, 0.0)
    for moved in perturbations(d).values():
        for c, v in column_change(base, rcmbench.run(moved).trace, columns).items():
            worst[c] = max(worst[c], v)
    return worst


if __name__ == "__main__":
    from tests.data.make_path_reference import scenarios as path_scenarios
    from tests.data.make_reference import RUNS, scenario

    runs = {f"{c}/{n}": scenario(c, n) for c, n in RUNS} | path_scenarios()
    for key, d in runs.items():
        tr = rcmbench.run(d).trace
        cols = [c for c in tr.columns if c not in ("k", "t", "solve_us")]
        s = sensitivity(d, cols, tr)
        top = sorted(s.items(), key=lambda kv: -kv[1])[:6]
        print(f"{key}: " + ", ".join(f"{c} {v:.2g}" for c, v in top))
