"""Outputs are crash-safe: --out is checked before a run, folders are written whole or not at all."""

import json

import pytest
from typer.testing import CliRunner

import rcmbench
import rcmbench.api
from rcmbench.cases import bundled_cases
from rcmbench.cli import app
from rcmbench.outputs import MARKER, OutputError, check_output_folder, write_folder
from rcmbench.reproduce import reproduce

runner = CliRunner()
SCENARIO = "line_qp1_rcm2"


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a simulation starts: a refused --out must be refused before any run."""

    def boom(*a, **k):
        raise AssertionError("a simulation ran before --out was checked")

    monkeypatch.setattr(rcmbench.api, "run", boom)


def invoke(*args):
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    return res


def test_an_out_that_is_a_file_is_refused_before_the_run(tmp_path, no_simulation):
    f = tmp_path / "taken"
    f.write_text("not a folder")
    res = invoke("run", SCENARIO, "--out", f)
    assert res.exit_code == 2 and "is a file" in res.output
    assert f.read_text() == "not a folder"


@pytest.mark.parametrize("where", ["under_a_file", "/sys/rcmbench-out", "/proc/rcmbench/out"])
def test_an_unwritable_out_is_refused_before_the_run(tmp_path, no_simulation, where):
    if where == "under_a_file":
        (tmp_path / "f").write_text("")
        where = tmp_path / "f" / "out"
    res = invoke("run", SCENARIO, "--out", where)
    assert res.exit_code == 2 and "cannot" in res.output


def test_a_foreign_folder_is_refused_even_with_force(tmp_path, no_simulation):
    (tmp_path / "thesis.tex").write_text("years of work")
    for extra in ([], ["--force"]):
        res = invoke("run", SCENARIO, "--out", tmp_path, *extra)
        assert res.exit_code == 2 and "not written by `rcmbench run`" in res.output
    assert (tmp_path / "thesis.tex").read_text() == "years of work"


def test_a_run_folder_is_replaced_only_with_force_and_then_whole(tmp_path):
    out = tmp_path / "run"
    assert invoke("run", SCENARIO, "--out", out).exit_code == 0
    assert json.loads((out / MARKER).read_text())["command"] == "run"
    (out / "replay.html").write_text("a replay of the earlier run")
    res = invoke("run", SCENARIO, "--out", out)
    assert res.exit_code == 2 and "--force" in res.output
    assert invoke("run", SCENARIO, "--out", out, "--force").exit_code == 0
    assert not (out / "replay.html").exists()  # nothing of the earlier run is left beside the new one
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "run.json", "trace.parquet"])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary siblings left


def test_a_write_that_fails_leaves_the_earlier_run_as_it_was(tmp_path, monkeypatch):
    out = tmp_path / "run"
    r = rcmbench.run(SCENARIO)
    r.write(out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(self):
        raise OSError("disk full")

    monkeypatch.setattr(rcmbench.api.Result, "run_record", broken)
    with pytest.raises(OSError, match="disk full"):
        r.write(out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_write_folder_is_all_or_nothing(tmp_path):
    out = tmp_path / "x"
    write_folder(out, lambda d: (d / "a").write_text("1"))

    def half(d):
        (d / "b").write_text("2")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_folder(out, half)
    assert [p.name for p in out.iterdir()] == ["a"]
    write_folder(out, lambda d: (d / "c").write_text("3"))
    assert [p.name for p in out.iterdir()] == ["c"]


def test_stale_temporary_siblings_of_dead_processes_are_removed(tmp_path):
    stale = tmp_path / ".out.tmp-999999999-deadbeef"  # a pid that cannot run
    stale.mkdir()
    check_output_folder(tmp_path / "out", "run")
    assert not stale.exists()


def test_reproduce_refreshes_its_folder_whole_and_refuses_a_foreign_one(tmp_path):
    cases = [c for c in bundled_cases() if c.id == "case5"]
    out = tmp_path / "results"
    first = reproduce(out, cases=cases, replays=False)
    assert all(p.exists() for p in first.figures) and (out / "report.md").exists()
    (out / "case5" / "rcm2_n2" / "stale.html").write_text("from an older reproduction")
    second = reproduce(out, cases=cases, replays=False)  # a second `make reproduce`: no --force needed
    assert not (out / "case5" / "rcm2_n2" / "stale.html").exists()
    assert all(p.exists() for p in second.figures)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    with pytest.raises(OutputError, match="not written by `rcmbench reproduce`"):
        reproduce(foreign, cases=cases, replays=False)
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]


def test_reproduce_cli_refuses_a_foreign_out_before_running(tmp_path, no_simulation):
    (tmp_path / "notes.txt").write_text("keep")
    res = invoke("reproduce", "--out", tmp_path)
    assert res.exit_code == 2 and "not written by `rcmbench reproduce`" in res.output


def test_export_refuses_a_folder_as_its_file_before_rendering(tmp_path):
    run_dir = tmp_path / "run"
    rcmbench.run(SCENARIO).write(run_dir)
    (tmp_path / "a.html").mkdir()
    res = invoke("export", run_dir, "--html", tmp_path / "a.html")
    assert res.exit_code == 2 and "is a folder" in res.output
    res = invoke("export", run_dir, "--gif", tmp_path / "a.png")
    assert res.exit_code == 2 and ".gif or .mp4" in res.output
