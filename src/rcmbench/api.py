"""The Python API: ``rcmbench.run(scenario) -> Result``."""

from __future__ import annotations

import json
import math
import os
import platform
import re
from dataclasses import dataclass, field
from functools import cached_property
from importlib.metadata import version
from pathlib import Path
from typing import Callable

import pandas as pd

from rcmbench.bounds import exceeded_bounds
from rcmbench.config import ScenarioConfig, load_scenario, validate_scenario
from rcmbench.metrics import compute_metrics
from rcmbench.outputs import check_output_folder, write_folder
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.sim.simulator import RunStats, Simulation, Termination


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
                # the model's own options as it reads them (the VFI's r_max [mm], eta [1/s], form, sides,
                # lambda bounds; null: no bound)
                **RCM_MODELS[sc.rcm.model].effective_options(sc.rcm),
            },
            "controller": {
                "name": sc.controller.name,
                "gains": sc.controller.gains.model_dump(mode="json"),
                "weights": sc.controller.weights.model_dump(mode="json"),
                # its options, defaults filled in
                "options": {**CONTROLLERS[sc.controller.name].option_defaults, **sc.controller.options},
            },
            # each part's class and the distribution (with its version) that ships it
            "parts": {"rcm_model": RCM_MODELS.provenance(sc.rcm.model),
                      "controller": CONTROLLERS.provenance(sc.controller.name),
                      "feature_set": FEATURE_SETS.provenance(sc.features.set)},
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
            # each bound the model declares that the run went past (rcmbench.bounds); empty: none
            "bound_exceeded": self.bound_exceeded,
            **({"events": self.info["events"]} if "events" in self.info else {}),
            "versions": versions(),
            "units": self.units(),
            # everything the run depended on (perturbations, termination limits, posture gain, ...), as
            # validated: ``rcmbench.run(record["scenario"])`` runs it again
            "scenario": sc.model_dump(mode="json"),
        }

    @cached_property
    def bound_exceeded(self) -> list[dict]:
        """The model's declared bounds this run went past (:func:`rcmbench.bounds.exceeded_bounds`)."""
        return exceeded_bounds(self.scenario, self.trace)

    def units(self) -> dict:
        """The units: the summary keys readers know, the feature columns by name, and every trace
        column's unit (``columns``, :func:`column_units`)."""
        fs = FEATURE_SETS[self.scenario.features.set]
        return {
            "positions": "mm in {s}",
            "joint angles": "rad",
            "features": ", ".join(fs.units),
            "time": "s",
            "solve_us": "microseconds",
            "feature columns": {f"s{i}": f"{name} [{unit}]" for i, (name, unit) in enumerate(zip(fs.names, fs.units), 1)},
            "columns": column_units(list(self.trace.columns), fs.units),
        }

    def write_trace(self, target) -> None:
        """The trace as Parquet to ``target`` (a path or a binary buffer), each column's unit in the
        file's schema metadata (key ``rcmbench.units``: a JSON object of column -> unit)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(self.trace, preserve_index=False)
        units = json.dumps(column_units(list(self.trace.columns), FEATURE_SETS[self.scenario.features.set].units))
        pq.write_table(table.replace_schema_metadata({**(table.schema.metadata or {}), b"rcmbench.units": units}), target)

    def write(self, out_dir: str | Path, extra: Callable[[Path], object] | None = None) -> Path:
        """Write the run folder ``out_dir``: ``trace.parquet`` and ``run.json`` (and whatever
        ``extra(folder)`` adds, e.g. a replay), as one atomic write (:func:`rcmbench.outputs.write_folder`).

        An earlier run folder there is replaced whole; a folder that is not a run's is refused."""
        out = Path(out_dir)
        check_output_folder(out, "run", force=True, also_ours=is_run_folder)

        def fill(folder: Path) -> None:
            self.write_trace(folder / "trace.parquet")
            (folder / "run.json").write_text(json.dumps(json_safe(self.run_record()), indent=2, allow_nan=False) + "\n")
            if extra is not None:
                extra(folder)

        write_folder(out, fill, command="run")
        return out


_UNIT_PATTERNS = (  # (column pattern, unit) of the trace columns other than the features
    (r"k", "step"), (r"t", "s"), (r"q\d+", "rad"), (r"dq\d+", "rad/s"), (r"lam", "1 (fraction of L_rod)"),
    (r"dlam", "1/s"), (r"(pb|pe|pc|ptro|prcm|ercm|ptar|v\d)_[xyz]|ercm_r[xyz]|d_pivot", "mm"),
    (r"Rc_\d\d", "1"), (r"img\d_[uv]", "px"), (r"visible|solver_ok", "1 (true/false)"), (r"solve_us", "us"),
    (r"sigma_min", "mixed (rows of [J_t; J_rcm])"),
)


def column_units(columns: list[str], feature_units) -> dict[str, str]:
    """Each trace column's unit (SPEC section 9); ``feature_units`` those of ``s1..sM`` (and ``sd``).
    A column of no known kind: ValueError."""
    units = {}
    for c in columns:
        if m := re.fullmatch(r"sd?(\d+)", c):
            units[c] = feature_units[int(m.group(1)) - 1]
            continue
        units[c] = next((u for pattern, u in _UNIT_PATTERNS if re.fullmatch(pattern, c)), None)
        if units[c] is None:
            raise ValueError(f"trace column {c!r} has no unit stated")
    return units


def is_run_folder(folder: Path) -> bool:
    """A folder holding a run's ``run.json`` (what an earlier ``rcmbench run`` wrote)."""
    return (Path(folder) / "run.json").is_file()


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
    """The software and machine a run was computed with: package versions, what built the step engine
    (compiler, flags, Eigen, pinocchio and daqp versions), numpy's and scipy's BLAS, and the CPU.

    Results differ between CPUs only by round-off (docs/decisions.md, "Reference tolerances"); this
    says which CPU and kernels gave a run's."""
    out = {"python": platform.python_version()}
    for pkg in ("rcmbench", "pin", "example-robot-data", "daqp", "numpy", "scipy", "pandas", "nanobind"):
        try:
            out[pkg] = version(pkg)
        except Exception:  # pragma: no cover - not installed as a distribution
            out[pkg] = None
    out["compiler"] = compiler_stack()
    out["cpu"] = cpu_info()
    return out


def compiler_stack() -> dict:
    """What compiled the step: the engine's build (its compiler, build type and flags, the Eigen,
    pinocchio and daqp it was built with), the interpreter's C compiler, and the BLAS numpy and scipy call."""
    import numpy as np

    from rcmbench import _engine

    out: dict = {"python_c_compiler": platform.python_compiler(), "engine": dict(_engine.build_info)}
    for name, module in (("numpy", np), ("scipy", None)):
        try:
            if module is None:
                import scipy as module
            cfg = module.show_config(mode="dicts")
            blas = cfg["Build Dependencies"]["blas"]
            out[f"{name}_blas"] = f"{blas.get('name')} {blas.get('version')}"
        except Exception as e:  # pragma: no cover
            out[f"{name}_blas"] = f"unavailable ({type(e).__name__})"
    simd = np.show_config(mode="dicts").get("SIMD Extensions", {})
    out["numpy_simd"] = list(simd.get("found", [])) + list(simd.get("baseline", []))
    out["OPENBLAS_CORETYPE"] = os.environ.get("OPENBLAS_CORETYPE")
    return out


def cpu_info() -> dict:
    """The CPU's model name and the vector extensions that change which kernels run (Linux: /proc/cpuinfo)."""
    out = {"machine": platform.machine(), "model": platform.processor() or None, "flags": []}
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and out["model"] in (None, "", platform.machine()):
            out["model"] = value.strip()
        elif key.strip() == "flags":
            have = set(value.split())
            out["flags"] = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl") if f in have]
            break
    return out


def as_scenario(scenario) -> ScenarioConfig:
    """A ScenarioConfig from a model, a mapping, a bundled scenario name or a TOML path."""
    if isinstance(scenario, ScenarioConfig):
        return scenario
    if isinstance(scenario, dict):
        return validate_scenario(scenario)
    return load_scenario(scenario)


def run_metrics(sc: ScenarioConfig, trace: pd.DataFrame, term: Termination, stats: RunStats, n_arm: int) -> dict:
    """The metrics of a run's trace (:func:`rcmbench.metrics.compute_metrics`), and ``bound_exceeded``:
    whether it went past a bound its model declares (:mod:`rcmbench.bounds`)."""
    metrics = compute_metrics(
        trace,
        sc.features.set,
        termination=(term.reason, term.t),
        fallback_steps=stats.fallback_steps,
        sigma_max=stats.sigma_max,
        static_target=sc.trajectory.kind == "static",
        step_us=stats.step_us,
        n_arm=n_arm,
    )
    metrics["bound_exceeded"] = bool(exceeded_bounds(sc, trace))
    return metrics


def run(scenario, progress=None) -> Result:
    """Run one scenario (model, mapping, name or path) and return its :class:`Result`."""
    sc = as_scenario(scenario)
    sim = Simulation(sc)
    buf, term, stats = sim.run(progress)
    trace = buf.frame()
    metrics = run_metrics(sc, trace, term, stats, sim.robot.nq)
    return Result(
        scenario=sc,
        trace=trace,
        metrics=metrics,
        termination=term,
        camera=sim.camera.intrinsics(),
        info={"trocar_mm": [float(x) * 1e3 for x in sim.p_tro]},
    )
