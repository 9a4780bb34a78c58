"""The migration's record (issue 32): the C++ engine's traces against the numba step's, per column.

Run at the last commit that had both steps (docs/performance.md, "The C++ engine"):
    RCMBENCH_ENGINE=cpp .venv/bin/python tests/data/engine_migration.py
It prints one Markdown table: per trace column, its unit, the largest |engine - reference| over
- the stored references made by the numba step (tests/data/reference_traces.parquet: the paper's
  cases; reference_paths.parquet: the flexible scope, locked bending, latency, pixel noise), and
- every bundled (RCM variant, bundled controller) pair on the UR5 line, and QP 1, QP 3 and PI 2 on the
  Panda and on the flexible scope with free and locked bending, each run by both steps here.
"""

from __future__ import annotations

import re
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).parents[2]))

from rcmbench.config import load_scene, resolve_scene_path, validate_scenario  # noqa: E402
from rcmbench.registry import CONTROLLERS  # noqa: E402
from rcmbench.sim.simulator import Simulation  # noqa: E402
from rcmbench.variants import RCM_VARIANTS  # noqa: E402
from tests.conftest import LINE, scenario_dict, valid_pairs  # noqa: E402
from tests.data import make_path_reference, make_reference  # noqa: E402

HERE = Path(__file__).parent
SINGULAR = 1e-9  # a run whose sigma_min never exceeds this has a singular [J_t; J_rcm] throughout
UNITS = [("visible", "flag"), ("solver_ok", "flag"), ("q", "rad"), ("dq", "rad/s"), ("lam", "1"), ("dlam", "1/s"), ("s1", "px"), ("s2", "px"), ("s3", "mm"),
         ("s4", "deg"), ("sd1", "px"), ("sd2", "px"), ("sd3", "mm"), ("sd4", "deg"), ("ercm_r", "mm"), ("ercm_", "mm"),
         ("d_pivot", "mm"), ("sigma_min", "mixed (relative)"), ("img", "px"), ("Rc_", "1"), ("v", "mm"), ("p", "mm")]


def unit(column: str) -> str:
    return next((u for prefix, u in UNITS if column.startswith(prefix)), "flag")


def trace(d: dict, engine: str) -> pd.DataFrame:
    tr, _, _ = Simulation(validate_scenario(d), engine=engine).run()
    return tr.frame().drop(columns=["solve_us"], errors="ignore")


def pairs() -> dict[str, dict]:
    out = {f"ur5/{label}/{name}": scenario_dict(rcm=RCM_VARIANTS[label], controller=name, trajectory=LINE, T=3.0)
           for label, name in valid_pairs(sorted(CONTROLLERS.bundled))}
    for scene, locked in (("paper_flexible", False), ("paper_flexible", True), ("paper_panda", False)):
        s = load_scene(resolve_scene_path(scene, None)).model_dump(mode="json")
        s["scope"]["bending_locked"] = locked
        for c in ("qp1", "qp3", "pi2"):
            out[f"{scene}{'_locked' if locked else ''}/{c}"] = scenario_dict(scene=s, controller=c, trajectory=LINE,
                                                                             T=2.0)
    return out


def differences() -> tuple[dict[str, float], dict[str, str], int]:
    worst: dict[str, float] = defaultdict(float)
    where: dict[str, str] = {}
    n = 0

    def add(key: str, a: pd.DataFrame, b: pd.DataFrame) -> None:
        nonlocal n
        n += 1
        assert list(a.columns) == list(b.columns) and len(a) == len(b), key
        for c in a.columns:
            if c in ("run", "k", "t"):
                continue
            x, y = a[c].to_numpy(dtype=float), b[c].to_numpy(dtype=float)
            assert (np.isnan(x) == np.isnan(y)).all(), (key, c)
            d = np.nanmax(np.abs(x - y), initial=0.0)
            if c == "sigma_min":  # relative to the run's largest; absolute where the stack is singular throughout
                top = np.nanmax(np.abs(x), initial=0.0)
                d = d / top if top > SINGULAR else d
            if d >= worst[c]:
                worst[c], where[c] = d, key

    ref = pd.read_parquet(HERE / "reference_traces.parquet")
    for cid, name in make_reference.RUNS:
        key = f"{cid}/{name}"
        r = ref[ref.run == key].drop(columns="run").dropna(axis=1, how="all").reset_index(drop=True)
        now = trace(make_reference.scenario(cid, name), "cpp")
        add(f"reference {key}", r, now[list(r.columns)])
    ref = pd.read_parquet(HERE / "reference_paths.parquet")
    for key, sc in make_path_reference.scenarios().items():
        r = ref[ref.run == key].drop(columns="run").dropna(axis=1, how="all").reset_index(drop=True)
        now = trace(sc, "cpp")
        add(f"reference {key}", r, now[list(r.columns)])
    for key, d in pairs().items():
        add(key, trace(d, "numba"), trace(d, "cpp"))
    return worst, where, n


if __name__ == "__main__":
    worst, where, n = differences()
    print(f"{n} runs compared\n")
    print("| column | unit | largest difference | in run |\n|---|---|---|---|")
    groups: dict[str, list[str]] = defaultdict(list)
    for c in worst:  # columns of one kind in one row: q1..q9 as q*
        grouped = c[:1] in "qp" or c.startswith(("dq", "img", "Rc_")) or (c[:1] == "v" and c[1:2].isdigit())
        groups[re.sub(r"\d*(_[xyzuv])?$", "", c) if grouped else c].append(c)
    for g, cols in groups.items():
        c = max(cols, key=lambda k: worst[k])
        name = g + "*" if len(cols) > 1 else c
        print(f"| {name} | {unit(c)} | {worst[c]:.1e} | {where[c]} |")
