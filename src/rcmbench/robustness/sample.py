"""One sample of a robustness design: calibrate its scene, run the paper's cases, score every claim.

Calibration is the one ``rcmbench calibrate`` does (q0, the view angle and the target yaw solved
so the stated initial features and lambda0 hold), from the inverse-kinematics branch the sample
names as the first guess. A sample ends early, and is counted as such, when its arm has no branch
holding the camera straight down at the stated pose (``no_branch``), when the fit misses a stated
initial condition (``not_calibrated``), or when the fitted pose is outside the joint limits or
puts a link or the scope under the table, or the branch itself lies outside the joint limits
(``implausible``). Scored samples carry each claim's
pass and measured text, from the report's own claim code (:mod:`rcmbench.report.claims`).
"""

from __future__ import annotations

import time
import traceback

from pydantic import ValidationError

from rcmbench.calibrate import calibrate, initial_conditions, plausible, score_scene, straight_down_branches
from rcmbench.robustness.space import apply
from rcmbench.sweep.spec import RunSpec
from rcmbench.units import rad_to_deg

STATUSES = ("scored", "no_branch", "not_calibrated", "implausible", "error")


def sample_id(index: int) -> str:
    """The run id of sample (or trial) ``index``: s00000, s00001, ..."""
    return f"s{index:05d}"


def sample_spec(index: int, point: dict, seed: int, design: str, cases: tuple[str, ...]) -> RunSpec:
    """The sweep machinery's description of one sample (``point``: its parameters)."""
    return RunSpec(run_id=sample_id(index), motion="paper cases", pair=",".join(cases), point=point, repetition=0,
                   seed=seed, scenario={"design": design, "cases": list(cases), "parameters": dict(point)})


def _cases(ids):
    from rcmbench.cases import bundled_cases

    return [c for c in bundled_cases() if c.id in set(ids)]


def calibrated(design_name: str, point: dict):
    """The scene a sample describes, calibrated: (status, scene, overrides, residuals); the scene is
    None unless the status is ``scored`` (then it meets the stated initial conditions)."""
    from rcmbench.config import load_scene, resolve_scene_path

    design = load_scene(resolve_scene_path(design_name, None))
    scene, overrides = apply(design, point)
    branches = straight_down_branches(scene)
    if not branches:
        return "no_branch", None, overrides, {}
    q = branches[int(point.get("ik_branch", 0)) % len(branches)]
    d = scene.model_dump()
    d["robot"]["q0"] = tuple(float(v) for v in rad_to_deg(q))
    try:
        start = type(scene).model_validate(d)
    except ValidationError:  # the branch lies outside the arm's joint limits (a 7-DoF arm's often does)
        return "implausible", None, overrides, {}
    scene, fit = calibrate(start)
    ic = initial_conditions(scene)
    residuals = {c.name: c.residual for c in ic["checks"]} | {"fit_cost": fit["cost"]}
    if not all(c.ok for c in ic["checks"]):
        return "not_calibrated", None, overrides, residuals
    if not plausible(ic):
        return "implausible", None, overrides, residuals
    return "scored", scene, overrides, residuals


def run_sample(spec: RunSpec) -> dict:
    """Calibrate, run and score one sample; never raises (an exception is recorded as ``error``)."""
    t0 = time.perf_counter()
    rec = {"run_id": spec.run_id, "motion": spec.motion, "pair": spec.pair, "point": spec.point,
           "repetition": 0, "seed": spec.seed, "scenario": spec.scenario, "status": "error", "error": None,
           "residuals": {}, "claims": {}, "metrics": {}}
    try:
        status, scene, overrides, rec["residuals"] = calibrated(spec.scenario["design"], spec.point)
        if status == "scored":
            rec["claims"] = score(scene, overrides, _cases(spec.scenario["cases"]))
        rec["status"] = status
    except Exception as e:  # recorded, never fatal to the design
        rec["error"] = "".join(traceback.format_exception_only(type(e), e)).strip()
    finally:
        rec["wall_s"] = time.perf_counter() - t0
    return rec


def score(scene, overrides: dict, cases) -> dict:
    """Every claim whose runs are among ``cases``: {id: {"pass", "measured", "margin"}} (the report's criteria)."""
    return {c.id: {"pass": bool(c.passed), "measured": c.measured, "margin": float(c.margin)}
            for c in score_scene(scene, cases, overrides) if c.criterion != "run missing"}


__all__ = ["STATUSES", "calibrated", "run_sample", "sample_id", "sample_spec", "score"]
