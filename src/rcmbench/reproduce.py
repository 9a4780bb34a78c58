"""The benchmark's main job: re-run every case study of the paper and report against it.

``reproduce(out)`` runs every bundled case (``data/cases``), writes one folder per run
(``trace.parquet``, ``run.json``), ``index.csv``, the figures, ``claims.json``, ``report.md``
and a self-contained ``report.html``. A run that raises is recorded in the index with its error
and the reproduction goes on; claims that need it then fail, saying so.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from rcmbench.api import Result, run
from rcmbench.calibrate import initial_conditions, plausible
from rcmbench.case_runs import run_cases, write_index
from rcmbench.bounds import exceeded_text
from rcmbench.cases import Case, arm_cases, base_case_id, best_cases, best_setups, bundled_cases
from rcmbench.config import DEFAULT_MAX_PIVOT_MM, validate_scenario
from rcmbench.metrics import feature_error_text
from rcmbench.report import figures as F
from rcmbench.report.claims import Claim, RunView, evaluate_claims
from rcmbench.outputs import check_output_folder, write_folder
from rcmbench.report.document import Document, Figure, Heading, Paragraph, Table


@dataclass
class Reproduction:
    out: Path
    results: dict[tuple[str, str], Result]
    errors: dict[tuple[str, str], str]
    claims: list[Claim]
    figures: list[Path] = field(default_factory=list)
    sensitivity: list = field(default_factory=list)
    replays: dict = field(default_factory=dict)
    flexible: dict = field(default_factory=dict)
    robot: str = "ur5"  # the arm of the main cases
    by_robot: dict = field(default_factory=dict)  # arm -> its claims (``--robot all``)
    by_robot_best: dict = field(default_factory=dict)  # arm -> its claims at its own best set-up, when adopted
    posture: list = field(default_factory=list)  # rows of :func:`posture_study` (redundant arms)
    vfi: object = None  # :class:`rcmbench.vfi_study.VfiStudy` (UR5 only)
    robustness: dict | None = None  # :func:`read_robustness` of a robustness folder, when one was given
    wall_time_s: float = 0.0


def _views(results, errors, cases: list[Case] | None = None) -> dict:
    """Claim views keyed by the base case ids (``case1``, ...); of ``cases`` only when given (another
    arm's cases, whose ids carry its suffix)."""
    if cases is None:
        views = {k: RunView(r.metrics, r.trace) for k, r in results.items()}
        return _MissingAware(views, errors)
    keys = {(c.id, n): (base_case_id(c.id), n) for c in cases for n in c.scenarios}
    views = {keys[k]: RunView(r.metrics, r.trace) for k, r in results.items() if k in keys}
    return _MissingAware(views, {keys[k]: e for k, e in errors.items() if k in keys})


class _MissingAware(dict):
    """A claim that reads a run that failed to produce results raises KeyError with the reason."""

    def __init__(self, views, errors):
        super().__init__(views)
        self.errors = errors

    def __missing__(self, key):
        raise KeyError(f"run {key} has no results: {self.errors.get(key, 'not run')}")


def make_figures(cases: list[Case], results, fig_dir: Path) -> dict[str, list[tuple[Path, str]]]:
    """All figures; returns, per case, (png path, caption) pairs for the report."""
    out: dict[str, list[tuple[Path, str]]] = {}
    for case in cases:
        traces = {n: results[(case.id, n)].trace for n in case.scenarios if (case.id, n) in results}
        if not traces:
            continue
        figs = []
        fs = next(iter(case.scenarios.values())).features.set
        base_id = base_case_id(case.id)
        on_ur5 = next(iter(case.scenarios.values())).scene.robot.model == "ur5"
        if base_id == "case4b" and on_ur5:
            zoom_runs = tuple(n for n in traces if results[(case.id, n)].metrics["completed"])
            p = F.rcm_error_figure(case, traces, fig_dir / f"{case.id}_rcm_error", zoom=(40.0, 60.0), zoom_runs=zoom_runs)
            figs.append((p[0], f"{case.spec.title}: RCM error in {{rcm}} [mm] vs time, with zoom-in on 40-60 s for the runs that complete."))
            ref = "qp1" if "qp1" in traces else next(iter(traces))
            L_rod = case.scenarios[ref].scene.scope.L_rod * 1e-3
            p = F.singularity_figure(case, traces, fig_dir / f"{case.id}_singularity", L_rod, ref)
            figs.append((p[0], "Smallest singular value of [J_t; J_rcm], the factors of det(bJ_b) (elbow, wrist, shoulder) and the insertion L_in along QP 1."))
        elif base_id == "case4b":
            zoom_runs = tuple(n for n in traces if results[(case.id, n)].metrics["completed"])
            p = F.rcm_error_figure(case, traces, fig_dir / f"{case.id}_rcm_error", zoom=(40.0, 60.0), zoom_runs=zoom_runs)
            figs.append((p[0], f"{case.spec.title}: RCM error in {{rcm}} [mm] vs time, with zoom-in on 40-60 s for the runs that complete."))
        else:
            p = F.rcm_error_figure(case, traces, fig_dir / f"{case.id}_rcm_error")
            figs.append((p[0], f"{case.spec.title}: RCM error in {{rcm}} [mm] vs time."))
        p = F.features_figure(case, traces, fig_dir / f"{case.id}_features", fs)
        figs.append((p[0], f"{case.spec.title}: features vs time (desired dotted)."))
        if base_id == "case5":
            p = F.lambda_figure(case, traces, fig_dir / f"{case.id}_lambda")
            figs.append((p[0], "Case 5: lambda vs time."))
            runs = tuple(n for n in ("rcm2_n2", "rcm2_n3") if n in traces)
            p = F.joint_change_figure(case, traces, fig_dir / f"{case.id}_joints", runs)
            figs.append((p[0], "Case 5: joint-angle changes for RCM 2 with N_rcm = 2 and 3."))
        for snap in case.spec.snapshots:
            if snap.run not in traces:
                continue
            for t in snap.times:
                p = F.snapshot_figure(case, snap.run, traces[snap.run], t, fig_dir / f"{case.id}_{snap.run}_snapshot_{t:g}s".replace(".", "p"))
                figs.append((p[0], f"{case.spec.title}: {case.run_spec(snap.run).label} at t = {t:g} s (3-D view and camera image)."))
        out[case.id] = figs
    return out


def _num(x, d=3) -> str:
    try:
        return f"{float(x):.{d}f}"
    except (TypeError, ValueError):
        return str(x)


def build_report(rep: Reproduction, cases: list[Case], figs: dict, ic: dict) -> Document:
    from rcmbench.robot_files import BUNDLED_ARMS

    doc = Document("rcmbench: reproduction of the paper's case studies"
                   + ("" if rep.robot == "ur5" else f" on the {BUNDLED_ARMS[rep.robot].label}"))
    passed = sum(c.passed for c in rep.claims)
    doc.add(Paragraph(
        f"{passed} of {len(rep.claims)} claims reproduced. Every number below comes from the simulations run by "
        "`rcmbench reproduce` in this folder; claims that do not reproduce are shown failing with the measurements. "
        f"Wall time of the whole reproduction, figures included: {rep.wall_time_s:.1f} s."))
    doc.add(Heading("Claims"))
    doc.add(Paragraph("Margin: how far the measured numbers are from the criterion's thresholds, relative to each "
                      "threshold (the smallest over an \"and\", the largest over an \"or\", a yes/no condition "
                      "counting +/-100 %); a claim holds exactly when its margin is not negative. The runs keep "
                      f"every safety bound, the lateral one included (`termination.max_pivot`, {DEFAULT_MAX_PIVOT_MM:g} mm "
                      "by default): a claim that reads a run's final feature errors judges a run that ended early "
                      "(`rcm_lost`) at its last step, and its measurement says where and why the run ended."))
    doc.add(Table(["id", "claim", "paper", "measured", "criterion", "margin [%]", "pass"],
                  [[c.id, c.claim, c.paper, c.measured, c.criterion, f"{100 * c.margin:+.1f}", "PASS" if c.passed else "FAIL"]
                   for c in rep.claims],
                  ["pass" if c.passed else "fail" for c in rep.claims], nowrap=(0, 5, 6)))
    why = explanations(rep.sensitivity, rep.results)
    for c in rep.claims:
        if not c.passed:
            doc.add(Paragraph(f"**{c.id} does not reproduce.** {why.get(c.id, 'See the measurements above.')}"))
    if rep.sensitivity:
        doc.add(Heading("Sensitivity to the unstated parameters", 3))
        doc.add(Paragraph("Re-runs of single case runs with one unstated parameter changed, by this same command."))
        doc.add(Table(["question", "run", "variant", "measured"],
                      [[r.question, r.run, r.variant, r.measured] for r in rep.sensitivity]))

    if rep.robustness is not None:
        add_robustness(doc, rep.robustness, passed)
    if len(rep.by_robot) > 1:
        from rcmbench.robot_files import BUNDLED_ARMS

        doc.add(Heading("Across arms"))
        counts = ", ".join(f"{BUNDLED_ARMS[a].label}: {sum(c.passed for c in cl)}/{len(cl)}" for a, cl in rep.by_robot.items())
        adopted = best_setups()
        best = "; ".join(f"{BUNDLED_ARMS[a].label} {sum(c.passed for c in cl)}/{len(cl)} ({adopted[a]['command']})"
                         for a, cl in rep.by_robot_best.items())
        doc.add(Paragraph(
            "The same cases on every bundled arm, each calibrated so that the camera, the trocar and the target are "
            "exactly where the UR5 paper scene has them (same initial features, same lambda0; `rcmbench calibrate "
            "--robot NAME`), with the same base pose, scope, gains, weights and limits. Claims reproduced: " + counts
            + ". On the 7-DoF arms the RCM and the 4-DoF task leave a null space: PI 1, PI 2 and IK take the "
            "minimum-norm joint velocity of their pseudoinverses, QP 1 the W_u-weighted minimum norm, QP 2 and QP 3 "
            "the W_u regularisation of their costs (no posture task: `controller.posture_gain` is 0 in every case; "
            "the section below measures one)."))
        if best:
            doc.add(Paragraph(
                "The UR5's set-up is not the other arms' best. Each arm's own best set-up, searched by `rcmbench "
                "best-setup --robot NAME` over the same space (its base, mount, scope, gains, weights and limits; "
                "calibrated to the same initial conditions; data/robustness/best_setups.toml), in the column beside "
                "it. Claims reproduced at its own best set-up: " + best + "."))
        doc.add(Table(*robots_table(rep), nowrap=(0,)))
    if rep.posture:
        doc.add(Heading("A posture task on the redundant arms", 3))
        doc.add(Paragraph(
            f"Re-runs of single case runs on the 7-DoF arms with `controller.posture_gain = {POSTURE_GAIN:g}` 1/s (a "
            "joint-centring task served last: in the null space of the tasks for PI 1, PI 2 and IK, as the target of "
            "the W_u effort term for the QPs) beside the same run without it, by this same command. The distance to the "
            "middle of the joint ranges is the sum over the joints of |q - q_mid| at the end [rad]."))
        doc.add(Table(["arm", "run", "posture gain [1/s]", "termination", "peak d_pivot [mm]", "final feature errors",
                       "DeltaTheta'DeltaTheta [rad^2]", "distance to mid-range at T [rad]"], rep.posture))
    if rep.vfi is not None:
        from rcmbench.vfi_study import DT_STUDY, HEADER, START_ERROR_PX, effects, table_rows, worst_over_r_max

        v = rep.vfi
        doc.add(Heading("Beyond the paper: RCM 4, the vector-field inequality"))
        doc.add(Paragraph(
            "The VFI (`rcm.model = \"vfi\"`) replaces the RCM equalities by inequalities, so the shaft may move within "
            "r_max of the trocar instead of through its point. It has two forms. **Polygon** (the default): the trocar's "
            "lateral offset from the shaft in {b}, `delta = [x_b'; y_b'] (p_tro - p_b)`, stays inside the regular 16-gon "
            "inscribed in the r_max disc, `n_k' J_delta u_dot <= eta (r_max cos(pi/16) - n_k' delta)`: rows linear in "
            "delta, valid at delta = 0, a discrete-time barrier for eta dt <= 1 (Agrawal and Sreenath 2017); the step "
            "then checks each command against the kinematics one step on and solves again with the rows tightened by "
            "what the linearisation missed (up to 8 passes, rcm/vfi.py, sim/corrections.py). **Squared** "
            "(`rcm.form = \"squared\"`, Marinho et al. 2019): one row on the squared trocar-to-shaft distance D, "
            "`J_D u_dot <= eta (r_max^2 - D)` (scaled by 1/(2 r_max) to read in m/s), a continuous-time bound. Runs "
            "of `cases/vfi.toml` (QP 2, eta = 1/s; QP 1 and QP 3 at 1 mm on the line) in both forms, beside "
            "closed-loop RCM 2 with the same controller, gains and scene, by this same command; RMS errors over the "
            "whole run. Run folders: `vfi/<run>` (`_sq`: the squared form)."))
        doc.add(Table(HEADER, table_rows(v.rows)))
        doc.add(Paragraph("What the freedom buys against RCM 2 (QP 2, the polygon form): " + "; ".join(effects(v)) + "."))
        doc.add(Paragraph(
            f"From a start with a large feature error (the static target at the line's start, desired features moved "
            f"by {START_ERROR_PX[0]:+g} px, {START_ERROR_PX[1]:+g} px, from the shaft exactly through the trocar, QP 2):"))
        doc.add(Table(HEADER, table_rows(v.start_rows)))
        dts = ", ".join(f"{r['peak_d_pivot_mm']:.3f} mm ({r['form']}) at dt = {r['dt_s']:g} s" for r in v.dt_rows)
        poly = max(worst_over_r_max(rows, "polygon") for rows in (v.rows, v.start_rows, v.dt_rows))
        doc.add(Paragraph(
            f"**The squared form does not keep its bound at the paper's control period**: peak d_pivot up to "
            f"{worst_over_r_max(v.rows, 'squared'):.1f} x r_max on the paper's motions and "
            f"{worst_over_r_max(v.start_rows, 'squared'):.1f} x r_max from the large-error start. At the start the "
            "trocar lies on the shaft, D = 0, where the gradient of the squared distance vanishes (J_D = 0): the row "
            "allows any motion, and the first steps carry the shaft off the trocar by what one period's commanded "
            "motion adds; eta then pulls it back at its rate. Its overshoot shrinks with the control period, as a "
            "continuous-time bound's should. **The polygon form keeps it** in every run of this study: peak d_pivot "
            f"at most {poly:.6f} x r_max (the line at 1 mm, QP 2: {dts}; dt values "
            f"{', '.join(f'{d:g}' for d in DT_STUDY)} s). A run past the r_max its model declares says so "
            "(`bound_exceeded` in run.json and the summary; listed below). Every step's linearised rows hold "
            "(tests/rcm/test_vfi.py)."))
        doc.add(Table(HEADER, table_rows(v.dt_rows)))
    doc.add(Heading("How runs end", 3))
    ended = [(k, r.termination) for k, r in rep.results.items() if r.termination.reason != "completed"]
    doc.add(Paragraph(
        "A run ends early, and never counts as completed, when the shaft leaves the trocar (`rcm_lost`: the trocar's "
        "projection on the shaft, lambda_geo = z_b'(p_tro - p_b) / L_rod, leaves (0, 1), whatever the RCM model; the "
        "pivot distance d_pivot is measured to the shaft segment b-e), when the target goes behind the camera or out "
        "of view for 1 s, or when a command is not finite or the solver breaks down. Runs of this reproduction that "
        "did not complete: " + ("; ".join(f"{cid}/{name}: {t.reason} at {t.t:.1f} s ({t.detail})" for (cid, name), t in ended)
                                or "none") + "."))
    past = [f"{cid}/{name}: {exceeded_text(r.bound_exceeded)}" for (cid, name), r in rep.results.items() if r.bound_exceeded]
    past += [f"vfi/{row['run']}: {row['bound_exceeded']}" for row in (rep.vfi.rows + rep.vfi.start_rows + rep.vfi.dt_rows
                                                                        if rep.vfi is not None else []) if row["bound_exceeded"]]
    doc.add(Paragraph(
        f"A run also ends `rcm_lost` when d_pivot exceeds `termination.max_pivot` (by default {DEFAULT_MAX_PIVOT_MM:g} mm, "
        "a trocar port's scale). A run that goes past a bound its RCM model declares (the VFI's r_max, its insertion "
        "bounds) is not a clean success whatever its termination: it carries `bound_exceeded` (the bound, the peak, "
        "the time past it). Runs of this reproduction past a declared bound: " + ("; ".join(past) or "none") + "."))

    doc.add(Heading("Calibrated scene"))
    first = next(iter(cases[0].scenarios.values()))
    sc = first.scene
    doc.add(Paragraph(
        f"Scene `{sc.name}`: {sc.robot.model} base at {list(sc.robot.base.xyz)} mm (rpy {list(sc.robot.base.rpy)} deg), rigid scope "
        f"L_rod = {sc.scope.L_rod:g} mm on {sc.robot.arm().flange} (mount {list(sc.scope.mount.xyz)} mm), trocar at lambda0 = "
        f"{sc.trocar.lambda0}, view angle {sc.camera.view_angle:.4f} deg, target {sc.target.width:g} x {sc.target.height:g} mm "
        f"at yaw {sc.target.yaw:.4f} deg, q0 = {[round(q, 3) for q in sc.robot.q0]} deg. Fitted by `rcmbench calibrate"
        + ("` (scipy least squares) from `paper_design.toml`" if sc.robot.model == "ur5" else
           f" --robot {sc.robot.model}` (its q0 fitted to the UR5 paper scene's camera pose) from `paper_design_{sc.robot.model}.toml`")
        + "; the sensitivity section below measures what the unstated choices change (the design search behind them "
        "is written up in docs/scene.md of the rcmbench source repository, which a pip install does not carry)."))
    doc.add(Table(["stated initial condition", "paper", "this scene", "residual", "tolerance", "ok"],
                  [[c.name, f"{c.stated:g} {c.unit}", f"{c.measured:.4f} {c.unit}", f"{c.residual:+.4f}", f"{c.tolerance:g}",
                    "yes" if c.ok else "NO"] for c in ic["checks"]]))
    doc.add(Paragraph(
        f"Plausibility: joint angles inside the {sc.robot.model} limits: {ic['within_joint_limits']}; lowest joint origin "
        f"{ic['lowest_joint_z_mm']:.1f} mm and lowest scope point {ic['lowest_scope_z_mm']:.1f} mm above the table; "
        f"insertion L_in0 = {ic['L_in0_mm']:.1f} mm; optical axis {ic['optical_axis_tilt_deg']:.3f} deg from vertical; "
        f"overall {'plausible' if plausible(ic) else 'NOT plausible'}."))
    g, w, lim = first.controller.gains, first.controller.weights, first.limits
    doc.add(Paragraph(
        f"One set of gains, weights and limits for every controller and case (`data/cases/common.toml`): K_s = {g.K_s} 1/s, "
        f"K_rcm = {g.K_rcm} 1/s, W_u = {w.W_u}, W_s = {w.W_s}, W_rcm = {w.W_rcm}, joint velocity limit "
        f"{lim.joint_velocity} deg/s and the URDF joint position limits (QP 1-3 only), dt = {first.dt} s."))

    doc.add(Heading("Runs"))
    rows = []
    for (cid, name), r in rep.results.items():
        m = r.metrics
        replay = rep.replays.get((cid, name))
        link = f"[{name}]({cid}/{name}/replay.html)" if replay else name
        rows.append([cid, link, r.termination.reason, _num(m["peak_abs_ercm_rx_mm"]), _num(m["peak_abs_ercm_ry_mm"]),
                     _num(m["peak_abs_ercm_rz_mm"]), _num(m["final_norm_ercm_mm"], 4), _num(m["peak_d_pivot_mm"]),
                     _num(m["lambda_initial"]) + " -> " + _num(m["lambda_final"]), _num(m["joint_motion_cost_rad2"], 4),
                     str(m["fallback_steps"]), f"{m['min_sigma_min']:.2e}"])
    for (cid, name), err in rep.errors.items():
        rows.append([cid, name, f"error: {err}"] + [""] * 9)
    doc.add(Table(["case", "run", "termination", "peak abs e_x [mm]", "peak abs e_y [mm]", "peak abs e_z [mm]",
                   "final abs e [mm]", "peak d_pivot [mm]", "lambda", "DeltaTheta'DeltaTheta [rad^2]", "fallback steps",
                   "min sigma_min"], rows))

    if rep.flexible:
        doc.add(Heading("Rigid vs flexible scope"))
        doc.add(Paragraph(
            "The same cases on a flexible scope (`paper_flexible`: the calibrated robot pose, the rigid shaft shortened "
            "by the 50 mm bending section, which is straight at t = 0, so the camera and the trocar start where the rigid "
            "scope has them). The bending angles join the decision vector with limits of +-90 deg and +-90 deg/s; "
            "arm cost is DeltaTheta'DeltaTheta over the six arm joints only. IK is not run on the flexible scope "
            f"(dropped: {', '.join(rep.flexible['dropped']) or 'none'})."))
        doc.add(Table(*comparison_table(rep)))
    for case in cases:
        doc.add(Heading(case.spec.title))
        if case.spec.description:
            doc.add(Paragraph(case.spec.description))
        if case.id == "case4b" and rep.robot == "ur5":
            doc.add(Paragraph(SINGULARITY_TEXT(rep)))
        elif case.id.endswith("_flexible") and case.id.startswith("case4"):
            doc.add(Paragraph("IK is not run on the flexible scope: its law assumes the camera at the shaft end."))
        for path, caption in figs.get(case.id, []):
            doc.add(Figure(path, caption))
    return doc


def comparison_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """Per run present in both: RCM error, pivot, arm motion, how much the bending takes over."""
    header = ["case", "run", "termination rigid / flexible", "peak abs e [mm] rigid / flexible",
              "peak d_pivot [mm] rigid / flexible", "arm DeltaTheta'DeltaTheta [rad^2] rigid / flexible",
              "arm motion taken over by the bending", "peak abs bending [deg]"]
    rows = []
    for case in rep.flexible["cases"]:
        base = case.id.removesuffix("_flexible")
        for name in case.scenarios:
            r, f = rep.results.get((base, name)), rep.results.get((case.id, name))
            if r is None or f is None:
                continue
            a, b = r.metrics, f.metrics
            both = a["completed"] and b["completed"] and a["arm_motion_cost_rad2"] > 0
            share = f"{100 * (1.0 - b['arm_motion_cost_rad2'] / a['arm_motion_cost_rad2']):.0f} %" if both else "n/a (a run failed)"
            rows.append([base, name, f"{r.termination.reason} / {f.termination.reason}",
                         f"{a['peak_norm_ercm_mm']:.3f} / {b['peak_norm_ercm_mm']:.3f}",
                         f"{a['peak_d_pivot_mm']:.3f} / {b['peak_d_pivot_mm']:.3f}",
                         f"{a['arm_motion_cost_rad2']:.4f} / {b['arm_motion_cost_rad2']:.4f}",
                         share, f"{b.get('peak_abs_bend_deg', float('nan')):.1f}"])
    return header, rows


def SINGULARITY_TEXT(rep: Reproduction) -> str:
    r = rep.results.get(("case4b", "qp1"))
    if r is None:
        return "QP 1 on the helix has no results."
    tr = r.trace
    f = F.singularity_factors(tr, r.scenario.scene.scope.L_rod * 1e-3)
    i = int(tr["sigma_min"].idxmin())
    fac = f.iloc[i]
    pi = rep.results.get(("case4b", "pi1"))
    ik = rep.results.get(("case4b", "ik"))
    fail = lambda x: "no results" if x is None else (  # noqa: E731
        f"{x.termination.reason} at {x.termination.t:.1f} s, peak d_pivot {x.metrics['peak_d_pivot_mm']:.1f} mm"
        + ("" if x.metrics["always_visible"] else ", the target out of view"))
    return (
        f"Along QP 1 the smallest singular value of [J_t; J_rcm] reaches {tr['sigma_min'].iloc[i]:.2e} at "
        f"t = {tr['t'].iloc[i]:.1f} s. There the elbow factor |sin q3| is {fac['elbow']:.2f} and the wrist factor "
        f"|sin q5| is {fac['wrist']:.2f} (both far from 0), while the shoulder term |a2 c2 + a3 c23 + d5 s234| is "
        f"{fac['shoulder_mm']:.1f} mm: the arm passes near its shoulder singularity (the wrist centre crossing the "
        f"surface over the base axis), with L_in = {fac['L_in_mm']:.0f} mm, far from 0. PI 1 ({fail(pi)}) and IK "
        f"({fail(ik)}) invert the near-singular Jacobian without bounds: their joint steps grow without limit "
        "(q1 swings) and the shaft moves off the trocar. QP 1 is bounded by the "
        f"{r.scenario.limits.joint_velocity or r.scenario.scene.robot.joint_velocity_limit:g} deg/s joint velocity box; where its equalities become infeasible it falls back to the RCM-first hierarchy "
        f"({r.metrics['fallback_steps']} steps), which keeps the pivot (peak d_pivot "
        f"{r.metrics['peak_d_pivot_mm']:.2f} mm) while the visual error fluctuates, then recovers."
    )


SENSITIVITY_GAINS = (0.5, 1.0, 1.5, 2.0)  # K_s [1/s]


@dataclass
class SensitivityRow:
    question: str
    variant: str
    run: str
    measured: str
    values: dict


def sensitivity(cases: list[Case]) -> list[SensitivityRow]:
    """Measurements behind the claims that depend on unstated parameters (run here, not pasted).

    1. Open-loop drift vs the feature gain K_s (Case 1 rcm-plane, Case 4 s1 IK), and what the
       same gains do to QP 1's tracking of the helix (Case 4 s2).
    2. The direction of the axial slide in Case 5 vs the robot base pose (the calibrated scene vs
       the default scene, base at the origin of {s}).
    """
    from rcmbench.config import load_scene, resolve_scene_path
    from rcmbench.report.claims import lateral_peak

    by_id = {c.id: c for c in cases}
    rows: list[SensitivityRow] = []
    for cid, name in (("case1", "rcm1_rcm_plane"), ("case4a", "ik"), ("case4b", "qp1")):
        if cid not in by_id:
            continue
        base = by_id[cid].scenarios[name]
        for ks in SENSITIVITY_GAINS:
            d = base.model_dump()
            d["controller"]["gains"]["K_s"] = ks
            m = run(d).metrics
            feats = feature_error_text(m)
            rows.append(SensitivityRow(
                "gain K_s: open-loop drift, helix tracking", f"K_s = {ks:g} 1/s", f"{cid}/{name}",
                f"peak lateral {lateral_peak(m):.3f} mm, peak d_pivot {m['peak_d_pivot_mm']:.3f} mm, final feature errors "
                f"{feats}, converged: {m['features_converged']}",
                {"K_s": ks, "peak_lateral_mm": lateral_peak(m), "converged": m["features_converged"]}))
    if "case5" in by_id:
        default = load_scene(resolve_scene_path("default", None)).model_dump()
        for name in ("rcm2_n2", "rcm3_free"):
            base = by_id["case5"].scenarios[name]
            for label, scene in (("calibrated scene", base.scene.model_dump()), ("default scene (base at origin)", default)):
                d = base.model_dump()
                d["scene"] = scene
                m = run(d).metrics
                rise = m["lambda_final"] - m["lambda_initial"]
                rows.append(SensitivityRow(
                    "axial slide vs base pose", label, f"case5/{name}",
                    f"lambda {m['lambda_initial']:.3f} -> {m['lambda_final']:.3f} ({rise:+.3f})",
                    {"scene": label, "rise": rise}))
    return rows


def explanations(sens: list[SensitivityRow], results: dict | None = None) -> dict[str, str]:
    """Why a claim does not reproduce, in the measured numbers of :func:`sensitivity` and of the case runs."""
    drift = {(r.run, r.values["K_s"]): r.values for r in sens if r.question.startswith("gain K_s")}
    slide = {(r.run, r.values["scene"]): r.values["rise"] for r in sens if r.question.startswith("axial")}

    def drift_text(run_name: str) -> str:
        vals = [(ks, drift[(run_name, ks)]) for ks in SENSITIVITY_GAINS if (run_name, ks) in drift]
        return ", ".join(f"{v['peak_lateral_mm']:.2f} mm at K_s = {ks:g} (converged: {v['converged']})" for ks, v in vals)

    def tradeoff_text() -> str:
        small = [ks for ks in SENSITIVITY_GAINS if ("case4a/ik", ks) in drift and drift[("case4a/ik", ks)]["peak_lateral_mm"] <= 1.0]
        helix = {ks: drift[("case4b/qp1", ks)]["converged"] for ks in SENSITIVITY_GAINS if ("case4b/qp1", ks) in drift}
        both = [ks for ks in small if helix.get(ks)]
        if both:
            return f"K_s = {', '.join(f'{k:g}' for k in both)} would keep IK under 1 mm and QP 1 converged on the helix."
        conv = [k for k, v in helix.items() if v]
        return ("Of the gains tried, those that keep IK under 1 mm (" + (", ".join(f"{k:g}" for k in small) or "none")
                + ") leave QP 1's tracking of the helix unconverged, and those that converge on the helix ("
                + (", ".join(f"{k:g}" for k in conv) or "none") + ") give IK drifts above 1 mm.")

    def slide_text(run_name: str) -> str:
        return ", ".join(f"{scene}: {rise:+.3f}" for (r, scene), rise in slide.items() if r == run_name)

    return {
        "C1.3": "Open-loop RCM laws zero only the first-order velocity of the shaft point; the explicit Euler step "
                "adds a second-order drift that grows with the commanded speed, i.e. with the unstated gain K_s. "
                f"Measured peak lateral error of the rcm-plane: {drift_text('case1/rcm1_rcm_plane')}.",
        "C4.1": "IK runs open loop, so the second-order drift of the initial transient is never corrected; its size "
                "grows with the unstated gain K_s. Measured IK peak lateral error: "
                f"{drift_text('case4a/ik')}. " + tradeoff_text(),
        "C5.2": "With the axial row free, the shaft slides in or out along the minimum-norm joint motion of this arm "
                "at this configuration, which the unstated base pose decides. Measured lambda change for RCM 2 "
                f"(N_rcm = 2): {slide_text('case5/rcm2_n2')}. The paper's retraction appears with the arm "
                "base at the origin; the paper scene's base (chosen by `rcmbench best-setup`) slides the scope inward.",
        "C5.4": "Same mechanism as C5.2 for the free virtual joint. Measured lambda change for RCM 3: "
                f"{slide_text('case5/rcm3_free')}.",
        **({"C4.4": helix_text(results[("case4b", "qp1")])} if results and ("case4b", "qp1") in results else {}),
    }


def helix_text(r) -> str:
    """Why QP 1 does not hold the helix (C4.4), in its run's numbers."""
    tr, m = r.trace, r.metrics
    k = int(tr["sigma_min"].idxmin())
    return (f"The helix rises towards the trocar and, in this set-up, carries the arm close to a singularity: the "
            f"smallest singular value of [J_t; J_rcm] falls to {tr['sigma_min'].iloc[k]:.2g} at t = {tr['t'].iloc[k]:.1f} s, "
            f"and QP 1 leans on its RCM-first fallback ({m['fallback_steps']} steps) until the run ends "
            f"{r.termination.reason} at {r.termination.t:.1f} s ({r.termination.detail}). Over the space of unstated "
            "set-ups C4.4 holds in few of them and rarely with C4.1 (the robustness section's conflicts: where the "
            "base stands decides both).")


class RobustnessFolderError(ValueError):
    """A robustness folder whose files are not what ``rcmbench robustness`` writes."""


ROBUSTNESS_COLUMNS = ("claim", "holds_fraction", "ci95_low", "ci95_high", "samples", "decisive_parameters")
ROBUSTNESS_META = ("samples", "seed", "robot", "cases", "space")


def read_robustness(folder: Path) -> dict | None:
    """The latest ``rcmbench robustness`` results in ``folder`` (its claims table and how it was made), or
    None when there are none. Checked before any run: a table without the columns the report reads, or a
    robustness.json without its keys, raises :class:`RobustnessFolderError` naming the file and what is missing."""
    folder = Path(folder)
    table, meta_file = folder / "claims_robustness.csv", folder / "robustness.json"
    if not table.is_file() or not meta_file.is_file():
        return None
    try:
        claims = pd.read_csv(table)
    except Exception as e:  # pandas raises several kinds on a damaged file
        raise RobustnessFolderError(f"{table}: not a table rcmbench robustness wrote ({type(e).__name__}: {e})") from None
    missing = [c for c in ROBUSTNESS_COLUMNS if c not in claims.columns]
    if missing:
        raise RobustnessFolderError(f"{table}: missing column(s) {', '.join(missing)}; a robustness table has "
                                    f"{', '.join(ROBUSTNESS_COLUMNS)}")
    bad = [c for c in ("holds_fraction", "ci95_low", "ci95_high", "samples")
           if not pd.api.types.is_numeric_dtype(claims[c])]
    if bad:
        raise RobustnessFolderError(f"{table}: column(s) {', '.join(bad)} must be numbers")
    try:
        meta = json.loads(meta_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RobustnessFolderError(f"{meta_file}: not JSON ({e})") from None
    if not isinstance(meta, dict) or any(k not in meta for k in ROBUSTNESS_META):
        raise RobustnessFolderError(f"{meta_file}: needs the keys {', '.join(ROBUSTNESS_META)}")
    best_file = folder / "best" / "best.json"
    best = None
    if best_file.is_file():
        try:
            best = json.loads(best_file.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise RobustnessFolderError(f"{best_file}: not JSON ({e})") from None
        if not isinstance(best, dict):
            raise RobustnessFolderError(f"{best_file}: not what rcmbench best-setup writes (a JSON object)")
    return {"claims": claims, "meta": meta, "figure": folder / "figures" / "claims_hold_fraction.png", "best": best}


def add_robustness(doc: Document, rob: dict, paper_passed: int | None = None) -> None:
    """The report's robustness section: each claim's hold fraction over the design, its decisive
    parameters, and how the design was made."""
    from rcmbench.robustness.summary import CLAIMS_HEADER, DECISIVE_RULE, claims_rows, too_small_note

    meta, claims = rob["meta"], rob["claims"]
    statuses = ", ".join(f"{k} {v}" for k, v in meta.get("statuses", {}).items())
    doc.add(Heading("Robustness: the claims over the space of unstated set-ups"))
    doc.add(Paragraph(
        f"Made by `{meta.get('command') or 'rcmbench robustness'}`: a scrambled Sobol design of {meta['samples']} set-ups "
        f"(seed {meta['seed']}, arm {meta['robot']}, cases {', '.join(meta['cases'])}) over the space of "
        f"{meta['space']} ({meta.get('space_ranges', 'ranges not recorded: an older robustness folder')}), each calibrated to the paper's stated initial conditions and scored with the claims above "
        f"(samples by outcome: {statuses}; {'complete' if meta.get('complete') else 'INCOMPLETE: resume the command'}). "
        "Hold fractions with 95 % Wilson intervals. S is a parameter's first-order index (the pass rate's variance "
        f"explained by the parameter alone); {DECISIVE_RULE}."))
    small = too_small_note(claims)
    if small:
        doc.add(Paragraph(f"**{small}**"))
    doc.add(Table(CLAIMS_HEADER, claims_rows(claims), nowrap=(0, 1, 2, 3)))
    if rob.get("figure") is not None and Path(rob["figure"]).is_file():
        doc.add(Figure(rob["figure"], "The claims' hold fractions over the design (95 % intervals)."))
    if rob.get("best"):
        add_best_setup(doc, rob["best"], paper_passed)


def add_best_setup(doc: Document, info: dict, paper_passed: int | None) -> None:
    """What ``rcmbench best-setup`` found: the set-up with the most claims, and the claims that conflict."""
    doc.add(Heading("The best set-up found in that space", 3))
    best = info.get("best")
    if best is None:
        doc.add(Paragraph(f"`{info.get('command') or 'rcmbench best-setup'}` scored no set-up."))
        return
    params = ", ".join(f"{k} {v:.4g}" for k, v in best["parameters"].items())
    versus = "" if paper_passed is None else (
        f" The paper scene above reproduces {paper_passed}; "
        + ("the best set-up reproduces more, and should become the paper scene (see docs/scene.md)."
           if best["claims_passed"] > paper_passed else "no set-up found reproduces more."))
    doc.add(Paragraph(
        f"Made by `{info.get('command') or 'rcmbench best-setup'}` ({info['trials']} trials, TPE seed {info['seed']}, "
        f"{'complete' if info.get('complete') else 'INCOMPLETE: resume the command'}; drawn from "
        f"{info.get('space_ranges', 'a space not recorded: an older search')}): the most claims first, then the "
        f"widest mean margin. Best: trial {best['trial']}, {best['claims_passed']} of {len(best['claims'])} claims "
        f"(failing: {', '.join(best['failing']) or 'none'}), with {params}.{versus}"))
    if info.get("conflicts"):
        doc.add(Paragraph(
            f"Each claim the best set-up fails, with the claims it holds with least often over "
            f"{info.get('conflicts_over', 'the')} scored set-ups (the design and the trials), and the parameter that "
            "separates them most (its mean where each claim holds): a conflict holds over the space the trials "
            "were drawn from, not beyond it."))
        doc.add(Table(["claim", "with", "together [%]", "parameter", "mean where the claim holds",
                       "mean where the other holds"],
                      [[r["claim"], r["other"], f"{100 * r['together_fraction']:.0f}", r["parameter"],
                        f"{r['claim_mean']:.4g}", f"{r['other_mean']:.4g}"] for r in info["conflicts"]]))


def write_replays(results, out: Path) -> dict[tuple[str, str], Path]:
    """Each run's self-contained replay.html, beside its trace."""
    from rcmbench.viewer.replay import export_html

    return {(cid, name): export_html([out / cid / name], out / cid / name / "replay.html") for cid, name in results}


def is_reproduction(folder: Path) -> bool:
    """A folder an earlier ``rcmbench reproduce`` wrote (before output markers: index.csv + claims.json)."""
    return (Path(folder) / "index.csv").is_file() and (Path(folder) / "claims.json").is_file()


def reproduce(out: Path, progress=None, cases: list[Case] | None = None, replays: bool = True,
              scope: str = "rigid", robot: str = "ur5", robustness: Path | None = None, stage=None) -> Reproduction:
    """The paper's cases on the rigid scope; with ``scope="flexible"`` also on the flexible scope.

    ``robot``: the arm (its calibrated ``paper_<robot>`` scene; ``ur5`` is the paper scene), or
    ``"all"``: every bundled arm, the UR5's cases as the main ones and a cross-robot table of claims.
    ``robustness``: a folder ``rcmbench robustness`` wrote; its results become a section of the report.
    ``progress(name)`` is called after each run, ``stage(what)`` as each stage begins (what it is doing).

    ``out`` is refreshed whole: everything is written into a temporary sibling that then replaces
    it (:func:`rcmbench.outputs.write_folder`), so a reader never sees runs, figures and report of
    two reproductions mixed. A non-empty ``out`` that is not a reproduction is refused first."""
    from rcmbench.robot_files import BUNDLED_ARMS

    if scope not in ("rigid", "flexible"):
        raise ValueError(f"scope must be 'rigid' or 'flexible', got '{scope}'")
    if robot != "all" and robot not in BUNDLED_ARMS:
        raise ValueError(f"robot must be one of {', '.join(BUNDLED_ARMS)} or 'all', got '{robot}'")
    if scope == "flexible" and robot not in ("ur5", "all"):
        raise ValueError(f"the flexible scope has a paper scene on the UR5 only (paper_flexible); got robot '{robot}'")
    out = Path(out)
    check_output_folder(out, "reproduce", refresh=True, also_ours=is_reproduction)
    start = time.perf_counter()
    cases = cases if cases is not None else bundled_cases()
    rob = read_robustness(robustness) if robustness is not None else None
    rep = write_folder(out, lambda tmp: _reproduce_into(tmp, progress, cases, replays, scope, start, robot, rob,
                                                                stage or (lambda what: None)),
                       command="reproduce")
    moved = lambda p: out / Path(p).relative_to(rep.out)  # noqa: E731 - paths in the temporary folder, now in out
    rep.figures = [moved(p) for p in rep.figures]
    rep.replays = {k: moved(p) for k, p in rep.replays.items()}
    rep.out = out
    return rep


def _reproduce_into(out: Path, progress, cases: list[Case], replays: bool, scope: str, start: float,
                    robot: str = "ur5", robustness: dict | None = None, stage=lambda what: None) -> Reproduction:
    from rcmbench.cases import flexible_cases
    from rcmbench.robot_files import BUNDLED_ARMS

    arms = list(BUNDLED_ARMS) if robot == "all" else [robot]
    main = cases if arms[0] == "ur5" else arm_cases(cases, arms[0])
    results, errors, rows = run_cases(main, out, progress)
    claims = evaluate_claims(_views(results, errors, None if arms[0] == "ur5" else main))
    rep = Reproduction(out, results, errors, claims, robot=arms[0])
    rep.by_robot = {arms[0]: claims}
    cases_of = {arms[0]: main}
    for arm in arms[1:]:
        other = cases_of[arm] = arm_cases(cases, arm)
        a_results, a_errors, a_rows = run_cases(other, out, progress)
        results.update(a_results)
        errors.update(a_errors)
        rows += a_rows
        rep.by_robot[arm] = evaluate_claims(_views(a_results, a_errors, other))
        own = best_cases(cases, arm)  # and at its own best set-up, when one is adopted (data/robustness/best_setups.toml)
        if own:
            b_results, b_errors, b_rows = run_cases(own, out, progress)
            results.update(b_results)
            errors.update(b_errors)
            rows += b_rows
            rep.by_robot_best[arm] = evaluate_claims(_views(b_results, b_errors, own))
    flex, dropped = (flexible_cases(main) if scope == "flexible" else ([], []))
    if flex:
        f_results, f_errors, f_rows = run_cases(flex, out, progress)
        results.update(f_results)
        errors.update(f_errors)
        rows += f_rows
        rep.flexible = {"cases": flex, "dropped": dropped}
    (out / "claims.json").write_text(json.dumps([c.as_json() for c in claims], indent=2) + "\n")
    if len(rep.by_robot) > 1:
        (out / "claims_by_robot.json").write_text(json.dumps(
            [{"robot": arm, "set_up": "ur5", **c.as_json()} for arm, cl in rep.by_robot.items() for c in cl]
            + [{"robot": arm, "set_up": "own best", **c.as_json()} for arm, cl in rep.by_robot_best.items() for c in cl],
            indent=2) + "\n")
    if arms[0] == "ur5":
        stage("sensitivity runs")
    rep.sensitivity = sensitivity(main) if arms[0] == "ur5" else []
    stage("posture study")
    rep.posture = posture_study(cases_of)
    if arms[0] == "ur5":
        from rcmbench.vfi_study import vfi_study

        stage("VFI study")
        rep.vfi = vfi_study(out, progress)
        rows += rep.vfi.index
    write_index(rows, out)
    if replays:
        stage(f"{len(results)} replays")
    rep.replays = write_replays(results, out) if replays else {}
    stage("figures")
    figs = make_figures(main + flex, results, out / "figures")
    rep.figures = [p for v in figs.values() for p, _ in v]
    if robustness is not None:  # its figure copied beside the others, so the report's links stay inside out
        rep.robustness = dict(robustness)
        if Path(robustness["figure"]).is_file():
            rep.robustness["figure"] = out / "figures" / "robustness_hold_fraction.png"
            shutil.copyfile(robustness["figure"], rep.robustness["figure"])
            rep.figures.append(rep.robustness["figure"])
    ic = initial_conditions(next(iter(main[0].scenarios.values())).scene)
    rep.wall_time_s = time.perf_counter() - start
    stage("report")
    build_report(rep, main + flex, figs, ic).write(out / "report.md", out / "report.html")
    rep.wall_time_s = time.perf_counter() - start
    return rep


POSTURE_GAIN = 0.5  # [1/s]
POSTURE_RUNS = (("case4b", "qp1"), ("case4b", "pi1"), ("case4b", "ik"), ("case5", "rcm2_n2"))


def posture_study(cases_of: dict[str, list[Case]]) -> list[list[str]]:
    """On every redundant (N > 6) arm among ``cases_of``: :data:`POSTURE_RUNS` without and with the
    posture task (:data:`POSTURE_GAIN`), measured."""
    rows = []
    for arm, cases in cases_of.items():
        by_id = {base_case_id(c.id): c for c in cases}
        for cid, name in POSTURE_RUNS:
            if cid not in by_id or name not in by_id[cid].scenarios:
                continue
            base = by_id[cid].scenarios[name]
            if base.scene.robot.n_joints <= 6:
                break
            for gain in (0.0, POSTURE_GAIN):
                d = base.model_dump()
                d["controller"]["posture_gain"] = gain
                r = run(validate_scenario(d))
                lower, upper = base.scene.robot.limits_deg()
                q_mid = np.radians(0.5 * (np.asarray(lower) + np.asarray(upper)))
                q = r.trace[[f"q{i}" for i in range(1, q_mid.size + 1)]].to_numpy()
                m = r.metrics
                feats = feature_error_text(m)
                rows.append([arm, f"{cid}/{name}", f"{gain:g}", f"{r.termination.reason} at {r.termination.t:.1f} s",
                             f"{m['peak_d_pivot_mm']:.3f}", feats, f"{m['arm_motion_cost_rad2']:.4f}",
                             f"{np.abs(q[-1] - q_mid).sum():.3f}"])
    return rows


def robots_table(rep: Reproduction) -> tuple[list[str], list[list[str]]]:
    """Per claim: PASS or FAIL on each arm, with the measured numbers."""
    from rcmbench.robot_files import BUNDLED_ARMS

    arms = list(rep.by_robot)
    cols = [(a, rep.by_robot[a], f"{BUNDLED_ARMS[a].label} ({a})") for a in arms]
    for a, cl in rep.by_robot_best.items():  # beside each arm at the UR5's set-up, at its own best
        cols.insert([c[0] for c in cols].index(a) + 1, (a, cl, f"{BUNDLED_ARMS[a].label} ({a}), its best set-up"))
    header = ["id", "claim"] + [label for _, _, label in cols]
    rows = []
    for i, c in enumerate(rep.by_robot[arms[0]]):
        cells = [f"{'PASS' if cl[i].passed else 'FAIL'}: {cl[i].measured}" for _, cl, _ in cols]
        rows.append([c.id, c.claim] + cells)
    return header, rows


__all__ = ["Reproduction", "reproduce"]
