"""Adopt each arm's best set-up: copy what `rcmbench best-setup --robot NAME --out DIR/best_NAME` found
into the bundled data, so that `rcmbench reproduce --robot all` compares every arm at its own best
set-up beside the UR5's (src/rcmbench/cases.py, best_cases).

    .venv/bin/python tools/adopt_best_setups.py robustness ur10 panda xarm7

For each arm: DIR/best_NAME/best_scene.toml (the best trial's calibrated scene) becomes
src/rcmbench/data/scenes/best_NAME.toml, and its gains, weights and limits (best.json's overrides) an
entry of src/rcmbench/data/robustness/best_setups.toml, with the command that found it.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "rcmbench" / "data"


def _toml_value(v) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(float(v)) if isinstance(v, float) else str(v)


def main(folder: Path, arms: list[str]) -> None:
    lines = ["# Each arm's best set-up over data/robustness/paper_space.toml, adopted by tools/adopt_best_setups.py",
             "# from what `rcmbench best-setup --robot NAME` found; its scene is scenes/best_NAME.toml.", ""]
    for arm in arms:
        src = folder / f"best_{arm}"
        info = json.loads((src / "best.json").read_text())
        best = info["best"]
        text = (src / "best_scene.toml").read_text()
        (DATA / "scenes" / f"best_{arm}.toml").write_text(re.sub(r'(?m)^name = ".*"$', f'name = "best_{arm}"', text, count=1))
        lines += [f"[{arm}]", f"scene = \"best_{arm}\"",
                  f"command = {json.dumps(info['command'] or 'rcmbench best-setup --robot ' + arm)}",
                  f"trial = \"{best['trial']}\"", f"trials = {info['trials']}",
                  f"overrides = {_toml_value(best['overrides'])}", ""]
        print(f"{arm}: trial {best['trial']}, {best['claims_passed']} claims -> scenes/best_{arm}.toml")
    (DATA / "robustness" / "best_setups.toml").write_text("\n".join(lines))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2:])
