"""Every `rcmbench` command line of the README parses (its command and options exist, its values have the
right types), the ones not run too; tests/test_docs_run.py runs the blocks marked runnable."""

import re
import shlex
from pathlib import Path

import click
import pytest
from typer.main import get_command

from rcmbench.cli import app

README = (Path(__file__).parents[1] / "README.md").read_text()
BLOCKS = re.findall(r"```(\w+)\n(.*?)```", README, flags=re.S)


def _blocks(lang: str) -> list[str]:
    return [body for kind, body in BLOCKS if kind == lang]


def _command_lines() -> list[str]:
    out = []
    for body in _blocks("sh"):
        for line in body.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith(".venv/bin/rcmbench"):
                out.append(line)
    return out


@pytest.mark.parametrize("line", _command_lines())
def test_every_command_line_parses(line):
    cli = get_command(app)
    args = shlex.split(line)[1:]
    ctx = click.Context(cli, info_name="rcmbench")
    name, *rest = args  # no group options in the README
    sub = cli.get_command(ctx, name)
    assert sub is not None, f"no command {name!r}"
    sub.make_context(name, rest, parent=ctx)  # raises on an unknown option or a bad value
