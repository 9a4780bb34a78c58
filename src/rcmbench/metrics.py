"""Numbers from a trace: what the summary table, run.json and the claims report read.

Keys carry their unit: ``*_mm`` millimetres, ``*_px`` pixels, ``*_deg`` degrees, ``*_s`` seconds.
RCM errors: ``ercm_{x,y,z}`` in {s}, ``ercm_r{x,y,z}`` in {rcm} (x, y lateral, z axial).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

FEATURE_UNITS = {"4dof": (("u", "px"), ("v", "px"), ("s3", "mm"), ("alpha", "deg")), "2dof": (("u", "px"), ("v", "px"))}


def _last_valid(col: pd.Series) -> float:
    v = col.dropna()
    return float(v.iloc[-1]) if len(v) else float("nan")


def compute_metrics(trace: pd.DataFrame, feature_set: str, termination_reason: str, fallback_steps: int) -> dict:
    m: dict[str, float | int | str | bool] = {}
    for axis in ("x", "y", "z", "rx", "ry", "rz"):
        e = trace[f"ercm_{axis}"]
        m[f"peak_abs_ercm_{axis}_mm"] = float(e.abs().max())
        m[f"final_abs_ercm_{axis}_mm"] = float(abs(e.iloc[-1]))
    norm = np.sqrt(trace["ercm_x"] ** 2 + trace["ercm_y"] ** 2 + trace["ercm_z"] ** 2)
    lateral = np.sqrt(trace["ercm_rx"] ** 2 + trace["ercm_ry"] ** 2)
    m["peak_norm_ercm_mm"] = float(norm.max())
    m["final_norm_ercm_mm"] = float(norm.iloc[-1])
    m["rms_norm_ercm_mm"] = float(np.sqrt(np.mean(norm**2)))
    m["peak_lateral_ercm_mm"] = float(lateral.max())
    m["peak_d_pivot_mm"] = float(trace["d_pivot"].max())
    m["final_d_pivot_mm"] = float(trace["d_pivot"].iloc[-1])
    for i, (name, unit) in enumerate(FEATURE_UNITS[feature_set], start=1):
        err = trace[f"s{i}"] - trace[f"sd{i}"]
        m[f"initial_abs_feature_error_{name}_{unit}"] = float(abs(err.iloc[0]))
        m[f"final_abs_feature_error_{name}_{unit}"] = abs(_last_valid(err))
    q = trace[[c for c in trace.columns if c.startswith("q") and c[1:].isdigit()]].to_numpy()
    dq = q[-1] - q[0]
    m["joint_motion_cost_rad2"] = float(dq @ dq)  # Delta Theta^T Delta Theta
    m["lambda_initial"] = float(trace["lam"].iloc[0])
    m["lambda_final"] = float(trace["lam"].iloc[-1])
    m["lambda_range"] = float(trace["lam"].max() - trace["lam"].min())
    m["min_sigma_min"] = float(trace["sigma_min"].min())
    m["steps"] = int(len(trace))
    m["fallback_steps"] = int(fallback_steps)
    m["steps_not_visible"] = int((~trace["visible"]).sum())
    m["completed"] = termination_reason == "completed"
    return m
