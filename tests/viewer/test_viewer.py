"""The replay in a real browser (headless Chromium), the animations, and the live viewer."""

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

import rcmbench
from rcmbench.cli import app
from rcmbench.viewer.animate import write_animation
from rcmbench.viewer.replay import export_html
from rcmbench.viewer.server import ReplayServer
from tests.conftest import LINE, scenario_dict
from rcmbench.variants import RCM_VARIANTS

WINDOW = (1300, 760)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="session")
def chromium() -> str:
    """Debian's chromium, installed here when missing (the tests' setup, as CI runs them)."""
    exe = shutil.which("chromium")
    if exe is None:
        subprocess.run(["apt-get", "update", "-qq"], check=False, capture_output=True)
        subprocess.run(["apt-get", "install", "-y", "-qq", "chromium"], check=True, capture_output=True)
        exe = shutil.which("chromium")
    assert exe, "chromium could not be installed"
    return exe


def browse(chromium: str, url: str, *extra: str) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([chromium, *FLAGS, f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
                               "--virtual-time-budget=5000", *extra, url], capture_output=True, text=True, timeout=120)


def state(chromium: str, url: str) -> dict:
    dom = browse(chromium, url, "--dump-dom").stdout
    m = re.search(r'<pre id="state">([^<]*)</pre>', dom)
    assert m, dom[:500]
    return json.loads(m.group(1).replace("&quot;", '"'))


def screenshot(chromium: str, url: str, path: Path) -> np.ndarray:
    browse(chromium, url, f"--screenshot={path}")
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    a = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS["RCM 1 (s-plane)"], trajectory=LINE, T=3.0, name="s_plane"))
    b = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS["RCM 1 (rcm-plane)"], trajectory=LINE, T=3.0, name="rcm_plane"))
    return [a.write(out / "s_plane"), b.write(out / "rcm_plane")]


def robot_region(st: dict) -> tuple[slice, slice]:
    b, c = st["robot_bbox"], st["canvas"]
    x0, x1 = int(c["left"] + b["x0"]) + 1, int(c["left"] + b["x1"]) - 1
    y0, y1 = int(c["top"] + b["y0"]) + 1, int(c["top"] + b["y1"]) - 1
    return slice(y0, y1), slice(x0, x1)


def test_exported_replay_shows_the_robot_and_it_moves(chromium, runs, tmp_path):
    html = export_html(runs[:1], tmp_path / "replay.html")
    text = html.read_text()
    assert "http://" not in text and "https://" not in text  # nothing fetched from a network
    assert html.stat().st_size < 5e6
    url0, url1 = f"file://{html}#t=0", f"file://{html}#t=3"
    s0, s1 = state(chromium, url0), state(chromium, url1)
    assert s0["frame"] == 0 and s1["frame"] == 30
    img0, img1 = screenshot(chromium, url0, tmp_path / "t0.png"), screenshot(chromium, url1, tmp_path / "t1.png")
    assert img0.shape[:2] == (WINDOW[1], WINDOW[0])
    ys, xs = robot_region(s0)
    region = img0[ys, xs]
    not_background = np.any(np.abs(region - 255) > 30, axis=2)  # the 3-D canvas is white
    assert not_background.mean() > 0.2, not_background.mean()
    # a later position of the timeline: the robot is drawn elsewhere
    assert s0["robot_bbox"] != s1["robot_bbox"]
    yu = slice(min(ys.start, robot_region(s1)[0].start), max(ys.stop, robot_region(s1)[0].stop))
    xu = slice(min(xs.start, robot_region(s1)[1].start), max(xs.stop, robot_region(s1)[1].stop))
    moved = np.any(np.abs(img0[yu, xu] - img1[yu, xu]) > 30, axis=2)
    assert moved.mean() > 0.01, moved.mean()


def test_several_runs_are_overlaid_and_switchable(chromium, runs, tmp_path):
    html = export_html(runs, tmp_path / "both.html")
    dom = browse(chromium, f"file://{html}#t=1", "--dump-dom").stdout
    assert dom.count('type="checkbox"') == 2  # one visibility toggle per run, created by the script
    assert "/s_plane" in dom and "/rcm_plane" in dom
    assert dom.count("<option") >= 2 + 5  # two runs in the selector (plus the speed options)


def test_gif_and_mp4_have_the_expected_frames_and_size(runs, tmp_path):
    import imageio.v3 as iio

    n_gif = write_animation(runs[0], tmp_path / "run.gif", fps=10, stride=3)
    assert n_gif == 11  # 31 steps, every third
    gif = iio.imread(tmp_path / "run.gif", index=None)
    assert gif.shape[0] == 11 and gif.shape[1:3] == (400, 800)
    n_mp4 = write_animation(runs[0], tmp_path / "run.mp4", fps=10, stride=3)
    assert n_mp4 == 11
    frames = list(iio.imiter(tmp_path / "run.mp4", plugin="FFMPEG"))
    assert len(frames) == 11 and frames[0].shape[:2] == (400, 800)


def test_live_viewer_serves_on_localhost_and_a_browser_connects(chromium, runs):
    server = ReplayServer(runs, port=0).start()
    try:
        assert server.url.startswith("http://127.0.0.1:")
        st = state(chromium, server.url + "#t=2")
        assert st["frame"] == 20
        assert "/" in server.requests
    finally:
        server.stop()


def test_export_cli(runs, tmp_path):
    res = CliRunner().invoke(app, ["export", str(runs[0]), "--html", str(tmp_path / "r.html"), "--gif", str(tmp_path / "r.gif"), "--stride", "10"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r.html").exists() and (tmp_path / "r.gif").exists()
    bad = CliRunner().invoke(app, ["export", str(tmp_path), "--html", str(tmp_path / "x.html")])
    assert bad.exit_code == 2 and "not a run folder" in bad.output


def test_flexible_runs_draw_the_bent_section(chromium, tmp_path):
    from rcmbench.config import load_scene, resolve_scene_path
    from rcmbench.viewer.replay import run_payload

    flex = load_scene(resolve_scene_path("paper_flexible", None)).model_dump()
    r = rcmbench.run({"name": "flex", "scene": flex, "T": 2.0, "trajectory": {"kind": "static", "position": [-150.0, 625.0, 5.0]},
                      "features": {"set": "2dof"}, "rcm": RCM_VARIANTS["RCM 2"], "controller": {"name": "qp1"}})
    run_dir = r.write(tmp_path / "flex")
    payload = run_payload(run_dir)
    assert payload["bend"] is not None and payload["bend_n"] == 9
    html = export_html([run_dir], tmp_path / "flex.html")
    st = state(chromium, f"file://{html}#t=2")
    assert st["frame"] == 20
    assert write_animation(run_dir, tmp_path / "flex.gif", stride=5) == 5
