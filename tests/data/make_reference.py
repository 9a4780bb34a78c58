"""Write tests/data/reference_traces.parquet: traces of the paper's cases, made by the C++ engine.

First made before the performance work by the Python step, then by the numba step, and remade by the
engine when the numba step left (issue 32; the engine's largest difference from the numba references,
per column, is in docs/performance.md, "The C++ engine"):
    .venv/bin/python tests/data/make_reference.py
The test tests/sim/test_reference.py then checks every later version against it, column by column
within physical tolerances (1e-9 mm, 1e-9 rad, 1e-6 px, ...).
"""

from pathlib import Path

import pandas as pd

import rcmbench
from rcmbench.cases import bundled_cases, deep_merge
from rcmbench.config import load_scene

# every controller and every RCM model appears at least once
RUNS = [
    ("case1", "rcm1_s_plane"), ("case2", "rcm3_n2"), ("case3", "rcm3_open"), ("case4a", "ik"), ("case4a", "pi1"),
    ("case4a", "pi2"), ("case4a", "qp2"), ("case4a", "qp3"), ("case5", "rcm2_n3"), ("case5", "rcm3_const"),
]
COLUMNS = (
    [f"q{i}" for i in range(1, 7)] + [f"dq{i}" for i in range(1, 7)] + ["lam", "dlam"]
    + [f"s{i}" for i in range(1, 5)] + ["ercm_x", "ercm_y", "ercm_z", "ercm_rx", "ercm_ry", "ercm_rz", "d_pivot", "sigma_min"]
)


# the scene and shared settings the reference was recorded with (the paper scene and data/cases/common.toml
# of that time), pinned so that a later choice of paper scene leaves the check against the reference intact
SCENE = Path(__file__).with_name("reference_scene.toml")
# (recorded with no lateral bound: termination.max_pivot had none then)
SETTINGS = {"controller": {"gains": {"K_s": 2.0, "K_rcm": 5.0}, "weights": {"W_u": 1e-3, "W_s": 1.0, "W_rcm": 1e4}},
            "limits": {"joint_velocity": 30.0}, "termination": {"max_pivot": None}}


def scenario(cid: str, name: str) -> dict:
    """A bundled case's run on the reference's scene and settings."""
    sc = {c.id: c for c in bundled_cases()}[cid].scenarios[name]
    d = deep_merge(sc.model_dump(), SETTINGS)
    d["scene"] = load_scene(SCENE).model_dump()
    return d


def reference_frame() -> pd.DataFrame:
    frames = []
    for cid, name in RUNS:
        tr = rcmbench.run(scenario(cid, name)).trace
        cols = [c for c in COLUMNS if c in tr.columns]
        f = tr[["k", "t"] + cols].copy()
        f.insert(0, "run", f"{cid}/{name}")
        frames.append(f)
    return pd.concat(frames, ignore_index=True)


if __name__ == "__main__":
    out = Path(__file__).with_name("reference_traces.parquet")
    reference_frame().to_parquet(out, index=False, compression="zstd")
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB)")
