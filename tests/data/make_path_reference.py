"""Write tests/data/reference_paths.parquet: traces of the runs the object path used to take alone.

Until the one step path (issue 13) the flexible scope, latency and any part without a compiled
kernel ran through a second implementation of the step (``Simulation.object_step``). These runs
were recorded with it, at the commit before it was removed, and remade by the C++ engine when the
numba step left (issue 32; docs/performance.md, "The C++ engine"):
    .venv/bin/python tests/data/make_path_reference.py
``tests/sim/test_reference.py`` checks the one step path against them within the same physical
tolerances as the paper's cases.
"""

from pathlib import Path

import pandas as pd

import rcmbench
from rcmbench.config import load_scene
from rcmbench.variants import RCM_VARIANTS

LINE = {"kind": "line", "start": [-50.0, 525.0, 5.0], "end": [50.0, 525.0, 5.0]}
HELIX = {"kind": "helix"}


HERE = Path(__file__).parent  # the scenes these runs were recorded on (the paper scenes of that time), pinned


def _flex(locked: bool = False) -> dict:
    d = load_scene(HERE / "reference_scene_flexible.toml").model_dump(mode="json")
    d["scope"]["bending_locked"] = locked
    return d


def _paper() -> dict:
    return load_scene(HERE / "reference_scene.toml").model_dump(mode="json")


def scenarios() -> dict[str, dict]:
    """The runs: a flexible scope under every RCM model family and a QP, PI and QP 3; locked bending;
    latency with and without pixel noise."""
    # recorded with no lateral bound (termination.max_pivot had none then): pinned, so that the check of the
    # numbers stays one of the numbers
    base = {"T": 4.0, "trajectory": LINE, "limits": {"joint_velocity": 30.0}, "termination": {"max_pivot": None}}
    out = {}
    for label, ctrl in (("RCM 2", "qp1"), ("RCM 1 (s-plane)", "pi1"), ("RCM 3", "qp3"), ("RCM 2 (N_rcm=3)", "qp2")):
        out[f"flexible/{label}/{ctrl}"] = {**base, "scene": _flex(), "rcm": RCM_VARIANTS[label], "controller": {"name": ctrl}}
    out["flexible_locked/RCM 2/pi2"] = {**base, "scene": _flex(True), "rcm": RCM_VARIANTS["RCM 2"],
                                        "controller": {"name": "pi2"}}
    out["latency/RCM 2/qp1"] = {**base, "scene": _paper(), "rcm": RCM_VARIANTS["RCM 2"], "controller": {"name": "qp1"},
                                "perturbation": {"latency_steps": 3}}
    out["latency_noise/RCM 3/pi1"] = {**base, "scene": _paper(), "rcm": RCM_VARIANTS["RCM 3"],
                                      "controller": {"name": "pi1"}, "seed": 7,
                                      "perturbation": {"latency_steps": 2, "image_noise_px": 0.5}}
    for k, d in out.items():
        d["name"] = k.replace("/", "_").replace(" ", "")
    return out


def reference_frame() -> pd.DataFrame:
    frames = []
    for key, sc in scenarios().items():
        tr = rcmbench.run(sc).trace.drop(columns=["solve_us"])
        tr.insert(0, "run", key)
        frames.append(tr)
    return pd.concat(frames, ignore_index=True)


if __name__ == "__main__":
    out = Path(__file__).with_name("reference_paths.parquet")
    reference_frame().to_parquet(out, index=False, compression="zstd")
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB)")
