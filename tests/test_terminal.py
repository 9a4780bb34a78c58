"""What the CLI prints keeps every bracket ([mm], [rcm], rcmbench[bench]) and every column, at 80
and 100 columns: its consoles read no markup, and its tables wrap instead of truncating."""

import os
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
def test_the_run_summary_keeps_every_column(tmp_path, width):
    res = _cli(["run", "line_qp1_rcm2", "--out", str(tmp_path / "r")], width)
    assert res.returncode == 0, res.stderr
    out = res.stdout
    for header in ("case", "run", "peak", "[mm]", "d_pivot", "feature", "termination"):
        assert header in out, header
    assert "…" not in out and "completed" in out
