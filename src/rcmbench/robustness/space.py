"""The declared space of plausible set-ups (``data/robustness/*.toml``) and designs over it.

A space names, per unstated parameter, its range; :func:`design` draws a scrambled Sobol design
(scipy.stats.qmc, seeded) of N samples over the unit cube and maps it onto the ranges
(``ik_branch`` to integers). :func:`apply` turns one sample into the design scene it describes
and the controllers' shared settings.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, field_validator

from rcmbench.config import SceneConfig, _read_toml, bundled_dir, load_scene, resolve_scene_path

PARAMETERS = {  # name -> unit (the space file's keys)
    "base_x": "mm", "base_y": "mm", "base_z": "mm", "base_yaw": "deg", "mount_offset": "mm", "mount_tilt": "deg",
    "mount_tilt_y": "deg", "L_rod": "mm", "ik_branch": "-", "K_s": "1/s", "K_rcm": "1/s", "log10_W_u": "-", "joint_velocity": "deg/s",
}
INTEGER = ("ik_branch",)


class Space(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
    design: str
    parameters: dict[str, tuple[float, float]]

    @field_validator("parameters", mode="before")
    @classmethod
    def _ranges(cls, v):
        if not isinstance(v, dict):
            raise ValueError("a table of name = [low, high]")
        out = {}
        for name, r in v.items():
            if name not in PARAMETERS:
                raise ValueError(f"unknown parameter '{name}'; allowed: {', '.join(PARAMETERS)}")
            if not (isinstance(r, list) and len(r) == 2 and all(isinstance(x, (int, float)) for x in r) and r[0] <= r[1]):
                raise ValueError(f"{name}: give [low, high] with low <= high")
            out[name] = (float(r[0]), float(r[1]))
        return out

    def design_scene(self) -> SceneConfig:
        return load_scene(resolve_scene_path(self.design, None))


def space_text(space: "Space") -> str:
    """The space's ranges in one line, with units: ``base_x -500..500 mm, ..., ik_branch 0..7``."""
    return ", ".join(f"{k} {lo:g}..{hi:g}" + ("" if PARAMETERS[k] == "-" else f" {PARAMETERS[k]}")
                     for k, (lo, hi) in space.parameters.items())


def bundled_space(name: str = "paper_space") -> Path:
    return bundled_dir("cases").parent / "robustness" / f"{name}.toml"


def load_space(path: str | Path | None = None) -> Space:
    """A space file (default: the bundled ``paper_space.toml``), validated."""
    p = Path(path) if path is not None else bundled_space()
    return Space.model_validate(_read_toml(p))


def design(space: Space, n: int, seed: int) -> pd.DataFrame:
    """N samples (rows, in the space's units), a scrambled Sobol sequence seeded by ``seed``."""
    from scipy.stats import qmc

    names = list(space.parameters)
    with warnings.catch_warnings():  # the first n points; n a power of two keeps the sequence's balance (scipy says so)
        warnings.filterwarnings("ignore", message="The balance properties of Sobol")
        u = qmc.Sobol(d=len(names), scramble=True, seed=seed).random(n)
    lo = np.array([space.parameters[k][0] for k in names])
    hi = np.array([space.parameters[k][1] for k in names])
    x = lo + u * (hi - lo)
    df = pd.DataFrame(x, columns=names)
    for k in INTEGER:
        if k in df:
            a, b = space.parameters[k]
            df[k] = np.minimum(np.floor(a + u[:, names.index(k)] * (b - a + 1)), b).astype(int)
    return df


def apply(design_scene: SceneConfig, sample: dict) -> tuple[SceneConfig, dict]:
    """The design scene a sample describes (base, mount, L_rod) and the scenario overrides it sets
    (gains, W_u, joint velocity limit), as a partial scenario mapping."""
    d = design_scene.model_dump()
    base = d["robot"]["base"]
    xyz, rpy = list(base["xyz"]), list(base["rpy"])
    for i, k in enumerate(("base_x", "base_y", "base_z")):
        if k in sample:
            xyz[i] = float(sample[k])
    if "base_yaw" in sample:
        rpy[2] = float(sample["base_yaw"])
    d["robot"]["base"] = {"xyz": tuple(xyz), "rpy": tuple(rpy)}
    mount = d["scope"]["mount"]
    mxyz, mrpy = list(mount["xyz"]), list(mount["rpy"])
    if "mount_offset" in sample:
        mxyz[2] = float(sample["mount_offset"])
    if "mount_tilt" in sample:  # about the flange's x
        mrpy[0] = float(sample["mount_tilt"])
    if "mount_tilt_y" in sample:  # about the flange's y
        mrpy[1] = float(sample["mount_tilt_y"])
    d["scope"]["mount"] = {"xyz": tuple(mxyz), "rpy": tuple(mrpy)}
    if "L_rod" in sample:
        d["scope"]["L_rod"] = float(sample["L_rod"])
    overrides: dict = {}
    gains = {k: float(sample[k]) for k in ("K_s", "K_rcm") if k in sample}
    if gains:
        overrides["controller"] = {"gains": gains}
    if "log10_W_u" in sample:
        overrides.setdefault("controller", {})["weights"] = {"W_u": float(10.0 ** sample["log10_W_u"])}
    if "joint_velocity" in sample:
        overrides["limits"] = {"joint_velocity": float(sample["joint_velocity"])}
    return SceneConfig.model_validate(d), overrides
