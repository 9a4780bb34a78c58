"""The replay: one run folder (or several) packed into a self-contained HTML player.

The page carries everything it shows (meshes, poses, trace) as base64 arrays inside the file and
draws with a 2-D canvas (no WebGL, no script or font fetched), so it plays offline from the file
system in any browser, headless ones included. ``rcmbench view`` serves the same page live.
"""

from __future__ import annotations

import base64
import json
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from rcmbench.config import validate_scene
from rcmbench.outputs import write_file
from rcmbench.results import read_run
from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.vision.features import desired_image_polygon
from rcmbench.viewer.meshes import RobotMeshes

PALETTE = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860"]


def _b64(a: np.ndarray, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


def _cols(tr: pd.DataFrame, names: list[str]) -> np.ndarray:
    return tr[names].to_numpy(dtype=float)


def load_run(run_dir: Path) -> tuple[pd.DataFrame, dict]:
    """The trace and run.json of a run folder, checked (:func:`rcmbench.results.read_run`)."""
    run = read_run(run_dir)
    return run.trace, run.info


def run_payload(run_dir: Path, index: int = 0, stride: int = 1) -> dict:
    """Everything the player needs for one run, in mm and px (positions in {s})."""
    tr, info = load_run(run_dir)
    tr = tr.iloc[::stride].reset_index(drop=True)
    robot = LaparoscopeRobot(validate_scene(info["scene"]))
    meshes = RobotMeshes(robot)
    q = _cols(tr, [f"q{i}" for i in range(1, robot.nq + 1)])
    poses = np.stack([meshes.poses(qk) for qk in q])  # (K, n, 4, 4) [m]
    bend = bent_section(robot, tr)
    pose_rows = np.concatenate((poses[:, :, :3, :3].reshape(len(q), -1, 9), poses[:, :, :3, 3:].reshape(len(q), -1, 3) * 1e3), axis=2)
    n_feat = len([c for c in tr.columns if c.startswith("sd")])
    cam = info["camera"]
    feats = info.get("feature_options", {})
    units = ["px", "px", "mm", "deg"][:n_feat]
    desired_poly = None
    if n_feat == 4:
        t = info["scene"]["target"]
        desired = tr[[f"sd{i}" for i in range(1, 5)]].iloc[0].to_numpy(dtype=float)
        desired_poly = desired_image_polygon(desired, t["width"], t["height"], cam["fx"]).ravel().tolist()
    return {
        "name": f"{info.get('case', '')}/{info.get('run', Path(run_dir).name)}",
        "color": PALETTE[index % len(PALETTE)],
        "rcm": info["rcm"], "controller": info["controller"]["name"], "termination": info["termination"],
        "K": len(tr), "t": tr["t"].tolist(),
        "meshes": [{"name": m.name, "v": _b64(m.vertices * 1e3, "<f4"), "f": _b64(m.faces, "<u4")} for m in meshes.meshes],
        "poses": _b64(pose_rows, "<f4"),
        "pb": _b64(_cols(tr, ["pb_x", "pb_y", "pb_z"]), "<f4"),
        "pe": _b64(_cols(tr, ["pe_x", "pe_y", "pe_z"]), "<f4"),
        "pc": _b64(_cols(tr, ["pc_x", "pc_y", "pc_z"]), "<f4"),
        "bend": None if bend is None else _b64(bend, "<f4"), "bend_n": 0 if bend is None else bend.shape[1],
        "ptro": _b64(_cols(tr, ["ptro_x", "ptro_y", "ptro_z"]), "<f4"),
        "prcm": _b64(_cols(tr, ["prcm_x", "prcm_y", "prcm_z"]), "<f4"),
        "Rc": _b64(_cols(tr, [f"Rc_{i}{j}" for i in range(1, 4) for j in range(1, 4)]), "<f4"),
        "tv": _b64(_cols(tr, [f"v{n}_{a}" for n in range(1, 5) for a in "xyz"]), "<f4"),
        "img": _b64(_cols(tr, [f"img{n}_{c}" for n in range(1, 5) for c in "uv"]), "<f4"),
        "s": _b64(_cols(tr, [f"s{i}" for i in range(1, n_feat + 1)]), "<f4"),
        "sd": _b64(_cols(tr, [f"sd{i}" for i in range(1, n_feat + 1)]), "<f4"),
        "e": _b64(_cols(tr, ["ercm_rx", "ercm_ry", "ercm_rz"]), "<f4"),
        "dpiv": _b64(_cols(tr, ["d_pivot"]), "<f4"),
        "lam": _b64(_cols(tr, ["lam"]), "<f4"),
        "visible": tr["visible"].astype(int).tolist(),
        "nf": n_feat, "units": units, "feature_set": feats.get("set", "4dof" if n_feat == 4 else "2dof"),
        "camera": cam, "desired_poly": desired_poly,
    }


def bent_section(robot: LaparoscopeRobot, tr: pd.DataFrame, n: int = 8) -> np.ndarray | None:
    """(K, n + 1, 3) points [mm] in {s} of a flexible scope's bending section per step (None if rigid)."""
    if robot.bending is None:
        return None
    q = _cols(tr, [f"q{i}" for i in range(1, robot.nq + robot.n_bend + 1)])
    out = np.empty((len(q), n + 1, 3))
    for k, x in enumerate(q):
        kin = robot.kinematics(x[: robot.nq], x[robot.nq :])
        out[k] = (kin.p_e + robot.bending.arc(x[robot.nq :], n) @ kin.R.T) * 1e3
    return out


def player_template() -> str:
    return (resources.files("rcmbench") / "data" / "viewer" / "player.html").read_text()


def replay_html(run_dirs: list[Path], title: str | None = None, stride: int = 1) -> str:
    """The self-contained player for one or more runs (overlaid; the panel follows the selected one)."""
    payload = {"title": title or ", ".join(Path(d).name for d in run_dirs),
               "runs": [run_payload(Path(d), i, stride) for i, d in enumerate(run_dirs)]}
    data = json.dumps(payload, separators=(",", ":")).replace("</", "<\\/")
    return player_template().replace("/*__RCMBENCH_DATA__*/null", data)


def export_html(run_dirs: list[Path], out: Path, stride: int = 1) -> Path:
    """Write the player for ``run_dirs`` to ``out`` (atomically)."""
    return write_file(Path(out), replay_html(run_dirs, stride=stride))
