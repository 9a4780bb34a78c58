"""RCM 4 (the VFI) against closed-loop RCM 2, in both of its forms: what the freedom of r_max buys, and
whether each form keeps its bound at the benchmark's time step, measured.

Runs the bundled case file ``cases/vfi.toml`` (QP 2 on the line, the helix and the figure eight at
r_max = 0.5, 1, 2, 5 mm beside RCM 2; QP 1 and QP 3 at 1 mm on the line) in the polygon form (the
default) and each VFI run again in the squared form (``rcm.form = "squared"``, Marinho et al.'s rows);
then a start with a large feature error (the static target, a 30 px, -30 px error, from the shaft
exactly through the trocar) at r_max = 0.5 and 1 mm, both forms; then the line at 1 mm with smaller
control periods, both forms. The squared form bounds the *rate* of the squared distance in continuous
time (its row is empty at d = 0), so its peak pivot distance exceeds r_max by what one period's motion
adds, shrinking with dt; the polygon form is kept in discrete time (rcm/vfi.py). Every number in the
report's section comes from these runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rcmbench.bounds import exceeded_text
from rcmbench.case_runs import run_cases
from rcmbench.cases import Case, load_case
from rcmbench.config import bundled_dir, validate_scenario
from rcmbench.rcm.vfi import FORMS

DT_STUDY = (0.1, 0.01, 0.001)  # [s] control periods of the discretisation study (line, QP 2, r_max = 1 mm)
START_ERROR_PX = (30.0, -30.0)  # the large-error start's feature error (u, v) [px]
START_R_MAX = (0.5, 1.0)  # [mm]
FEATURES = (("u_c", "px"), ("v_c", "px"), ("s3", "mm"), ("alpha", "deg"))


@dataclass
class VfiStudy:
    rows: list[dict] = field(default_factory=list)  # one per run of vfi.toml, and its squared-form twin
    start_rows: list[dict] = field(default_factory=list)  # the large-error start
    dt_rows: list[dict] = field(default_factory=list)  # the discretisation study
    index: list[dict] = field(default_factory=list)  # index.csv's rows of every run (a failed one too)


def _row(name: str, sc, r) -> dict:
    m, tr = r.metrics, r.trace
    err = np.abs(tr[[f"s{i}" for i in range(1, 5)]].to_numpy() - tr[[f"sd{i}" for i in range(1, 5)]].to_numpy())
    r_max = sc.rcm.r_max
    vfi = sc.rcm.model == "vfi"
    row = {"run": name, "motion": name.split("_")[0], "model": "VFI" if vfi else "RCM 2",
           "form": (sc.rcm.form or "polygon") if vfi else "-", "r_max_mm": r_max, "controller": sc.controller.name, "dt_s": sc.dt,
           "termination": f"{r.termination.reason} at {r.termination.t:.1f} s",
           "peak_d_pivot_mm": m["peak_d_pivot_mm"],
           "peak_over_r_max": m["peak_d_pivot_mm"] / r_max if r_max else float("nan"),
           "steps_outside_pct": 100.0 * float(np.mean(tr["d_pivot"] > r_max)) if r_max else float("nan"),
           "arm_motion_cost_rad2": m["arm_motion_cost_rad2"], "fallback_steps": m["fallback_steps"],
           "bound_exceeded": exceeded_text(r.bound_exceeded)}
    for i, (f, unit) in enumerate(FEATURES):
        row[f"rms_{f}_{unit}"] = float(np.sqrt(np.nanmean(err[:, i] ** 2)))
    return row


def _squared(sc) -> dict:
    return dict(sc.model_dump(), rcm=dict(sc.rcm.model_dump(), form="squared"))


def study_cases() -> tuple[Case, Case, Case]:
    """The study's three sets of runs, each as a case with id ``vfi``: the runs of ``cases/vfi.toml`` with a
    squared-form twin of each VFI run (``<run>_sq``); the large-error start, both forms; the line at
    r_max = 1 mm with each control period of :data:`DT_STUDY`, both forms."""
    case = load_case(bundled_dir("cases") / "vfi.toml")
    runs = {}
    for name, sc in case.scenarios.items():
        runs[name] = sc
        if sc.rcm.model == "vfi":
            runs[f"{name}_sq"] = validate_scenario(dict(_squared(sc), name=f"{name}_sq"))
    line = case.scenarios["line_vfi_1p0"]
    desired = list(line.features.desired)
    desired[0] += START_ERROR_PX[0]
    desired[1] += START_ERROR_PX[1]
    start = dict(line.model_dump(), T=3.0, features=dict(line.features.model_dump(), desired=desired),
                 trajectory={"kind": "static", "position": list(line.trajectory.start)})
    start_runs = {}
    for r_max in START_R_MAX:
        for form in FORMS:
            name = f"start_vfi_{r_max:g}".replace(".", "p") + ("_sq" if form == "squared" else "")
            start_runs[name] = validate_scenario(dict(start, name=name, rcm={"model": "vfi", "r_max": r_max,
                                                                             "eta": 1.0, "form": form}))
    dt_runs = {}
    for dt in DT_STUDY:
        for form in FORMS:
            name = f"line_vfi_1p0_dt{dt:g}" + ("_sq" if form == "squared" else "")
            dt_runs[name] = validate_scenario(dict(line.model_dump(), dt=dt, name=name,
                                                   rcm=dict(line.rcm.model_dump(), form=form)))
    return Case(case.spec, runs, case.source), Case(case.spec, start_runs, case.source), Case(case.spec, dt_runs, case.source)


def vfi_study(out: Path | None = None, progress=None) -> VfiStudy:
    """Run the study; with ``out``, each run's folder goes to ``out/vfi/<run>``; ``progress(name)``
    after each run (:func:`study_size` of them). A run that fails is in :attr:`VfiStudy.index` with
    its error and in none of the tables."""
    study = VfiStudy()
    for rows, case in zip((study.rows, study.start_rows, study.dt_rows), study_cases()):
        results, _, index = run_cases([case], out, progress)
        rows += [_row(name, case.scenarios[name], r) for (_, name), r in results.items()]
        study.index += index
    return study


def worst_over_r_max(rows: list[dict], form: str) -> float:
    """The largest peak d_pivot / r_max of the VFI runs of ``form`` in ``rows``."""
    return max((r["peak_over_r_max"] for r in rows if r["form"] == form), default=float("nan"))


def study_size() -> int:
    """How many runs :func:`vfi_study` makes."""
    return sum(len(c.scenarios) for c in study_cases())


def effects(study: VfiStudy) -> list[str]:
    """Per motion, what the largest r_max changes against RCM 2 (QP 2): tracking and joint motion."""
    out = []
    for motion in dict.fromkeys(r["motion"] for r in study.rows):
        rows = [r for r in study.rows if r["motion"] == motion and r["controller"] == "qp2"]
        ref = next((r for r in rows if r["model"] == "RCM 2"), None)
        vfi = max((r for r in rows if r["form"] == "polygon"), key=lambda r: r["r_max_mm"], default=None)
        if ref is None or vfi is None:
            continue
        pct = lambda a, b: 100.0 * (a - b) / b if b else float("nan")  # noqa: E731
        out.append(f"{motion}: at r_max = {vfi['r_max_mm']:g} mm the RMS u_c error is {vfi['rms_u_c_px']:.2f} px "
                   f"against {ref['rms_u_c_px']:.2f} px ({pct(vfi['rms_u_c_px'], ref['rms_u_c_px']):+.0f} %), the RMS "
                   f"s3 error {vfi['rms_s3_mm']:.2f} mm against {ref['rms_s3_mm']:.2f} mm, and the joint motion "
                   f"DeltaTheta'DeltaTheta {vfi['arm_motion_cost_rad2']:.4f} against "
                   f"{ref['arm_motion_cost_rad2']:.4f} rad^2 ({pct(vfi['arm_motion_cost_rad2'], ref['arm_motion_cost_rad2']):+.0f} %)")
    return out


HEADER = ["run", "model (form)", "r_max [mm]", "controller", "dt [s]", "termination", "peak d_pivot [mm]",
          "peak / r_max", "steps with d_pivot > r_max [%]", "RMS u_c error [px]", "RMS v_c error [px]",
          "RMS s3 error [mm]", "RMS alpha error [deg]", "DeltaTheta'DeltaTheta [rad^2]", "fallback steps"]


def table_rows(rows: list[dict]) -> list[list[str]]:
    f = lambda v, p=3: "n/a" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.{p}f}"  # noqa: E731
    return [[r["run"], r["model"] if r["form"] == "-" else f"{r['model']} ({r['form']})", "-" if r["r_max_mm"] is None else f"{r['r_max_mm']:g}", r["controller"],
             f"{r['dt_s']:g}", r["termination"], f(r["peak_d_pivot_mm"]), f(r["peak_over_r_max"], 2),
             f(r["steps_outside_pct"], 0), f(r["rms_u_c_px"], 2), f(r["rms_v_c_px"], 2), f(r["rms_s3_mm"], 2),
             f(r["rms_alpha_deg"], 2), f(r["arm_motion_cost_rad2"], 4), str(r["fallback_steps"])] for r in rows]
