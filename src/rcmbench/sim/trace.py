"""The trace format (SPEC section 9): one row per step, these exact columns (the engine writes the
rows, cpp/src/trace.cpp; a test checks its columns are these).

Positions and errors in mm in {s} (``ercm_r*`` in {rcm}), joint angles in rad, joint velocities
in rad/s, features in (px, px, mm, deg), ``solve_us`` in microseconds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

XYZ = ("x", "y", "z")


def trace_columns(n_joints: int, n_features: int) -> list[str]:
    cols = ["k", "t"]
    cols += [f"q{i}" for i in range(1, n_joints + 1)]
    cols += [f"dq{i}" for i in range(1, n_joints + 1)]
    cols += ["lam", "dlam"]
    cols += [f"s{i}" for i in range(1, n_features + 1)]
    cols += [f"sd{i}" for i in range(1, n_features + 1)]
    for p in ("pb", "pe", "pc"):
        cols += [f"{p}_{a}" for a in XYZ]
    cols += [f"Rc_{i}{j}" for i in range(1, 4) for j in range(1, 4)]
    for p in ("ptro", "prcm", "ercm"):
        cols += [f"{p}_{a}" for a in XYZ]
    cols += ["ercm_rx", "ercm_ry", "ercm_rz", "d_pivot"]
    cols += [f"ptar_{a}" for a in XYZ]
    cols += [f"v{n}_{a}" for n in range(1, 5) for a in XYZ]
    cols += [f"img{n}_{c}" for n in range(1, 5) for c in ("u", "v")]
    cols += ["visible", "solver_ok", "solve_us", "sigma_min"]
    return cols


class TraceBuffer:
    """Preallocated float rows, filled in place each step; a DataFrame at the end."""

    INT_COLUMNS = ("k",)
    BOOL_COLUMNS = ("visible", "solver_ok")

    def __init__(self, n_steps: int, n_joints: int, n_features: int):
        self.columns = trace_columns(n_joints, n_features)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.data = np.full((n_steps, len(self.columns)), np.nan)
        self.rows = 0
        self.nq, self.nf = n_joints, n_features

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.data[: self.rows], columns=self.columns)
        for c in self.INT_COLUMNS:
            df[c] = df[c].astype(np.int64)
        for c in self.BOOL_COLUMNS:
            df[c] = df[c].astype(bool)
        return df
