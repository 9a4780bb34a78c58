"""Named target motions for the benchmark matrix and sweeps, on the paper's calibrated scene.

Three are the paper's (its line, its helix, its static 2-DoF target); two are not in the paper:
a figure eight in the target plane and a step change of the desired features. Each is a partial
scenario (trajectory, features, T) that :func:`motion_scenario` completes with the shared gains,
weights and limits of ``data/cases/common.toml`` and an RCM variant and controller.
"""

from __future__ import annotations

import copy
from functools import lru_cache

from rcmbench.cases import deep_merge
from rcmbench.config import _read_toml, bundled_dir, validate_scenario

DESIRED_4DOF = [128.0, 128.0, 100.0, 70.0]

MOTIONS: dict[str, dict] = {
    "line": {
        "T": 10.0,
        "trajectory": {"kind": "line", "start": [-50.0, 525.0, 5.0], "end": [50.0, 525.0, 5.0]},
        "features": {"set": "4dof", "desired": DESIRED_4DOF},
    },
    "helix": {
        "T": 60.0,
        "trajectory": {"kind": "helix", "center": [-150.0, 525.0, 5.0], "radius": 100.0, "rise": 250.0},
        "features": {"set": "4dof", "desired": DESIRED_4DOF},
    },
    "static_2dof": {
        "T": 5.0,
        "trajectory": {"kind": "static", "position": [-150.0, 625.0, 5.0]},
        "features": {"set": "2dof", "desired": [128.0, 128.0]},
    },
    "figure8": {
        "T": 20.0,
        "trajectory": {"kind": "figure8", "center": [-50.0, 525.0, 5.0], "a": 40.0, "b": 40.0},
        "features": {"set": "4dof", "desired": DESIRED_4DOF},
    },
    "step": {
        "T": 10.0,
        "trajectory": {"kind": "static", "position": [-50.0, 525.0, 5.0]},
        "features": {"set": "4dof", "desired": DESIRED_4DOF,
                     "step": {"time": 5.0, "desired": [148.0, 108.0, 110.0, 80.0]}},
    },
}


@lru_cache(maxsize=1)
def _common() -> dict:
    """The shared gains, weights and limits (``data/cases/common.toml``), read once."""
    return _read_toml(bundled_dir("cases") / "common.toml")


def motion_scenario(motion: str, rcm: dict, controller: str, name: str | None = None, case: str = "matrix",
                    overrides: dict | None = None) -> dict:
    """A validated scenario mapping for one motion with one RCM variant and controller."""
    if motion not in MOTIONS:
        raise KeyError(f"unknown motion '{motion}'; allowed: {', '.join(MOTIONS)}")
    d = deep_merge(copy.deepcopy(_common()), copy.deepcopy(MOTIONS[motion]))
    d["rcm"] = dict(rcm)
    d["controller"] = dict(d.get("controller", {}), name=controller)
    d["name"] = name or f"{motion}:{controller}"
    d["case"] = case
    if overrides:
        d = deep_merge(d, overrides)
    return validate_scenario(d, source=f"motion {motion}").model_dump(mode="json")
