"""Numbers from a trace: what the summary table, run.json and the claims report read.

Keys carry their unit: ``*_mm`` millimetres, ``*_px`` pixels, ``*_deg`` degrees, ``*_s`` seconds,
``*_rad2`` rad^2. RCM errors: ``ercm_{x,y,z}`` in {s}, ``ercm_r{x,y,z}`` in {rcm} (x, y
lateral, z axial).

"Converged" follows SPEC section 8: on a moving target, at T every feature error is at most half
its initial value or within the band (2 px, 2 px, 1 mm, 3 deg); on a static target every error
is within (1 px, 1 px, 1 mm, 0.5 deg). The convergence time is the first time after which every
error stays within the band until the end. Its margin, ``features_convergence_margin``, is the
smallest over the features of the larger of (band - e_T) / band and, on a moving target,
(e_0 / 2 - e_T) / (e_0 / 2): dimensionless, >= 0 exactly when converged (-1 for a run that stops).
"""

from __future__ import annotations

import numpy as np
import pandas as pd


FEATURE_PREFIX = "final_abs_feature_error_"  # + "<feature name>_<unit>": a feature's final |error|


def feature_units(feature_set: str) -> tuple[tuple[str, str], ...]:
    """(metric name, unit) of each feature of a registered set (``4dof``: u px, v px, s3 mm, alpha deg)."""
    from rcmbench.registry import FEATURE_SETS

    cls = FEATURE_SETS[feature_set]
    return tuple(zip(cls.keys(), cls.units))


def feature_band(feature_set: str, static: bool) -> tuple[float, ...]:
    """The convergence band of each feature (SPEC section 8), in its unit."""
    from rcmbench.registry import FEATURE_SETS

    return tuple(FEATURE_SETS[feature_set].bands(static))


def feature_errors(trace: pd.DataFrame, n: int) -> np.ndarray:
    """(K, n) absolute feature errors |s - s*| in (px, px, mm, deg)."""
    return np.abs(trace[[f"s{i}" for i in range(1, n + 1)]].to_numpy() - trace[[f"sd{i}" for i in range(1, n + 1)]].to_numpy())


def shaft_lambda_rows(trace: pd.DataFrame) -> tuple[np.ndarray, float]:
    """lambda_geo per step (where the trocar projects on the shaft b->e, SPEC section 5) and L_rod [mm]."""
    p_b, p_e, p_tro = (trace[[f"{p}_{a}" for a in "xyz"]].to_numpy() for p in ("pb", "pe", "ptro"))
    a = p_e - p_b
    sq = np.einsum("ij,ij->i", a, a)
    return np.einsum("ij,ij->i", a, p_tro - p_b) / sq, float(np.sqrt(sq[0]))


def convergence_time(t: np.ndarray, err: np.ndarray, band) -> float:
    """First t [s] after which every error stays within ``band``; NaN if the last step is outside."""
    inside = np.all(err <= np.asarray(band)[: err.shape[1]], axis=1)
    if not len(inside) or not inside[-1]:
        return float("nan")
    outside = np.flatnonzero(~inside)
    return float(t[0] if not len(outside) else t[outside[-1] + 1])


def compute_metrics(
    trace: pd.DataFrame,
    feature_set: str,
    termination: tuple[str, float],
    fallback_steps: int,
    sigma_max: np.ndarray | None = None,
    static_target: bool = False,
    step_us: np.ndarray | None = None,
    n_arm: int = 6,
) -> dict:
    reason, t_end = termination
    m: dict[str, float | int | str | bool] = {}
    for axis in ("x", "y", "z", "rx", "ry", "rz"):
        e = trace[f"ercm_{axis}"]
        m[f"peak_abs_ercm_{axis}_mm"] = float(e.abs().max())
        m[f"final_abs_ercm_{axis}_mm"] = float(abs(e.iloc[-1]))
        m[f"rms_ercm_{axis}_mm"] = float(np.sqrt(np.mean(e.to_numpy() ** 2)))
    norm = np.sqrt(trace["ercm_x"] ** 2 + trace["ercm_y"] ** 2 + trace["ercm_z"] ** 2)
    lateral = np.sqrt(trace["ercm_rx"] ** 2 + trace["ercm_ry"] ** 2)
    m["peak_norm_ercm_mm"] = float(norm.max())
    m["final_norm_ercm_mm"] = float(norm.iloc[-1])
    m["rms_norm_ercm_mm"] = float(np.sqrt(np.mean(norm**2)))
    m["peak_lateral_ercm_mm"] = float(lateral.max())
    m["peak_d_pivot_mm"] = float(trace["d_pivot"].max())
    m["final_d_pivot_mm"] = float(trace["d_pivot"].iloc[-1])
    lam_geo, L_rod = shaft_lambda_rows(trace)
    m["lambda_geo_min"] = float(lam_geo.min())
    m["lambda_geo_max"] = float(lam_geo.max())
    m["min_outside_mm"] = float(lam_geo.min() * L_rod)  # shaft outside the body, lambda_geo L_rod
    m["min_insertion_mm"] = float((1.0 - lam_geo.max()) * L_rod)  # shaft inside, (1 - lambda_geo) L_rod

    names = feature_units(feature_set)
    valid = trace.dropna(subset=[f"s{i}" for i in range(1, len(names) + 1)])
    err = feature_errors(valid, len(names))
    for i, (name, unit) in enumerate(names):
        m[f"initial_abs_feature_error_{name}_{unit}"] = float(err[0, i]) if len(err) else float("nan")
        m[f"{FEATURE_PREFIX}{name}_{unit}"] = float(err[-1, i]) if len(err) else float("nan")
    band = feature_band(feature_set, static_target)
    if len(err):
        b = np.asarray(band)[: len(names)]
        within = err[-1] <= b
        margin = (b - err[-1]) / b
        if not static_target:
            within |= err[-1] <= 0.5 * err[0]
            with np.errstate(divide="ignore", invalid="ignore"):
                halved = np.where(err[0] > 0.0, (0.5 * err[0] - err[-1]) / (0.5 * err[0]), -np.inf)
            margin = np.maximum(margin, halved)
        m["features_converged"] = bool(np.all(within)) and reason == "completed"
        m["features_convergence_margin"] = float(np.min(margin)) if reason == "completed" else -1.0
        # the same test at the run's last step, however it ended (what a claim reads of a run that ended early)
        m["features_converged_at_end"] = bool(np.all(within))
        m["features_convergence_margin_at_end"] = float(np.min(margin))
    else:
        m["features_converged"] = m["features_converged_at_end"] = False
        m["features_convergence_margin"] = m["features_convergence_margin_at_end"] = -1.0
    m["convergence_time_s"] = convergence_time(valid["t"].to_numpy(), err, band) if len(err) else float("nan")

    q = trace[[c for c in trace.columns if c.startswith("q") and c[1:].isdigit()]].to_numpy()
    dq = q[-1] - q[0]
    m["joint_motion_cost_rad2"] = float(dq @ dq)  # Delta Theta^T Delta Theta (every joint, bending included)
    m["arm_motion_cost_rad2"] = float(dq[:n_arm] @ dq[:n_arm])  # the arm's joints only
    if q.shape[1] > n_arm:  # a flexible scope's bending angles follow the arm joints
        bend = q[:, n_arm:]
        m["peak_abs_bend_deg"] = float(np.degrees(np.abs(bend).max()))
        m["final_abs_bend_deg"] = float(np.degrees(np.abs(bend[-1]).max()))
    m["lambda_initial"] = float(trace["lam"].iloc[0])
    m["lambda_final"] = float(trace["lam"].iloc[-1])
    m["lambda_min"] = float(trace["lam"].min())
    m["lambda_max"] = float(trace["lam"].max())
    m["lambda_range"] = float(trace["lam"].max() - trace["lam"].min())
    m["min_sigma_min"] = float(trace["sigma_min"].min())
    m["t_min_sigma_min_s"] = float(trace["t"].iloc[int(np.nanargmin(trace["sigma_min"].to_numpy()))]) if trace["sigma_min"].notna().any() else float("nan")
    if sigma_max is not None and len(sigma_max):
        with np.errstate(divide="ignore", invalid="ignore"):
            cond = sigma_max / trace["sigma_min"].to_numpy()[: len(sigma_max)]
        m["max_condition_number"] = float(np.nanmax(cond)) if np.isfinite(cond).any() else float("nan")
    if step_us is not None and np.isfinite(step_us).any():
        m["median_step_us"] = float(np.nanmedian(step_us))  # wall clock: not reproducible bit for bit
    m["steps"] = int(len(trace))
    m["fallback_steps"] = int(fallback_steps)
    m["steps_not_visible"] = int((~trace["visible"]).sum())
    m["always_visible"] = bool(trace["visible"].all())
    m["termination_reason"] = reason
    m["termination_t_s"] = float(t_end)
    m["failure_t_s"] = float("nan") if reason == "completed" else float(t_end)
    m["completed"] = reason == "completed"
    return m


def final_feature_errors(metrics: dict) -> list[tuple[str, float, str]]:
    """(feature name, final |error|, unit) of each feature, in the feature set's order.

    The metric keys are ``final_abs_feature_error_<name>_<unit>`` (:func:`rcmbench.metrics.compute_metrics`)."""
    out = []
    for key, value in metrics.items():
        if key.startswith(FEATURE_PREFIX):
            name, _, unit = key[len(FEATURE_PREFIX):].rpartition("_")
            out.append((name, float(value), unit))
    return out


def feature_error_text(metrics: dict) -> str:
    """``u 10.2 px, v 0.496 px, s3 6.98 mm, alpha 2.45 deg``: each final feature error named, with its unit."""
    return ", ".join(f"{name} {value:.3g} {unit}" for name, value, unit in final_feature_errors(metrics))
