"""Every reader of results accepts every run folder the project writes, and refuses anything else in one line."""

import http.client
import json
import shutil

import pandas as pd
import pytest
from typer.testing import CliRunner

import rcmbench
from rcmbench.cli import app
from rcmbench.results import RunFolderError, read_run
from rcmbench.sweep.pipeline import run_sweep
from rcmbench.sweep.spec import PairSpec, SweepConfig
from rcmbench.viewer.server import guard_of, start_server, stop_server, url_of

runner = CliRunner()


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A single run, a sweep run with its trace and one without (all written by the project)."""
    root = tmp_path_factory.mktemp("readers")
    rcmbench.run("line_qp1_rcm2").write(root / "single")
    for traces in (True, False):
        cfg = SweepConfig(name="s", motions=["static_2dof"], pairs=[PairSpec(rcm="RCM 2", controller="qp1")],
                          overrides={"T": 1.0}, traces=traces)
        run_sweep(cfg, root / f"sweep_{traces}", workers=1, plots=False)
    run_of = lambda d: next(p for p in (root / d / "runs").iterdir() if not p.name.startswith("."))  # noqa: E731
    return {"root": root, "single": root / "single", "sweep_trace": run_of("sweep_True"), "sweep_bare": run_of("sweep_False")}


def invoke(*args):
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert "Traceback" not in res.output
    return res


@pytest.mark.parametrize("kind", ["single", "sweep_trace"])
def test_export_accepts_every_run_folder_with_a_trace(folders, kind, tmp_path):
    res = invoke("export", folders[kind], "--html", tmp_path / "r.html")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r.html").stat().st_size > 10_000
    run = read_run(folders[kind])
    assert run.info["scene"]["robot"]["model"] == "ur5" and len(run.trace) >= 1


def test_a_sweep_run_without_its_trace_says_how_to_get_one(folders, tmp_path):
    res = invoke("export", folders["sweep_bare"], "--html", tmp_path / "r.html")
    assert res.exit_code == 2 and "traces = true" in res.output and "--rerun" in res.output
    assert not (tmp_path / "r.html").exists()
    assert read_run(folders["sweep_bare"], need_trace=False).trace is None


def _broken(folders, tmp_path, how: str):
    d = tmp_path / how
    shutil.copytree(folders["single"], d)
    trace, info = d / "trace.parquet", d / "run.json"
    if how == "truncated_trace":
        trace.write_bytes(trace.read_bytes()[: trace.stat().st_size // 2])
    elif how == "empty_json":
        info.write_text("")
    elif how == "garbage_json":
        info.write_bytes(b"\x00\xffnot json at all")
    elif how == "json_list":
        info.write_text("[1, 2, 3]")
    elif how == "no_scene":
        data = json.loads(info.read_text())
        del data["scene"], data["scenario"]  # the scene, and the scenario that holds it too
        info.write_text(json.dumps(data))
    elif how == "missing_columns":
        pd.read_parquet(trace).drop(columns=["d_pivot", "pb_x"]).to_parquet(trace)
    elif how == "zero_rows":
        pd.read_parquet(trace).iloc[:0].to_parquet(trace)
    elif how == "no_trace":
        trace.unlink()
    elif how == "text_trace":
        pd.read_parquet(trace).astype({"d_pivot": str}).to_parquet(trace)
    return d


BROKEN = {"truncated_trace": "not a readable Parquet", "empty_json": "not valid JSON", "garbage_json": "not valid JSON",
          "json_list": "not a JSON object", "no_scene": "'scene' is missing", "missing_columns": "d_pivot",
          "zero_rows": "no rows", "no_trace": "trace.parquet: missing", "text_trace": "non-numeric"}


@pytest.mark.parametrize("how", BROKEN)
@pytest.mark.parametrize("command", ["export", "view"])
def test_broken_folders_are_refused_in_one_line(folders, tmp_path, how, command):
    d = _broken(folders, tmp_path, how)
    args = [command, d] + (["--html", tmp_path / "r.html"] if command == "export" else ["--no-browser", "--port", "0"])
    res = invoke(*args)
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and BROKEN[how] in res.output, res.output
    with pytest.raises(RunFolderError):
        read_run(d)


def test_a_folder_that_is_no_run_at_all_is_refused(tmp_path):
    res = invoke("export", tmp_path, "--html", tmp_path / "r.html")
    assert res.exit_code == 2 and "run.json" in res.output


def _get(port: int, host: str, path: str = "/", **headers) -> int:
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request("GET", path, headers={"Host": host, **headers})
    r = c.getresponse()
    r.read()
    return r.status


def test_the_viewer_binds_the_loopback_address_only_and_refuses_a_foreign_host_or_no_token(folders):
    """In process (no namespace: see tests/viewer/test_isolation.py for the commands), the guard's checks."""
    from rcmbench.viewer.replay import Replay

    server = start_server(0)
    try:
        Replay(server, [folders["single"]])
        guard = guard_of(server)
        assert server.get_host() == "127.0.0.1" and url_of(server) == f"http://127.0.0.1:{guard.port}/?token={guard.token}"
        assert len(guard.token) >= 40  # secrets.token_urlsafe(32)
        with_token = f"/?token={guard.token}"
        for host in (f"127.0.0.1:{guard.port}", f"localhost:{guard.port}"):
            assert _get(guard.port, host, with_token) == 200
        for host in ("evil.example", f"evil.example:{guard.port}", f"127.0.0.1:{guard.port + 1}", ""):
            assert _get(guard.port, host, with_token) == 403  # a page that rebinds its DNS name to 127.0.0.1
        ws = {"Connection": "Upgrade", "Upgrade": "websocket", "Sec-WebSocket-Version": "13",
              "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="}
        own = f"127.0.0.1:{guard.port}"
        assert _get(guard.port, own, with_token, Origin="http://evil.example", **ws) == 403  # another site's socket
        assert _get(guard.port, own, "/", **ws) == 403  # no token
        assert _get(guard.port, own, "/", Cookie=f"{guard.cookie}={guard.token}", **ws) == 101  # the page's cookie
        assert len(guard.refused) == 6
    finally:
        stop_server(server)


def test_the_viewer_refuses_a_broken_folder_before_serving(folders, tmp_path):
    from rcmbench.viewer.replay import Replay

    d = tmp_path / "run"
    shutil.copytree(folders["single"], d)
    (d / "run.json").write_text("{")
    server = start_server(0)
    try:
        with pytest.raises(RunFolderError, match="not valid JSON"):
            Replay(server, [d])
    finally:
        stop_server(server)


@pytest.mark.parametrize("where", ["camera", "scene"])
def test_a_huge_camera_is_refused_before_anything_is_drawn(folders, tmp_path, where):
    """A run.json with a 1e6 x 1e6 px camera took view and export past 7 GB: the camera must be its scene's,
    and a scene's camera is at most 4096 px a side."""
    d = tmp_path / where
    shutil.copytree(folders["single"], d)
    info = json.loads((d / "run.json").read_text())
    target = info["camera"] if where == "camera" else info["scene"]["camera"]
    target["width"] = target["height"] = 1_000_000
    (d / "run.json").write_text(json.dumps(info))
    with pytest.raises(RunFolderError, match="camera"):
        read_run(d)
    res = invoke("export", d, "--html", tmp_path / "r.html")
    assert res.exit_code == 2 and "camera" in res.output and not (tmp_path / "r.html").exists()
