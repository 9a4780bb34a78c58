"""RCM 4 (the VFI) against closed-loop RCM 2: what the freedom of r_max buys, measured.

Runs the bundled case file ``cases/vfi.toml`` (QP 2 on the line, the helix and the figure eight at
r_max = 0.5, 1, 2, 5 mm beside RCM 2; QP 1 and QP 3 at 1 mm on the line), then the line at 1 mm
with smaller control periods: the VFI bounds the *rate* of the squared distance (first order), so
the peak pivot distance exceeds r_max by what one period's motion adds; it shrinks with dt.
Every number in the report's section comes from these runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rcmbench.case_runs import run_cases
from rcmbench.cases import Case, load_case
from rcmbench.config import bundled_dir, validate_scenario

DT_STUDY = (0.1, 0.01, 0.001)  # [s] control periods of the discretisation study (line, QP 2, r_max = 1 mm)
FEATURES = (("u_c", "px"), ("v_c", "px"), ("s3", "mm"), ("alpha", "deg"))


@dataclass
class VfiStudy:
    rows: list[dict] = field(default_factory=list)  # one per run of vfi.toml
    dt_rows: list[dict] = field(default_factory=list)  # the discretisation study
    index: list[dict] = field(default_factory=list)  # index.csv's rows of every run (a failed one too)


def _row(name: str, sc, r) -> dict:
    m, tr = r.metrics, r.trace
    err = np.abs(tr[[f"s{i}" for i in range(1, 5)]].to_numpy() - tr[[f"sd{i}" for i in range(1, 5)]].to_numpy())
    r_max = sc.rcm.r_max
    row = {"run": name, "motion": name.split("_")[0], "model": "RCM 2" if sc.rcm.model == "rcm2" else "VFI",
           "r_max_mm": r_max, "controller": sc.controller.name, "dt_s": sc.dt,
           "termination": f"{r.termination.reason} at {r.termination.t:.1f} s",
           "peak_d_pivot_mm": m["peak_d_pivot_mm"],
           "peak_over_r_max": m["peak_d_pivot_mm"] / r_max if r_max else float("nan"),
           "steps_outside_pct": 100.0 * float(np.mean(tr["d_pivot"] > r_max)) if r_max else float("nan"),
           "arm_motion_cost_rad2": m["arm_motion_cost_rad2"], "fallback_steps": m["fallback_steps"]}
    for i, (f, unit) in enumerate(FEATURES):
        row[f"rms_{f}_{unit}"] = float(np.sqrt(np.nanmean(err[:, i] ** 2)))
    return row


def study_cases() -> tuple[Case, Case]:
    """The study's two sets of runs, each as a case with id ``vfi``: the runs of ``cases/vfi.toml``, and
    the line at r_max = 1 mm with each control period of :data:`DT_STUDY`."""
    case = load_case(bundled_dir("cases") / "vfi.toml")
    base = case.scenarios["line_vfi_1p0"].model_dump()
    dt_runs = {}
    for dt in DT_STUDY:
        name = f"line_vfi_1p0_dt{dt:g}"
        dt_runs[name] = validate_scenario(dict(base, dt=dt, name=name))
    return case, Case(case.spec, dt_runs, case.source)


def vfi_study(out: Path | None = None, progress=None) -> VfiStudy:
    """Run the study; with ``out``, each run's folder goes to ``out/vfi/<run>``; ``progress(name)``
    after each run (:func:`study_size` of them). A run that fails is in :attr:`VfiStudy.index` with
    its error and in neither table."""
    study = VfiStudy()
    for rows, case in zip((study.rows, study.dt_rows), study_cases()):
        results, _, index = run_cases([case], out, progress)
        rows += [_row(name, case.scenarios[name], r) for (_, name), r in results.items()]
        study.index += index
    return study


def study_size() -> int:
    """How many runs :func:`vfi_study` makes."""
    return sum(len(c.scenarios) for c in study_cases())


def effects(study: VfiStudy) -> list[str]:
    """Per motion, what the largest r_max changes against RCM 2 (QP 2): tracking and joint motion."""
    out = []
    for motion in dict.fromkeys(r["motion"] for r in study.rows):
        rows = [r for r in study.rows if r["motion"] == motion and r["controller"] == "qp2"]
        ref = next((r for r in rows if r["model"] == "RCM 2"), None)
        vfi = max((r for r in rows if r["model"] == "VFI"), key=lambda r: r["r_max_mm"], default=None)
        if ref is None or vfi is None:
            continue
        pct = lambda a, b: 100.0 * (a - b) / b if b else float("nan")  # noqa: E731
        out.append(f"{motion}: at r_max = {vfi['r_max_mm']:g} mm the RMS u_c error is {vfi['rms_u_c_px']:.2f} px "
                   f"against {ref['rms_u_c_px']:.2f} px ({pct(vfi['rms_u_c_px'], ref['rms_u_c_px']):+.0f} %), the RMS "
                   f"s3 error {vfi['rms_s3_mm']:.2f} mm against {ref['rms_s3_mm']:.2f} mm, and the joint motion "
                   f"DeltaTheta'DeltaTheta {vfi['arm_motion_cost_rad2']:.4f} against "
                   f"{ref['arm_motion_cost_rad2']:.4f} rad^2 ({pct(vfi['arm_motion_cost_rad2'], ref['arm_motion_cost_rad2']):+.0f} %)")
    return out


HEADER = ["run", "model", "r_max [mm]", "controller", "dt [s]", "termination", "peak d_pivot [mm]",
          "peak / r_max", "steps with d_pivot > r_max [%]", "RMS u_c error [px]", "RMS v_c error [px]",
          "RMS s3 error [mm]", "RMS alpha error [deg]", "DeltaTheta'DeltaTheta [rad^2]", "fallback steps"]


def table_rows(rows: list[dict]) -> list[list[str]]:
    f = lambda v, p=3: "n/a" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.{p}f}"  # noqa: E731
    return [[r["run"], r["model"], "-" if r["r_max_mm"] is None else f"{r['r_max_mm']:g}", r["controller"],
             f"{r['dt_s']:g}", r["termination"], f(r["peak_d_pivot_mm"]), f(r["peak_over_r_max"], 2),
             f(r["steps_outside_pct"], 0), f(r["rms_u_c_px"], 2), f(r["rms_v_c_px"], 2), f(r["rms_s3_mm"], 2),
             f(r["rms_alpha_deg"], 2), f(r["arm_motion_cost_rad2"], 4), str(r["fallback_steps"])] for r in rows]
