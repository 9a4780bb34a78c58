"""Shared fixtures: the default scene, scenario mappings, simulations at random configurations."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from rcmbench.config import load_scene, resolve_scene_path, validate_scenario
from rcmbench.sim.simulator import Simulation

LINE = {"kind": "line", "start": [-50.0, 525.0, 5.0], "end": [50.0, 525.0, 5.0]}
STATIC_4DOF = {"kind": "static", "position": [-50.0, 525.0, 5.0]}
STATIC_2DOF = {"kind": "static", "position": [-150.0, 625.0, 5.0]}


def rcm_tables() -> dict[str, dict]:
    """Every RCM variant to test: the paper's (and the VFI's) from ``RCM_VARIANTS``, a VFI with
    insertion bounds, and each other registered model (a plug-in) with its ``example_options``."""
    from rcmbench.registry import RCM_MODELS
    from rcmbench.variants import RCM_VARIANTS

    out = dict(RCM_VARIANTS)
    out["RCM 4 (VFI, 2 mm, insertion bounds)"] = {"model": "vfi", "r_max": 2.0, "eta": 2.0, "lambda_min": 0.2,
                                                  "lambda_max": 0.9}
    seen = {t["model"] for t in out.values()}
    for name in RCM_MODELS:
        if name not in seen:
            out[name] = {"model": name, **RCM_MODELS[name].example_options}
    return out


RCM_TABLES = rcm_tables()


def default_scene_dict() -> dict:
    return load_scene(resolve_scene_path("default", None)).model_dump(mode="json")


def scenario_dict(rcm: dict | None = None, controller: str = "qp1", features: str | dict = "4dof", **over) -> dict:
    """A valid scenario mapping on the default scene; ``features`` is a set name or a [features] table."""
    feats = {"set": features} if isinstance(features, str) else dict(features)
    d = {
        "name": "test",
        "case": "test",
        "scene": default_scene_dict(),
        "T": 10.0,
        "dt": 0.1,
        "trajectory": STATIC_4DOF if feats["set"] == "4dof" else STATIC_2DOF,
        "features": feats,
        "rcm": rcm or {"model": "rcm2", "n_rcm": 2, "closed_loop": True},
        "controller": {"name": controller},
    }
    d.update(copy.deepcopy(over))
    return d


def valid_pairs(controllers=None) -> list[tuple[str, str]]:
    """Every (RCM variant label, controller name) pair a scenario accepts, over ``controllers`` (names;
    default: every registered controller)."""
    from rcmbench.config import ConfigError
    from rcmbench.registry import CONTROLLERS
    from rcmbench.variants import RCM_VARIANTS

    out = []
    for label, rcm in RCM_VARIANTS.items():
        for name in CONTROLLERS if controllers is None else controllers:
            try:
                validate_scenario(scenario_dict(rcm=rcm, controller=name))
            except ConfigError:
                continue
            out.append((label, name))
    return out


def make_sim(**kw) -> Simulation:
    return Simulation(validate_scenario(scenario_dict(**kw)))


def random_configurations(sim: Simulation, n: int = 20, spread: float = 0.15, seed: int = 1) -> list[np.ndarray]:
    """Joint configurations around q0 [rad] (the target stays in view for small spreads)."""
    rng = np.random.default_rng(seed)
    return [sim.robot.q0 + rng.uniform(-spread, spread, sim.robot.nq) for _ in range(n)]


def central_difference(f, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """d f / d x by central differences; f returns a 1-D array."""
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = eps
        cols.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * eps))
    return np.column_stack(cols)


def rel_err(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.linalg.norm(A - B) / max(np.linalg.norm(B), 1e-300))


@pytest.fixture(scope="session")
def sim() -> Simulation:
    return make_sim()
