"""`rcmbench throughput`: whole runs per second on one worker and on every core."""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor

from rcmbench.sweep.execute import run_one
from rcmbench.sweep.pipeline import matrix_config
from rcmbench.sweep.spec import expand


def _specs(n: int):
    """The bundled methods' pairs on the line (a plug-in's plain-numpy law would set the pace instead)."""
    from rcmbench.registry import CONTROLLERS
    from rcmbench.variants import RCM_VARIANTS

    specs = expand(matrix_config(("line",), controllers=sorted(CONTROLLERS.bundled), variants=list(RCM_VARIANTS)))
    return [specs[i % len(specs)] for i in range(n)]


def measure(runs: int = 46) -> list[dict]:
    specs = _specs(runs)
    out = []
    for workers in sorted({1, os.cpu_count() or 1}):
        t0 = time.perf_counter()
        if workers == 1:
            records = [run_one(s) for s in specs]
        else:
            with ProcessPoolExecutor(workers) as ex:
                records = list(ex.map(run_one, specs, chunksize=max(1, runs // (4 * workers))))
        wall = time.perf_counter() - t0
        steps = sum(r["metrics"].get("steps", 0) for r in records)
        out.append({"workers": workers, "runs": runs, "wall_s": wall, "runs_per_s": runs / wall, "steps_per_s": steps / wall})
    return out
