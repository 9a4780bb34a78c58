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


def cases_on_scene(cases: list[Case], scene: str, suffix: str, drop_ik: bool = False,
                   title: str = "", overrides: dict | None = None) -> tuple[list[Case], list[str]]:
    """The same cases on another bundled scene: case ids suffixed ``_<suffix>``, titles extended by
    ``title``, IK runs dropped when ``drop_ik`` (IK assumes a rigid scope), ``overrides`` (a partial
    scenario: gains, weights, limits) merged into every run. Returns the cases and the names of the
    dropped runs."""
    from rcmbench.config import load_scene, resolve_scene_path

    other = load_scene(resolve_scene_path(scene, None)).model_dump()
    out, dropped = [], []
    for case in cases:
        cid = f"{case.id}_{suffix}"
        scenarios = {}
        for name, sc in case.scenarios.items():
            if drop_ik and sc.controller.name == "ik":
                dropped.append(f"{case.id}/{name}")
                continue
            d = deep_merge(sc.model_dump(), overrides) if overrides else sc.model_dump()
            d["scene"] = other
            d["case"] = cid
            scenarios[name] = validate_scenario(d, source=f"{case.source} ({scene}) [run {name}]")
        spec = case.spec.model_copy(update={
            "case": cid,
            "title": case.spec.title + (title or f" - {scene}"),
            "runs": [r for r in case.spec.runs if r.name in scenarios],
            "snapshots": [sn for sn in case.spec.snapshots if sn.run in scenarios],
        })
        out.append(Case(spec, scenarios, case.source))
    return out, dropped


def flexible_cases(cases: list[Case], scene: str = "paper_flexible") -> tuple[list[Case], list[str]]:
    """The same cases on the flexible scope (ids ``<case>_flexible``, IK dropped)."""
    return cases_on_scene(cases, scene, "flexible", drop_ik=True, title=" - flexible scope")


def arm_cases(cases: list[Case], arm: str) -> list[Case]:
    """The same cases on another bundled arm's paper scene (``paper_<arm>``; ids ``<case>_<arm>``)."""
    from rcmbench.robot_files import BUNDLED_ARMS

    return cases_on_scene(cases, f"paper_{arm}", arm, title=f" - {BUNDLED_ARMS[arm].label}")[0]


BEST_SETUPS = "best_setups.toml"  # data/robustness/: each arm's best set-up (tools/adopt_best_setups.py writes it)


def best_setups() -> dict[str, dict]:
    """Each arm's best set-up as adopted: ``{arm: {"scene", "overrides", "command", ...}}`` (none: {})."""
    from rcmbench.config import _read_toml, bundled_dir

    path = bundled_dir("cases").parent / "robustness" / BEST_SETUPS
    return _read_toml(path) if path.is_file() else {}


def best_cases(cases: list[Case], arm: str) -> list[Case]:
    """The same cases on ``arm``'s own best set-up (:func:`best_setups`: its calibrated scene and the gains,
    weights and limits it was found with; ids ``<case>_<arm>_best``), or [] when none is adopted."""
    from rcmbench.robot_files import BUNDLED_ARMS

    best = best_setups().get(arm)
    if best is None:
        return []
    return cases_on_scene(cases, best["scene"], f"{arm}_best", title=f" - {BUNDLED_ARMS[arm].label}, its best set-up",
                          overrides=best.get("overrides"))[0]


def base_case_id(case_id: str) -> str:
    """``case4b`` for ``case4b``, ``case4b_flexible``, ``case4b_panda``."""
    return case_id.split("_", 1)[0]
