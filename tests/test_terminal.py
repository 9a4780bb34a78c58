"""What the CLI prints keeps every bracket ([mm], [rcm], rcmbench[bench]) and every column, at 80
and 100 columns: its consoles read no markup, and its tables wrap instead of truncating."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rcmbench.cli import app

CLI = str(Path(sys.executable).with_name("rcmbench"))
COMMANDS = sorted(c.name or c.callback.__name__ for c in app.registered_commands)


def _cli(args, width: int, cwd=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": str(width), "TERM": "dumb"}
    return subprocess.run([CLI, *args], capture_output=True, text=True, env=env, cwd=cwd)


@pytest.mark.parametrize("width", [80, 100])
def test_list_keeps_its_units_and_headers(width):
    out = _cli(["list"], width).stdout
    for text in ("u_c [px]", "s3 [mm]", "alpha [deg]", "[rcm] table", "J u_dot <= v"):
        assert text in out.replace("\n│", " "), text  # a cell may wrap onto the next line
    assert "…" not in out


# every command's --help in one new process (the console entry point's app, called as `rcmbench CMD
# --help` calls it), each help after a marker line with its exit code: one interpreter start, not 20
HELPS = """
import sys
from rcmbench.cli import app
for name in sys.argv[1:]:
    try:
        app([name, "--help"], prog_name="rcmbench")
    except SystemExit as e:
        code = e.code
    print(f"=== {name} exit {code}", flush=True)
"""


@pytest.mark.parametrize("width", [80, 100])
def test_every_help_keeps_its_brackets(width):
    env = {**os.environ, "COLUMNS": str(width), "TERM": "dumb"}
    res = subprocess.run([sys.executable, "-c", HELPS, *COMMANDS], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    helps = {}
    text = res.stdout
    for command in COMMANDS:
        head, _, text = text.partition(f"=== {command} exit ")
        code, _, text = text.partition("\n")
        helps[command] = head
        assert code == "0", (command, code, res.stderr)
    for command, out in helps.items():
        assert f"Usage: rcmbench {command}" in out, command
        assert "…" not in out, command
    assert "[mm]" in helps["design-search"] and "[s]" in helps["bench"]


@pytest.mark.parametrize("width", [80, 100])
def test_errors_keep_their_brackets(tmp_path, width):
    bad = tmp_path / "s.toml"
    bad.write_text('name = "s"\nmotions = ["line"]\n[[pairs]]\nrcm = "RCM 9"\ncontroller = "qp1"\n')
    res = _cli(["sweep", str(bad), "--out", str(tmp_path / "o")], width)
    assert res.returncode == 2 and "[rcm] table" in res.stderr.replace("\n", " ")


@pytest.mark.parametrize("width", [80, 100])
def test_a_run_summary_fits_and_names_each_feature(tmp_path, width):
    """At 80 and 100 columns the summary is a few labelled lines that fit (or the table, where it fits), never a
    block of a line per column; each final feature error is named with its unit."""
    res = _cli(["run", "line_qp1_rcm2", "--out", str(tmp_path / "run")], width)
    assert res.returncode == 0, res.stderr
    text = res.stdout
    summary = text[text.index("Summary"):text.index("wrote ")]
    lines = summary.splitlines()
    assert all(len(line) <= width for line in lines), [line for line in lines if len(line) > width]
    assert "…" not in text
    for name, unit in (("u", "px"), ("v", "px"), ("s3", "mm"), ("alpha", "deg")):
        assert re.search(rf"\b{name} [-+0-9.e]+ {unit}\b", text), (name, text)
    assert "peak RCM error [mm]" in text and "peak d_pivot" in text and "completed at 10.0 s" in text
    assert len(summary.strip().splitlines()) <= 5, summary  # the title and 4 labelled lines


def test_run_quiet_prints_nothing_and_json_prints_one_object(tmp_path):
    quiet = _cli(["run", "line_qp1_rcm2", "--out", str(tmp_path / "q"), "--quiet"], 80)
    assert quiet.returncode == 0 and quiet.stdout == "", quiet.stdout
    assert (tmp_path / "q" / "run.json").is_file()
    res = _cli(["run", "line_qp1_rcm2", "--out", str(tmp_path / "j"), "--json"], 80)
    assert res.returncode == 0, res.stderr
    rec = json.loads(res.stdout)  # the whole of stdout is one JSON object
    assert rec["termination"]["reason"] == "completed" and rec["folder"] == str(tmp_path / "j")
    assert [f["feature"] for f in rec["final_feature_error"]] == ["u", "v", "s3", "alpha"]
    assert [f["unit"] for f in rec["final_feature_error"]] == ["px", "px", "mm", "deg"]
    assert rec["metrics"]["peak_d_pivot_mm"] >= 0.0


def test_a_run_that_stops_early_says_so_in_json_with_exit_1(tmp_path):
    from rcmbench.config import bundled_dir

    text = (bundled_dir("scenarios") / "static_2dof_rcm3_qp1.toml").read_text().replace(
        "position = [-150.0, 625.0, 5.0]", "position = [400.0, 625.0, 5.0]")
    (tmp_path / "lost.toml").write_text(text)
    res = _cli(["run", str(tmp_path / "lost.toml"), "--out", str(tmp_path / "out"), "--json"], 80)
    assert res.returncode == 1
    assert json.loads(res.stdout)["termination"]["reason"] == "target_lost"
