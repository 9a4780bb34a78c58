"""The Python API: ``rcmbench.run(scenario) -> Result``."""

from __future__ import annotations

import json
import math
import os
import platform
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path

import pandas as pd

from rcmbench.config import ScenarioConfig, load_scenario, validate_scenario
from rcmbench.metrics import compute_metrics
from rcmbench.sim.simulator import Simulation, Termination


@dataclass
class Result:
    """A finished run: the trace (one row per step), its metrics and its run.json record."""

    scenario: ScenarioConfig
    trace: pd.DataFrame
    metrics: dict
    termination: Termination
    camera: dict
    info: dict = field(default_factory=dict)

    def run_record(self) -> dict:
        sc = self.scenario
        return {
            "case": sc.case,
            "run": sc.name,
            "rcm": {
                "model": sc.rcm.model,
                "plane": sc.rcm.plane,
                "n_rcm": sc.rcm.n_rcm,
                "closed_loop": sc.rcm.closed_loop,
                "const_lambda": sc.rcm.const_lambda,
            },
            "controller": {
                "name": sc.controller.name,
                "gains": sc.controller.gains.model_dump(mode="json"),
                "weights": sc.controller.weights.model_dump(mode="json"),
            },
            "features": sc.features.set,
            "feature_options": sc.features.model_dump(mode="json"),
            "dt": sc.dt,
            "T": sc.T,
            "seed": sc.seed,
            "trajectory": sc.trajectory.model_dump(mode="json"),
            "limits": sc.limits.model_dump(mode="json"),
            "camera": self.camera,
            "scene": sc.scene.model_dump(mode="json"),
            "trocar_mm": self.info.get("trocar_mm"),
            "metrics": self.metrics,
            "termination": {"reason": self.termination.reason, "t": self.termination.t, "detail": self.termination.detail},
            "versions": versions(),
            "units": {
                "positions": "mm in {s}",
                "joint angles": "rad",
                "features": "px, px, mm, deg" if sc.features.set == "4dof" else "px, px",
                "time": "s",
                "solve_us": "microseconds",
            },
        }

    def write(self, out_dir: str | Path) -> Path:
        """Write ``trace.parquet`` and ``run.json`` into ``out_dir`` (atomically, file by file)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        tmp = out / "trace.parquet.tmp"
        self.trace.to_parquet(tmp, index=False)
        os.replace(tmp, out / "trace.parquet")
        tmp = out / "run.json.tmp"
        tmp.write_text(json.dumps(json_safe(self.run_record()), indent=2, allow_nan=False) + "\n")
        os.replace(tmp, out / "run.json")
        return out


def json_safe(obj):
    """NaN and infinities become null, so run.json is strict JSON for any reader."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("rcmbench", "pin", "example-robot-data", "daqp", "numpy", "scipy", "pandas"):
        try:
            out[pkg] = version(pkg)
        except Exception:  # pragma: no cover - not installed as a distribution
            out[pkg] = None
    return out


def as_scenario(scenario) -> ScenarioConfig:
    """A ScenarioConfig from a model, a mapping, a bundled scenario name or a TOML path."""
    if isinstance(scenario, ScenarioConfig):
        return scenario
    if isinstance(scenario, dict):
        return validate_scenario(scenario)
    return load_scenario(scenario)


def run(scenario, progress=None) -> Result:
    """Run one scenario (model, mapping, name or path) and return its :class:`Result`."""
    sc = as_scenario(scenario)
    sim = Simulation(sc)
    buf, term, stats = sim.run(progress)
    trace = buf.frame()
    metrics = compute_metrics(
        trace,
        sc.features.set,
        termination=(term.reason, term.t),
        fallback_steps=stats.fallback_steps,
        sigma_max=stats.sigma_max,
        static_target=sc.trajectory.kind == "static",
        step_us=stats.step_us,
        n_arm=sim.robot.nq,
    )
    return Result(
        scenario=sc,
        trace=trace,
        metrics=metrics,
        termination=term,
        camera=sim.camera.intrinsics(),
        info={"trocar_mm": [float(x) * 1e3 for x in sim.p_tro]},
    )
