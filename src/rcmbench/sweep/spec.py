"""Sweep files: pairs x motions x a perturbation grid x repetitions, each run with its own seed.

```toml
name = "image_noise"
seed = 7
repetitions = 10
motions = ["line", "static_2dof"]
traces = false                       # also keep every run's trace.parquet

[[pairs]]
rcm = "RCM 2"                        # a label of rcmbench.variants.RCM_VARIANTS, or an [rcm] table
controller = "qp1"

[grid]                               # Cartesian product of these values
image_noise_px = [0.0, 0.5, 1.0, 2.0]

[overrides]                          # optional scenario keys applied to every run (e.g. T = 2.0)
```

Grid keys are the perturbation fields of the scenario (``image_noise_px``, ``depth_bias``,
``trocar_error_mm``, ``focal_error_pct``, ``latency_steps``, ``velocity_limit_scale``) and ``dt``.
``[overrides]`` merge with the grid, deep (an ``[overrides.perturbation]`` table adds to the
grid's perturbation); a key set by both is refused, as are ``seed``, ``name`` and ``case``.
Every run's seed is derived from the sweep seed and the run's id alone (not its position), so a
run can be re-run on its own and gives the same trace. A sweep has at most :data:`MAX_SWEEP_RUNS`
runs; :func:`sweep_hash` fingerprints what a sweep resolves to (every run's id, seed, scenario).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from rcmbench.cases import deep_merge
from rcmbench.config import Bool, ConfigError, Float, Int, Name, PerturbationConfig, _format_errors, _read_toml
from rcmbench.motions import MOTIONS, motion_scenario
from rcmbench.variants import all_variants

GRID_KEYS = tuple(PerturbationConfig.model_fields) + ("dt",)
GRID_KEYS = tuple(k for k in GRID_KEYS if k != "trocar_offset_mm")
INTEGER_GRID_KEYS = ("latency_steps",)
MAX_SWEEP_RUNS = 100_000  # runs per sweep (motions x pairs x grid points x repetitions)
RESERVED_OVERRIDES = ("seed", "name", "case")  # the sweep sets them per run


def _refuse_unknown(names, allowed, what: str) -> None:
    """ValueError listing the ``names`` not in ``allowed``, with what is allowed."""
    bad = [n for n in names if n not in allowed]
    if bad:
        raise ValueError(f"unknown {what}(s) {bad}; allowed: {', '.join(allowed)}")


class PairSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    rcm: Union[Name, dict[str, Any]]
    controller: Name
    label: Name | None = None

    @field_validator("rcm")
    @classmethod
    def _known_label(cls, v):
        if isinstance(v, str) and v not in all_variants():
            raise ValueError(f"unknown RCM variant '{v}'; allowed: {', '.join(all_variants())} or an [rcm] table")
        return v

    def rcm_table(self) -> dict:
        return dict(all_variants()[self.rcm]) if isinstance(self.rcm, str) else dict(self.rcm)

    def name(self) -> str:
        if self.label:
            return self.label
        rcm = self.rcm if isinstance(self.rcm, str) else ",".join(f"{k}={v}" for k, v in sorted(self.rcm.items()))
        return f"{rcm} / {self.controller}"


class SweepConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    name: Name
    seed: Int = Field(default=0, ge=0, lt=2**63)
    repetitions: Int = Field(default=1, ge=1, le=MAX_SWEEP_RUNS)
    motions: list[Name] = Field(min_length=1, max_length=100)
    pairs: list[PairSpec] = Field(min_length=1, max_length=10_000)
    grid: dict[str, Annotated[list[Union[Int, Float]], Field(max_length=10_000)]] = {}
    overrides: dict[str, Any] = {}
    traces: Bool = False

    @field_validator("motions")
    @classmethod
    def _known_motions(cls, v):
        _refuse_unknown(v, MOTIONS, "motion")
        return v

    @field_validator("grid")
    @classmethod
    def _known_grid(cls, v):
        _refuse_unknown(v, GRID_KEYS, "grid key")
        empty = [k for k, vals in v.items() if not vals]
        if empty:
            raise ValueError(f"grid key(s) {empty} need at least one value")
        for k in INTEGER_GRID_KEYS:
            bad = [x for x in v.get(k, ()) if not isinstance(x, int)]
            if bad:
                raise ValueError(f"grid key {k} takes whole numbers of steps, got {bad}")
        return v

    @field_validator("overrides")
    @classmethod
    def _free_overrides(cls, v):
        reserved = [k for k in RESERVED_OVERRIDES if k in v]
        if reserved:
            raise ValueError(f"{reserved} cannot be overridden: the sweep sets them for every run (use the sweep's seed)")
        return v

    @model_validator(mode="after")
    def _bounded_and_consistent(self):
        pert = self.overrides.get("perturbation", {})
        both = [k for k in self.grid if (k == "dt" and "dt" in self.overrides) or (isinstance(pert, dict) and k in pert)]
        if both:
            raise ValueError(f"{both} set both by the grid and by the overrides; give each in one place")
        n = self.run_count()
        if n > MAX_SWEEP_RUNS:
            raise ValueError(f"{n} runs ({len(self.motions)} motions x {len(self.pairs)} pairs x {self.grid_size()} grid points "
                             f"x {self.repetitions} repetitions); at most {MAX_SWEEP_RUNS} are allowed per sweep")
        return self

    def grid_size(self) -> int:
        return math.prod(len(v) for v in self.grid.values())

    def run_count(self) -> int:
        return len(self.motions) * len(self.pairs) * self.grid_size() * self.repetitions

@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: what it is, its seed, and its full scenario (a plain mapping)."""

    run_id: str
    motion: str
    pair: str
    point: dict  # grid point: key -> value
    repetition: int
    seed: int
    scenario: dict
    traces: bool = False


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.=-]+", "_", text).strip("_")


def run_seed(sweep_seed: int, run_id: str) -> int:
    """A 32-bit seed from the sweep seed and the run id only (stable under reordering)."""
    return int(np.random.SeedSequence([sweep_seed, zlib.crc32(run_id.encode())]).generate_state(1)[0])


def grid_points(grid: dict[str, list[float]]) -> list[dict]:
    keys = list(grid)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))] or [{}]


def expand(sweep: SweepConfig, source: str = "sweep") -> list[RunSpec]:
    """Every run, validated as a scenario before anything runs."""
    specs: list[RunSpec] = []
    problems: list[tuple[str, str]] = []
    for motion in sweep.motions:
        for pi, pair in enumerate(sweep.pairs):
            for point in grid_points(sweep.grid):
                for rep in range(sweep.repetitions):
                    point_slug = ",".join(f"{k}={v:g}" for k, v in point.items()) or "nominal"
                    run_id = _slug(f"{motion}__{pair.name()}__{point_slug}__r{rep}")
                    seed = run_seed(sweep.seed, run_id)
                    grid = {"seed": seed, "perturbation": {k: v for k, v in point.items() if k != "dt"}}
                    if "dt" in point:
                        grid["dt"] = point["dt"]
                    over = deep_merge(dict(sweep.overrides), grid)  # overrides merge with the grid, never drop it
                    try:
                        sc = motion_scenario(motion, pair.rcm_table(), pair.controller, name=run_id, case=sweep.name,
                                             overrides=over)
                    except ConfigError as e:
                        problems += [(f"pairs[{pi}] on {motion} at {point_slug}: {f}", m) for f, m in e.problems]
                        continue
                    specs.append(RunSpec(run_id, motion, pair.name(), point, rep, seed, sc, sweep.traces))
    if problems:
        # one message per distinct problem is enough
        seen, uniq = set(), []
        for p in problems:
            key = (p[0].split(" at ")[0], p[1])
            if key not in seen:
                seen.add(key)
                uniq.append(p)
        raise ConfigError(source, uniq)
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        raise ConfigError(source, [("pairs", "two pairs have the same name; give them distinct labels")])
    return specs


def sweep_hash(specs: list[RunSpec]) -> str:
    """SHA-256 of what a sweep resolves to: every run's id, seed, traces flag and full scenario."""
    blob = json.dumps([[s.run_id, s.seed, s.traces, s.scenario] for s in specs], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def load_sweep(path: str | Path) -> SweepConfig:
    """A sweep TOML file, or the name of a bundled one (``image_noise``, ``trocar_error``, ...)."""
    from rcmbench.config import file_or_bundled

    path = file_or_bundled(path, "sweeps")
    data = _read_toml(path)
    try:
        return SweepConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(str(path), _format_errors(e, SweepConfig)) from None
