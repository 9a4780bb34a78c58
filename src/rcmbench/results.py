"""Reading run folders back (SPEC section 9): every folder the project writes, and nothing else.

A run folder holds ``run.json`` and, unless it is a sweep run kept without traces,
``trace.parquet``. Three writers make them: ``rcmbench run`` and the Python API, ``rcmbench
reproduce`` (one per case run) and sweeps (``runs/<run_id>/``, whose ``run.json`` also carries the
sweep's ``run_id``, grid ``point`` and ``scenario``). :func:`read_run` accepts each of them and
refuses anything else with a :class:`RunFolderError` naming the file and what is wrong.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from rcmbench.config import ConfigError, validate_scene
from rcmbench.vision.camera import PinholeCamera

MAX_RUN_JSON_BYTES = 64 << 20
# columns every trace has, whatever the arm and the feature set (SPEC section 9)
FIXED_COLUMNS = ("k", "t", "q1", "dq1", "lam", "dlam", "s1", "sd1", "pb_x", "pb_y", "pb_z", "pe_x", "pe_y", "pe_z",
                 "pc_x", "pc_y", "pc_z", "Rc_11", "Rc_33", "ptro_x", "ptro_y", "ptro_z", "prcm_x", "prcm_y", "prcm_z",
                 "ercm_x", "ercm_y", "ercm_z", "ercm_rx", "ercm_ry", "ercm_rz", "d_pivot", "ptar_x", "ptar_y",
                 "ptar_z", "v4_z", "img4_v", "visible", "solver_ok", "solve_us", "sigma_min")


class RunFolderError(ValueError):
    """Not a run folder this project wrote; ``str()`` is one line: the file and what is wrong."""

    def __init__(self, path: Path, message: str):
        self.path, self.message = Path(path), message
        super().__init__(f"{path}: {message}")


@dataclass
class RunFolder:
    """A run read back: ``info`` in the run.json layout of a single run (scene, camera, rcm, ...)."""

    path: Path
    info: dict
    trace: pd.DataFrame | None  # None for a sweep run kept without its trace

    @property
    def name(self) -> str:
        return f"{self.info.get('case', '')}/{self.info.get('run', self.path.name)}"


def read_info(folder: Path) -> dict:
    """``run.json`` of a run folder, as a single run's layout (a sweep run's scenario unfolded)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(folder, "not a folder" if folder.exists() else "no such folder")
    path = folder / "run.json"
    if not path.is_file():
        raise RunFolderError(path, "missing: not a run folder (a run folder holds run.json and trace.parquet)")
    if path.stat().st_size > MAX_RUN_JSON_BYTES:
        raise RunFolderError(path, f"larger than {MAX_RUN_JSON_BYTES} bytes: not a run.json this project wrote")
    try:
        info = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise RunFolderError(path, f"not valid JSON ({e})") from None
    except RecursionError:
        raise RunFolderError(path, "not valid JSON (nested too deep)") from None
    if not isinstance(info, dict):
        raise RunFolderError(path, "not a JSON object")
    if "scene" not in info and isinstance(info.get("scenario"), dict):  # a sweep run's record
        info = _unfold_sweep_record(path, info)
    for key, kind in (("scene", dict), ("camera", dict), ("rcm", dict), ("controller", dict), ("termination", dict)):
        if not isinstance(info.get(key), kind):
            raise RunFolderError(path, f"'{key}' is missing or not an object: not a run.json this project wrote")
    try:
        scene = validate_scene(info["scene"])
    except ConfigError as e:
        raise RunFolderError(path, "its scene is invalid: " + "; ".join(f"{f}: {m}" for f, m in e.problems)) from None
    for key in ("fx", "fy", "cx", "cy", "width", "height"):
        if not isinstance(info["camera"].get(key), (int, float)):
            raise RunFolderError(path, f"camera.{key} is missing or not a number")
    derived = PinholeCamera(scene.camera).intrinsics()  # what the readers draw with
    off = [k for k in ("fx", "fy", "cx", "cy", "width", "height")
           if not abs(float(info["camera"][k]) - float(derived[k])) <= 1e-6 * max(1.0, abs(float(derived[k])))]
    if off:
        raise RunFolderError(path, f"camera.{', camera.'.join(off)} do not match its scene's camera "
                                   f"({derived['width']} x {derived['height']} px): not a run.json this project wrote")
    return info


def _unfold_sweep_record(path: Path, rec: dict) -> dict:
    """A sweep run's record in a single run's layout: what the readers need from its scenario."""
    sc = rec["scenario"]
    scene = sc.get("scene")
    if not isinstance(scene, dict):
        raise RunFolderError(path, "'scenario.scene' is missing: not a run.json this project wrote")
    try:
        camera = PinholeCamera(validate_scene(scene).camera).intrinsics()
    except ConfigError as e:
        raise RunFolderError(path, "its scene is invalid: " + "; ".join(f"{f}: {m}" for f, m in e.problems)) from None
    status = rec.get("status", "unknown")
    info = {
        "case": sc.get("case", ""), "run": rec.get("run_id", sc.get("name", "")), "rcm": sc.get("rcm"),
        "controller": sc.get("controller"), "features": (sc.get("features") or {}).get("set"),
        "feature_options": sc.get("features") or {}, "dt": sc.get("dt"), "T": sc.get("T"), "seed": rec.get("seed"),
        "scene": scene, "camera": camera, "metrics": rec.get("metrics") or {},
        "termination": {"reason": status, "t": (rec.get("metrics") or {}).get("termination_t_s"),
                        "detail": rec.get("error") or ""},
    }
    return {**rec, **info}


def read_trace(folder: Path, info: dict | None = None) -> pd.DataFrame:
    """``trace.parquet`` of a run folder, checked: readable, the SPEC's columns, at least one row."""
    folder = Path(folder)
    path = folder / "trace.parquet"
    if not path.is_file():
        hint = ""
        if info is not None and "run_id" in info:
            hint = ("; this sweep run was kept without its trace: set traces = true in the sweep file, "
                    f"or re-run it alone with `rcmbench sweep FILE --out OUT --rerun {info['run_id']}`")
        raise RunFolderError(path, "missing" + hint)
    try:
        trace = pd.read_parquet(path)
    except Exception as e:  # pyarrow raises several kinds for truncated or foreign files
        why = str(e).replace(f"'{path}'", "the file").replace(str(path), "the file").splitlines()[0][:160]
        raise RunFolderError(path, f"not a readable Parquet file ({type(e).__name__}: {why})") from None
    missing = [c for c in FIXED_COLUMNS if c not in trace.columns]
    if missing:
        raise RunFolderError(path, f"missing trace column(s) {', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''}")
    if len(trace) == 0:
        raise RunFolderError(path, "has no rows")
    bad = [c for c in trace.columns if not pd.api.types.is_numeric_dtype(trace[c]) and not pd.api.types.is_bool_dtype(trace[c])]
    if bad:
        raise RunFolderError(path, f"non-numeric trace column(s) {', '.join(bad[:6])}")
    if info is not None:
        scene = validate_scene(info["scene"])
        nq = len(scene.robot.q0) + scene.scope.n_bend
        q = [c for c in trace.columns if c.startswith("q") and c[1:].isdigit()]
        if len(q) != nq:
            raise RunFolderError(path, f"has {len(q)} joint columns q1..; its run.json's scene has {nq}")
    return trace


def read_run(folder: Path, need_trace: bool = True) -> RunFolder:
    """A run folder read and checked (see the module docstring); RunFolderError otherwise."""
    folder = Path(folder)
    info = read_info(folder)
    trace = read_trace(folder, info) if need_trace or (folder / "trace.parquet").exists() else None
    return RunFolder(folder, info, trace)
