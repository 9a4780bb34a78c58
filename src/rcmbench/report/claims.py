"""The paper's claims (SPEC section 8), each checked by a stated numeric criterion.

Every claim reads the run metrics (``run.json``'s ``metrics``) and, where a claim is about a
time window, the trace. A claim that fails is reported failing, with the numbers.

Each claim also carries its margin: how far its measured numbers are from its thresholds, in
each criterion's own units relative to the threshold, (T - x) / T for ``x <= T`` and
(x - T) / T for ``x >= T``; a yes/no condition counts +1 or -1; "and" takes the smallest
margin, "or" the largest. A claim holds exactly when its margin is >= 0 (> 0 for a strict
inequality). C1.3 at 0.961 mm against 1 mm has margin 0.039.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
import pandas as pd

MOVING = "features converged at T (each error <= half its initial value or within 2 px, 2 px, 1 mm, 3 deg)"


@dataclass
class Claim:
    id: str
    claim: str
    paper: str
    measured: str
    criterion: str
    passed: bool
    margin: float = float("nan")  # relative distance to the criterion's thresholds (module docstring)

    def as_json(self) -> dict:
        d = asdict(self)
        d["pass"] = bool(d.pop("passed"))
        return d


@dataclass
class RunView:
    """What a claim may read of one run."""

    metrics: dict
    trace: pd.DataFrame


Runs = dict[tuple[str, str], RunView]


def lateral_peak(m: dict) -> float:
    """Peak lateral RCM error [mm]: the larger of the peak |e_x|, |e_y| in {rcm}."""
    return max(m["peak_abs_ercm_rx_mm"], m["peak_abs_ercm_ry_mm"])


def flag(ok: bool) -> float:
    """Margin of a yes/no condition: +1 or -1."""
    return 1.0 if ok else -1.0


def _defined(ms) -> list[float]:
    return [-1.0 if np.isnan(m) else float(m) for m in ms]  # an undefined number fails its criterion


def every(*ms: float) -> float:
    """Margin of "and": the smallest."""
    return min(_defined(ms))


def any_of(*ms: float) -> float:
    """Margin of "or": the largest."""
    return max(_defined(ms))


BOUND = 1e6  # margins are kept within +/- this (a threshold near 0 would give any size)


def _relative(d: float, t: float) -> float:
    return float(np.clip(d / t, -BOUND, BOUND))


def at_most(x: float, t: float) -> float:
    """Margin of ``x <= t``: (t - x) / t (for t <= 0, +1 or -1)."""
    return _relative(t - x, t) if t > 0 else flag(x <= t)


def at_least(x: float, t: float) -> float:
    """Margin of ``x >= t``: (x - t) / t (for t <= 0, +1 or -1)."""
    return _relative(x - t, t) if t > 0 else flag(x >= t)


def below(x: float, t: float) -> float:
    """Margin of ``x < t``: (t - x) / t (for t <= 0, +1 or -1)."""
    return _relative(t - x, t) if t > 0 else flag(x < t)


def converged(m: dict) -> float:
    """Margin of "features converged" (:mod:`rcmbench.metrics`)."""
    return float(m.get("features_convergence_margin", flag(m["features_converged"])))


def _conv(m: dict) -> str:
    """The final feature errors; for a run that ended early, where and why (the errors are that step's)."""
    keys = [k for k in m if k.startswith("final_abs_feature_error_")]
    return ", ".join(f"{k.rsplit('_', 2)[1]} {m[k]:.3g} {k.rsplit('_', 1)[1]}" for k in keys) + _end(m, ": its last step's errors")


def _end(m: dict, what: str = "") -> str:
    """`` (the run ended rcm_lost at 1.3 s<what>)`` for a run that did not complete, else nothing."""
    return "" if m["termination_reason"] == "completed" else (
        f" (the run ended {m['termination_reason']} at {m['termination_t_s']:.1f} s{what})")


def converged_by_end(m: dict) -> tuple[bool, float]:
    """(passed, margin) of "the features converge" for a claim: at T for a run that completed; for one that
    ended early (e.g. ``rcm_lost`` at termination.max_pivot), the same test at its last step, since the run
    cannot be judged at a T it did not reach (the report says so beside the claims)."""
    if m["termination_reason"] == "completed":
        return bool(m["features_converged"]), converged(m)
    return bool(m.get("features_converged_at_end", False)), float(m.get("features_convergence_margin_at_end", -1.0))


def _fmt(x: float, unit: str = "mm", digits: int = 3) -> str:
    return "n/a" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{digits}g} {unit}".strip()


def after(run: RunView, t0: float) -> pd.DataFrame:
    return run.trace[run.trace["t"] > t0]


def failure_after_40s(run: RunView) -> tuple[bool, str, float]:
    """C4.2 / C4.3: after 40 s, d_pivot >= 5 mm, or the target leaves the view, or the run fails
    (and the margin of that "or")."""
    late = after(run, 40.0)
    big = late[late["d_pivot"] >= 5.0]
    lost = late[~late["visible"]]
    m = run.metrics
    t_big = float(big["t"].iloc[0]) if len(big) else np.nan
    t_lost = float(lost["t"].iloc[0]) if len(lost) else np.nan
    failed = m["termination_reason"] != "completed" and m["termination_t_s"] > 40.0
    ok = len(big) > 0 or len(lost) > 0 or failed
    late_peak = float(late["d_pivot"].max()) if len(late) else 0.0
    margin = any_of(at_least(late_peak, 5.0), flag(len(lost) > 0 or failed))
    text = (
        f"d_pivot >= 5 mm from {_fmt(t_big, 's')}; target out of view from {_fmt(t_lost, 's')}; "
        f"run {m['termination_reason']} at {m['termination_t_s']:.1f} s; peak d_pivot {m['peak_d_pivot_mm']:.1f} mm"
    )
    return ok, text, margin


def _c1_1(r: Runs) -> Claim:
    a, b = r[("case1", "rcm1_s_plane")].metrics, r[("case1", "rcm1_rcm_plane")].metrics
    (ok_a, mar_a), (ok_b, mar_b) = converged_by_end(a), converged_by_end(b)
    return Claim("C1.1", "Case 1: the visual task converges with both tangent planes.", "converges (Fig. 4b)",
                 f"s-plane: {_conv(a)}; rcm-plane: {_conv(b)}", MOVING, ok_a and ok_b, every(mar_a, mar_b))


def _c1_2(r: Runs) -> Claim:
    s, p = lateral_peak(r[("case1", "rcm1_s_plane")].metrics), lateral_peak(r[("case1", "rcm1_rcm_plane")].metrics)
    return Claim("C1.2", "s-plane: large lateral (x, y) RCM error accumulates during insertion.", "significant x, y errors (Fig. 4a)",
                 f"s-plane peak lateral {s:.3f} mm, rcm-plane {p:.3f} mm (ratio {s / p:.1f})" if p > 0 else
                 f"s-plane peak lateral {s:.3f} mm, rcm-plane {p:.3f} mm",
                 "s-plane peak lateral >= 2 mm and >= 3x the rcm-plane's", s >= 2.0 and s >= 3.0 * p,
                 every(at_least(s, 2.0), at_least(s, 3.0 * p)))


def _c1_3(r: Runs) -> Claim:
    m = r[("case1", "rcm1_rcm_plane")].metrics
    return Claim("C1.3", "rcm-plane: small lateral errors.", "max 0.63 mm (x), -0.43 mm (y)",
                 f"peak |e_x| {m['peak_abs_ercm_rx_mm']:.3f} mm, peak |e_y| {m['peak_abs_ercm_ry_mm']:.3f} mm",
                 "rcm-plane peak lateral <= 1 mm", lateral_peak(m) <= 1.0, at_most(lateral_peak(m), 1.0))


def _c2_1(r: Runs) -> Claim:
    a, b = r[("case2", "rcm3_n2")].metrics, r[("case2", "rcm3_n3")].metrics
    (ok_a, mar_a), (ok_b, mar_b) = converged_by_end(a), converged_by_end(b)
    return Claim("C2.1", "Case 2: both N_rcm converge.", "converges (Fig. 5b)", f"N_rcm = 2: {_conv(a)}; N_rcm = 3: {_conv(b)}",
                 MOVING, ok_a and ok_b, every(mar_a, mar_b))


def _c2_2(r: Runs) -> Claim:
    m = r[("case2", "rcm3_n2")].metrics
    ax, lat = m["peak_abs_ercm_rz_mm"], lateral_peak(m)
    return Claim("C2.2", "N_rcm = 2: axial (z) error > 20 mm while x, y stay small.", "z error exceeding 20 mm",
                 f"peak axial {ax:.2f} mm, peak lateral {lat:.3f} mm", "peak axial > 20 mm and peak lateral <= 10 % of it",
                 ax > 20.0 and lat <= 0.1 * ax, every(at_least(ax, 20.0), at_most(lat, 0.1 * ax)))


def _c2_3(r: Runs) -> Claim:
    m = r[("case2", "rcm3_n3")].metrics
    peaks = [m[f"peak_abs_ercm_r{a}_mm"] for a in "xyz"]
    return Claim("C2.3", "N_rcm = 3: small in all axes.", "small in all directions",
                 "peak |e_x|, |e_y|, |e_z| = " + ", ".join(f"{p:.3f}" for p in peaks) + " mm", "all axes <= 1 mm", max(peaks) <= 1.0,
                 every(*(at_most(p, 1.0) for p in peaks)))


OPEN = (("rcm1", "RCM 1"), ("rcm2_open", "RCM 2 (0)"), ("rcm3_open", "RCM 3 (0)"))
CLOSED = (("rcm2_closed", "RCM 2"), ("rcm3_closed", "RCM 3"))


def _c3_1(r: Runs) -> Claim:
    ms = {lbl: r[("case3", n)].metrics for n, lbl in OPEN}
    finals = {lbl: m["final_norm_ercm_mm"] for lbl, m in ms.items()}
    axial = {lbl: m["peak_abs_ercm_rz_mm"] for lbl, m in ms.items()}
    ok = all(v >= 0.05 for v in finals.values()) and max(axial, key=axial.get) == "RCM 3 (0)"
    others = max(v for k, v in axial.items() if k != "RCM 3 (0)")
    margin = every(*(at_least(v, 0.05) for v in finals.values()), at_least(axial["RCM 3 (0)"], others))
    return Claim("C3.1", "Open loop: non-zero steady-state error after the task converges; RCM 3 (0) shows axial drift.",
                 "residual lateral errors; axial drift, particularly RCM 3 (0)",
                 "final |e|: " + ", ".join(f"{k} {v:.3f} mm" for k, v in finals.items())
                 + "; peak axial: " + ", ".join(f"{k} {v:.3f} mm" for k, v in axial.items()),
                 "each open-loop final |e| >= 0.05 mm; RCM 3 (0) has the largest axial error", ok, margin)


def _c3_2(r: Runs) -> Claim:
    ms = {lbl: r[("case3", n)].metrics for n, lbl in CLOSED}
    ok = all(m["peak_norm_ercm_mm"] <= 1.0 and m["final_norm_ercm_mm"] <= 0.05 for m in ms.values())
    margin = every(*(every(at_most(m["peak_norm_ercm_mm"], 1.0), at_most(m["final_norm_ercm_mm"], 0.05)) for m in ms.values()))
    return Claim("C3.2", "Closed loop: error -> ~0, sub-millimetre throughout.", "near zero, sub-millimetre",
                 "; ".join(f"{k}: peak {m['peak_norm_ercm_mm']:.3f} mm, final {m['final_norm_ercm_mm']:.4f} mm" for k, m in ms.items()),
                 "closed loop peak |e| <= 1 mm and final <= 0.05 mm", ok, margin)


CASE4 = ("ik", "pi1", "pi2", "qp1", "qp2", "qp3")


def _c4_1(r: Runs) -> Claim:
    ms = {n: r[("case4a", n)].metrics for n in CASE4}
    peaks_ok = all(m["peak_norm_ercm_mm"] <= 1.0 for m in ms.values())
    ik_ok = ms["ik"]["final_norm_ercm_mm"] >= 0.05
    rest_ok = all(ms[n]["final_norm_ercm_mm"] <= 0.05 for n in CASE4[1:])
    margin = every(*(at_most(m["peak_norm_ercm_mm"], 1.0) for m in ms.values()),
                   at_least(ms["ik"]["final_norm_ercm_mm"], 0.05),
                   *(at_most(ms[n]["final_norm_ercm_mm"], 0.05) for n in CASE4[1:]))
    return Claim("C4.1", "Case 4 s1: all six keep small errors; IK keeps a steady-state error; the five closed-loop "
                 "controllers peak at about 0.5 mm and converge to ~0.", "peak ~0.5 mm, IK steady-state error",
                 "; ".join(f"{n.upper()}: peak {m['peak_norm_ercm_mm']:.3f}, final {m['final_norm_ercm_mm']:.4f} mm" for n, m in ms.items()),
                 "all six peak <= 1 mm; IK final >= 0.05 mm; the other five final <= 0.05 mm", peaks_ok and ik_ok and rest_ok, margin)


def _c4_2(r: Runs) -> Claim:
    ok, text, margin = failure_after_40s(r[("case4b", "pi1")])
    return Claim("C4.2", "Helix: PI 1 fails shortly after passing a singular configuration (around 50 s).",
                 "fails around 50 s (snapshots 44.2 s, 48 s)", text,
                 "after 40 s: d_pivot >= 5 mm, or the target leaves the view, or the run fails", ok, margin)


def _c4_3(r: Runs) -> Claim:
    ok, text, margin = failure_after_40s(r[("case4b", "ik")])
    return Claim("C4.3", "Helix: IK fails similarly.", "similar failure", text,
                 "after 40 s: d_pivot >= 5 mm, or the target leaves the view, or the run fails", ok, margin)


def _c4_4(r: Runs) -> Claim:
    m = r[("case4b", "qp1")].metrics
    ok = m["completed"] and m["peak_d_pivot_mm"] <= 2.0 and m["always_visible"] and m["features_converged"]
    margin = every(flag(m["completed"]), at_most(m["peak_d_pivot_mm"], 2.0), flag(m["always_visible"]), converged(m))
    return Claim("C4.4", "Helix: QP 1 keeps the task and the RCM, with transient fluctuations near the singularity.",
                 "task and RCM kept", f"{m['termination_reason']} at {m['termination_t_s']:.1f} s; peak d_pivot "
                 f"{m['peak_d_pivot_mm']:.3f} mm; always in view: {m['always_visible']}; {_conv(m)}; "
                 f"fallback steps {m['fallback_steps']}",
                 "completes 60 s, peak d_pivot <= 2 mm, target always in view, " + MOVING, ok, margin)


def _c5_1(r: Runs) -> Claim:
    m = r[("case5", "rcm2_n3")].metrics
    return Claim("C5.1", "Case 5, RCM 2 N_rcm = 3: lambda stays at 0.66.", "constant 0.66",
                 f"lambda {m['lambda_initial']:.3f} -> {m['lambda_final']:.3f}, range {m['lambda_range']:.4f}",
                 "lambda range <= 0.005", m["lambda_range"] <= 0.005, at_most(m["lambda_range"], 0.005))


def _c5_2(r: Runs) -> Claim:
    m = r[("case5", "rcm2_n2")].metrics
    rise = m["lambda_final"] - m["lambda_initial"]
    return Claim("C5.2", "RCM 2 N_rcm = 2: lambda rises 0.66 -> 0.78 (retraction).", "0.66 -> 0.78",
                 f"lambda {m['lambda_initial']:.3f} -> {m['lambda_final']:.3f} (change {rise:+.3f}){_end(m)}",
                 "lambda rises >= 0.05, the shaft kept in the trocar (the run completes)", rise >= 0.05 and m["completed"],
                 every(at_least(rise, 0.05), flag(m["completed"])))


def _c5_3(r: Runs) -> Claim:
    a, b = r[("case5", "rcm2_n2")].metrics, r[("case5", "rcm2_n3")].metrics
    ca, cb = a["joint_motion_cost_rad2"], b["joint_motion_cost_rad2"]
    return Claim("C5.3", "Joint-motion cost: N_rcm = 2 below N_rcm = 3.", "0.04 (N_rcm = 2) < 0.07 (N_rcm = 3)",
                 f"{ca:.3f} rad^2 (N_rcm = 2) vs {cb:.3f} rad^2 (N_rcm = 3)", "DeltaTheta'DeltaTheta(N_rcm = 2) < (N_rcm = 3)", ca < cb,
                 below(ca, cb))


def _c5_4(r: Runs) -> Claim:
    a, b = r[("case5", "rcm3_free")].metrics, r[("case5", "rcm3_const")].metrics
    rise = a["lambda_final"] - a["lambda_initial"]
    return Claim("C5.4", "RCM 3 free lambda: lambda rises like C5.2; constant lambda holds it.", "similar increase; constant",
                 f"free: {a['lambda_initial']:.3f} -> {a['lambda_final']:.3f} ({rise:+.3f}){_end(a)}; constant: range "
                 f"{b['lambda_range']:.4f}",
                 "free lambda rises >= 0.05, the shaft kept in the trocar (the run completes); constant lambda range <= 0.005",
                 rise >= 0.05 and a["completed"] and b["lambda_range"] <= 0.005,
                 every(at_least(rise, 0.05), flag(a["completed"]), at_most(b["lambda_range"], 0.005)))


CLAIMS: list[Callable[[Runs], Claim]] = [
    _c1_1, _c1_2, _c1_3, _c2_1, _c2_2, _c2_3, _c3_1, _c3_2, _c4_1, _c4_2, _c4_3, _c4_4, _c5_1, _c5_2, _c5_3, _c5_4,
]
CLAIM_IDS = [f"C{i}" for i in ("1.1", "1.2", "1.3", "2.1", "2.2", "2.3", "3.1", "3.2", "4.1", "4.2", "4.3", "4.4", "5.1", "5.2", "5.3", "5.4")]


def evaluate_claims(runs: Runs) -> list[Claim]:
    """Every claim; one whose run has no results (a KeyError from ``runs``) fails, saying why."""
    out = []
    for cid, f in zip(CLAIM_IDS, CLAIMS):
        try:
            out.append(f(runs))
        except KeyError as e:
            out.append(Claim(cid, "(see SPEC section 8)", "", str(e), "run missing", False, -1.0))
    return out


__all__ = ["CLAIMS", "CLAIM_IDS", "Claim", "RunView", "any_of", "at_least", "at_most", "below", "evaluate_claims", "every", "flag", "lateral_peak"]
