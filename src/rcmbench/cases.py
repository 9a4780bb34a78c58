"""Case files: one TOML per case study of the paper, each a set of runs sharing defaults.

A case file holds ``case`` (its id), ``title``, a ``[defaults]`` table (any scenario keys) and
``[[runs]]`` (``name``, ``label``, optional ``style`` and any scenario keys that differ). The
bundled ``common.toml`` gives the gains, weights and limits every case shares; merging is
deep: common < defaults < run. Every merged run is validated as a scenario.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

from rcmbench.config import (ConfigError, Name, Num, ScenarioConfig, _format_errors, _read_toml, bundled_dir,
                             validate_scenario)

COMMON = "common.toml"


class RunStyle(BaseModel):
    """How a run is drawn: the paper's legend colours and line styles where it gives them."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    color: Name = "C0"
    linestyle: Name = "-"


class CaseRun(BaseModel):
    model_config = ConfigDict(extra="allow", frozen=True)
    name: Name
    label: Name
    style: RunStyle = RunStyle()


class Snapshot(BaseModel):
    """A scene snapshot the report draws: which run, at which times [s]."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    run: Name
    times: tuple[Num(ge=0.0, le=1e6), ...] = Field(min_length=1, max_length=100)


class CaseFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    case: Name
    title: Annotated[str, Strict(), Field(max_length=500)]
    description: Annotated[str, Strict(), Field(max_length=20_000)] = ""
    defaults: dict[str, Any] = {}
    runs: list[CaseRun] = Field(min_length=1)
    snapshots: list[Snapshot] = []


class Case:
    """A loaded case: its file and one validated scenario per run (in file order)."""

    def __init__(self, spec: CaseFile, scenarios: dict[str, ScenarioConfig], source: Path):
        self.spec, self.scenarios, self.source = spec, scenarios, source

    @property
    def id(self) -> str:
        return self.spec.case

    def run_spec(self, name: str) -> CaseRun:
        return next(r for r in self.spec.runs if r.name == name)


def deep_merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_case(path: str | Path) -> Case:
    path = Path(path)
    data = _read_toml(path)
    try:
        spec = CaseFile.model_validate(data)
    except ValidationError as e:
        raise ConfigError(str(path), _format_errors(e, CaseFile)) from None
    common_path = path.parent / COMMON
    common = _read_toml(common_path) if common_path.exists() else {}
    scenarios = {}
    for run in spec.runs:
        extra = {k: v for k, v in run.model_dump().items() if k not in ("name", "label", "style")}
        merged = deep_merge(deep_merge(common, spec.defaults), extra)
        merged.update(name=run.name, case=spec.case)
        scenarios[run.name] = validate_scenario(merged, source=f"{path} [run {run.name}]", base_dir=path.parent)
    names = [r.name for r in spec.runs]
    if len(set(names)) != len(names):
        raise ConfigError(str(path), [("runs", "run names must be unique")])
    for snap in spec.snapshots:
        if snap.run not in scenarios:
            raise ConfigError(str(path), [("snapshots.run", f"unknown run '{snap.run}'; allowed: {', '.join(names)}")])
    return Case(spec, scenarios, path)


def bundled_cases() -> list[Case]:
    """Every bundled case, in file-name order (case1 ... case5)."""
    return [load_case(p) for p in sorted(bundled_dir("cases").glob("case*.toml"))]


def flexible_cases(cases: list[Case], scene: str = "paper_flexible") -> tuple[list[Case], list[str]]:
    """The same cases on the flexible scope: scene swapped, case ids suffixed ``_flexible``, IK runs
    dropped (IK assumes a rigid scope). Returns the cases and the names of the dropped runs."""
    from rcmbench.config import resolve_scene_path, load_scene

    flex_scene = load_scene(resolve_scene_path(scene, None)).model_dump()
    out, dropped = [], []
    for case in cases:
        scenarios = {}
        for name, sc in case.scenarios.items():
            if sc.controller.name == "ik":
                dropped.append(f"{case.id}/{name}")
                continue
            d = sc.model_dump()
            d["scene"] = flex_scene
            d["case"] = f"{case.id}_flexible"
            scenarios[name] = validate_scenario(d, source=f"{case.source} (flexible) [run {name}]")
        spec = case.spec.model_copy(update={
            "case": f"{case.id}_flexible",
            "title": case.spec.title + " - flexible scope",
            "runs": [r for r in case.spec.runs if r.name in scenarios],
            "snapshots": [sn for sn in case.spec.snapshots if sn.run in scenarios],
        })
        out.append(Case(spec, scenarios, case.source))
    return out, dropped
