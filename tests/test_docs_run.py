"""The README and docs/*.md run as written, and stay so.

Every fenced ``sh``, ``python`` or ``toml`` block of README.md and docs/*.md carries a marker on the line
before it: ``<!-- runnable -->`` (the block is run), ``<!-- runnable: FILE -->`` (the block is saved as
FILE, for the blocks after it) or ``<!-- not runnable: why -->``. A document's runnable blocks run in
order, in one fresh temporary folder (with ``.venv`` there pointing at the installed package's
environment, so ``.venv/bin/rcmbench`` works as from a clone): shell blocks with ``bash -e``, Python
blocks in a new interpreter. A block added without a marker fails the first test.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(sh|python|toml)\n(.*?)^```", re.M | re.S)
MARK = re.compile(r"<!--\s*(runnable(?::\s*(?P<file>\S+))?|not runnable:\s*(?P<why>[^>]+?))\s*-->\s*\Z")
TIMEOUT_S = 300  # one block, at most


def blocks(doc: Path) -> list[dict]:
    """Each marked block of ``doc``: lang, body, and what to do with it (run, save as FILE, or skip)."""
    text = doc.read_text()
    out = []
    for m in FENCE.finditer(text):
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        mark = MARK.search(before)
        line = text[: m.start()].count("\n") + 1
        out.append({"lang": m.group(1), "body": m.group(2), "line": line,
                    "action": None if mark is None else ("skip" if mark.group("why") else
                                                         ("save" if mark.group("file") else "run")),
                    "file": mark.group("file") if mark else None})
    return out


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_code_block_says_whether_it_runs(doc):
    unmarked = [f"{doc.name}:{b['line']} ({b['lang']})" for b in blocks(doc) if b["action"] is None]
    assert not unmarked, f"code blocks without a <!-- runnable --> or <!-- not runnable: why --> marker: {unmarked}"


RUNNABLE = [d for d in DOCS if any(b["action"] in ("run", "save") for b in blocks(d))]


@pytest.mark.parametrize("doc", RUNNABLE, ids=lambda p: p.name)
def test_the_runnable_blocks_run_in_a_fresh_folder(doc, tmp_path):
    (tmp_path / ".venv").symlink_to(Path(sys.prefix))
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "COLUMNS": "100"}
    env.pop("PYTHONPATH", None)  # the installed package, not this checkout's path
    for b in blocks(doc):
        where = f"{doc.name}:{b['line']}"
        if b["action"] == "save":
            (tmp_path / b["file"]).write_text(b["body"])
        elif b["action"] == "run":
            cmd = ["bash", "-euo", "pipefail", "-c", b["body"]] if b["lang"] == "sh" else [sys.executable, "-c", b["body"]]
            assert b["lang"] in ("sh", "python"), f"{where}: only sh and python blocks run"
            res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
            assert res.returncode == 0, f"{where} failed (exit {res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"


def test_the_readme_scenario_is_the_bundled_line_example_but_for_what_it_says():
    """The README's my_scenario.toml sets the bundled line_qp1_rcm2's values, except its name (and case), the
    example termination limits and the 180 deg/s velocity limit (as the text before it says)."""
    from rcmbench.config import load_scenario, validate_scenario
    import tomllib

    (mine,) = [b["body"] for b in blocks(ROOT / "README.md") if b["file"] == "my_scenario.toml"]
    d = validate_scenario(tomllib.loads(mine)).model_dump()
    bundled = load_scenario("line_qp1_rcm2").model_dump()
    for key in ("name", "case", "termination", "limits"):
        d.pop(key), bundled.pop(key)
    assert d == bundled
