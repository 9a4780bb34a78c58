"""The replay and its offline export, in a real browser (Debian's headless Chromium through selenium;
`make test` installs it with .ci/install-browser); the animations are in test_animate.py."""

import time

import numpy as np
import pytest

import rcmbench
from rcmbench.variants import RCM_VARIANTS
from rcmbench.viewer.animate import write_animation
from rcmbench.viewer.offscreen import OffscreenScene
from rcmbench.viewer.browser import Chromium
from rcmbench.viewer.replay import Replay, export_html
from rcmbench.viewer.scene import bend_segments
from rcmbench.viewer.server import first_client, guard_of, start_server, stop_server, url_of
from tests.viewer.browsing import drawn, screenshot_when_drawn, wait_for


def test_live_replay_draws_the_arm_and_the_timeline_moves_it(have_browser, runs):
    server = start_server(0)
    try:
        replay = Replay(server, runs[:1])
        with Chromium((1280, 800)) as b:
            b.driver.get(url_of(server))
            client = first_client(server)
            replay.seek(0.0)
            img0 = client.get_render(300, 400, timeout=30)
            replay.seek(3.0)
            img1 = client.get_render(300, 400, timeout=30)
            assert replay.time.value == pytest.approx(3.0)
            body = wait_for(b.driver, "return document.body.innerText.includes('Timeline') && document.body.innerText")
            assert "t [s]" in body and "camera image [px]" in body and "d_pivot" in body
        assert drawn(img0) > 0.01  # meshes, shaft, target in view
        assert np.abs(img0.astype(int) - img1.astype(int)).max(axis=2).__gt__(40).mean() > 0.001  # the arm moved
    finally:
        stop_server(server)


def test_play_runs_the_timeline_and_close_stops_its_thread(runs):
    server = start_server(0)
    try:
        replay = Replay(server, runs[:1])
        replay.toggle()
        end = time.monotonic() + 10.0
        while replay.t < 0.3 and time.monotonic() < end:
            time.sleep(0.05)
        assert replay.playing and replay.t >= 0.3  # the thread advanced the timeline in real time
        replay.close()
        assert not replay._thread.is_alive()
        t = replay.t
        time.sleep(0.2)
        assert replay.t == t  # nothing moves it any more
    finally:
        stop_server(server)


def test_several_runs_are_overlaid_with_a_legend_and_toggles(have_browser, runs):
    server = start_server(0)
    try:
        replay = Replay(server, runs)
        assert len(replay.scenes) == 2 and len(replay.visible) == 2
        with Chromium((1280, 800)) as b:
            b.driver.get(url_of(server))
            body = wait_for(b.driver, "return document.body.innerText.includes('rcm_plane') && document.body.innerText")
            assert "s_plane" in body and "show" in body
        replay.visible[1].value = False
        replay._set_visible(1, False)
        assert not replay.scenes[1].shaft.visible and replay.scenes[0].shaft.visible
    finally:
        stop_server(server)


def test_the_page_fits_from_1024_px_wide(have_browser, runs):
    server = start_server(0)
    try:
        Replay(server, runs[:1])
        with Chromium((1024, 700)) as b:
            b.driver.get(url_of(server))
            wait_for(b.driver, "return document.body.innerText.includes('Timeline')")
            width = b.driver.execute_script("return document.documentElement.scrollWidth")
            canvas = b.driver.execute_script(
                "const c = document.querySelector('canvas').getBoundingClientRect(); return [c.left, c.right, c.width];")
        assert width <= 1024 and canvas[1] <= 1024 and canvas[2] > 300
    finally:
        stop_server(server)


def test_exported_replay_plays_offline_from_the_file_system(have_browser, runs, tmp_path):
    html = export_html(runs, tmp_path / "replay.html")
    assert html.stat().st_size < 8e6
    with Chromium((1000, 700)) as b:
        b.driver.get(f"file://{html}")
        wait_for(b.driver, "return document.querySelector('canvas') !== null")
        img = screenshot_when_drawn(b.driver, 0.02)  # the meshes arrive from the page's own data, in a while
        fetched = b.driver.execute_script(
            "return performance.getEntriesByType('resource').map(e => e.name)"
            ".filter(n => !n.startsWith('data:') && !n.startsWith('blob:') && !n.startsWith('file:'))")
    assert fetched == []  # nothing from a network
    assert drawn(img) > 0.02


def test_flexible_runs_draw_the_bent_section(tmp_path):
    from rcmbench.config import load_scene, resolve_scene_path
    from rcmbench.viewer.replay import RecordedRun

    flex = load_scene(resolve_scene_path("paper_flexible", None)).model_dump()
    r = rcmbench.run({"name": "flex", "scene": flex, "T": 2.0, "trajectory": {"kind": "static", "position": [-150.0, 625.0, 5.0]},
                      "features": {"set": "2dof"}, "rcm": RCM_VARIANTS["RCM 2"], "controller": {"name": "qp1"}})
    run_dir = r.write(tmp_path / "flex")
    run = RecordedRun.load(run_dir)
    assert run.bend is not None and run.bend.shape[1] == 9
    server = start_server(0)
    try:
        replay = Replay(server, [run_dir])
        assert replay.scenes[0].bend is not None
        replay.seek(2.0)
        assert replay.scenes[0].bend.points.shape == (8, 2, 3)
    finally:
        stop_server(server)
    assert write_animation(run_dir, tmp_path / "flex.gif", stride=5) == 5
    with OffscreenScene(run.robot, run.info["camera"], size=(64, 64)) as scene:
        k = len(run.t) - 1
        scene.show(run.view(k), run.bend[k])
        drawn = scene.bend.GetMapper().GetInput().GetPoints()
        np.testing.assert_allclose([drawn.GetPoint(i) for i in range(drawn.GetNumberOfPoints())],
                                   bend_segments(run.bend[k]).reshape(-1, 3), atol=1e-12)  # the export draws the bend too


def test_the_replay_opens_at_the_time_asked_for(runs):
    import pinocchio as pin

    server = start_server(0)
    try:
        replay = Replay(server, runs[:1], at=2.0)
        assert replay.t == pytest.approx(2.0) and replay.time.value == pytest.approx(2.0)
        row = replay.runs[0].trace.iloc[replay.k[0]]
        assert row["t"] == pytest.approx(2.0)
        pe = np.array([row["pe_x"], row["pe_y"], row["pe_z"]]) * 1e-3
        pb = np.array([row["pb_x"], row["pb_y"], row["pb_z"]]) * 1e-3
        np.testing.assert_allclose(replay.scenes[0].shaft.position, 0.5 * (pb + pe), atol=1e-9)  # the scene shows t = 2 s
        R = pin.Quaternion(*replay.scenes[0].shaft.wxyz).toRotationMatrix()
        np.testing.assert_allclose(R[:, 2], (pe - pb) / np.linalg.norm(pe - pb), atol=1e-6)
    finally:
        stop_server(server)


PAYLOADS = {  # a run.json field -> a payload that, run as markup, marks the page (its title, an element)
    "case": "<script>document.title='pwned-case'</script>",
    "run": "<iframe srcdoc=\"<script>parent.document.title='pwned-run'</script>\"></iframe>",
    "rcm.label": "<img src=x onerror=\"document.title='pwned-rcm'\">",
    "controller.name": "[click me](javascript:document.title='pwned-controller')",
    "termination.reason": "<svg onload=\"document.title='pwned-reason'\"></svg>",
    "termination.detail": "![x](javascript:document.title='pwned-detail') <b id=\"injected\">bold</b> **strong**",
    "events.kind": "<a id=\"injected-link\" href=\"javascript:document.title='pwned-kind'\">k</a>",
    "events.detail": "<iframe srcdoc=\"<img src=x onerror=parent.document.title='pwned-event'>\"></iframe> [x](javascript:1)",
}
INJECTED = ("iframe, img[src='x'], svg[onload], #injected, #injected-link, a[href^='javascript'], "
            "[onerror], [onload]")


def test_no_string_of_a_run_json_runs_in_the_viewer(have_browser, runs, tmp_path):
    """The issue's case: an <iframe srcdoc="<script>..."> in a shared run.json ran in the viewer's
    origin. Every field the viewer shows carries a payload; none runs, each is shown as text."""
    import json
    import shutil

    folder = tmp_path / "shared"
    shutil.copytree(runs[0], folder)
    info = json.loads((folder / "run.json").read_text())
    info["case"], info["run"] = PAYLOADS["case"], PAYLOADS["run"]
    info["rcm"]["label"], info["controller"]["name"] = PAYLOADS["rcm.label"], PAYLOADS["controller.name"]
    info["termination"].update(reason=PAYLOADS["termination.reason"], detail=PAYLOADS["termination.detail"])
    info["events"] = [{"t": 0.5, "kind": PAYLOADS["events.kind"], "detail": PAYLOADS["events.detail"]}]
    (folder / "run.json").write_text(json.dumps(info))
    server = start_server(0)
    try:
        replay = Replay(server, [folder, runs[1]])
        with Chromium((1280, 1400)) as b:
            b.driver.get(url_of(server))
            title = b.driver.execute_script("return document.title")
            body = wait_for(b.driver, "const t = document.body.innerText; return t.includes('events') && t.includes('Timeline') && t;")
            replay.selected.value = replay.runs[1].name  # and back: the panel is rewritten from run.json
            replay.selected.value = replay.runs[0].name
            time.sleep(1.0)  # anything injected has had its time to load and run
            found = b.driver.execute_script(f"return [...document.querySelectorAll({INJECTED!r})].map(e => e.outerHTML)"
                                            ".concat([...document.querySelectorAll('strong')]"
                                            ".filter(e => e.innerText.trim() == 'strong').map(e => e.outerHTML))")
            assert b.driver.execute_script("return document.title") == title and "pwned" not in title
            body = b.driver.execute_script("return document.body.innerText")
    finally:
        stop_server(server)
    assert found == []
    flat = " ".join(body.split())
    for field, payload in PAYLOADS.items():
        assert payload in flat, f"{field} is not shown as written"


def test_a_nan_time_from_the_page_is_refused_in_the_page_and_play_goes_on(have_browser, runs):
    """The issue's case: t = NaN sent by a page, then Play, killed the timeline's thread. The page
    shows the refusal and the slider put back; Play clicked in the page plays."""
    from selenium.webdriver.common.by import By

    from tests.viewer.page import Page

    server = start_server(0)
    try:
        replay = Replay(server, runs[:1], at=1.0)
        with Chromium((1280, 900)) as b, Page(server) as page:
            d = b.driver
            d.get(url_of(server))
            wait_for(d, "return document.body.innerText.includes('Timeline')")
            page.set(replay.time, float("nan"))  # what a crafted page sends
            text = wait_for(d, "const t = document.body.innerText; return t.includes('not applied') && t;")
            assert "t [s]: nan refused; allowed: a finite number from 0 to 3" in text
            assert replay.time.value == pytest.approx(1.0) and replay.t == pytest.approx(1.0)
            play = [e for e in d.find_elements(By.CSS_SELECTOR, "button") if e.text.strip() == "Play"]
            play[0].click()
            end = time.monotonic() + 10.0
            while replay.t < 1.5 and time.monotonic() < end:
                time.sleep(0.05)
            assert replay.playing and replay.t >= 1.5 and replay._thread.is_alive()
    finally:
        stop_server(server)


def test_a_page_without_the_token_gets_no_websocket_and_the_token_page_gets_a_cookie(have_browser, runs):
    """The bare URL is refused (no page, no client); the URL with the token connects, and leaves a cookie
    with which the bare URL, and the page's WebSocket (viser's client drops the query), then work."""
    server = start_server(0)
    try:
        Replay(server, runs[:1])
        g = guard_of(server)
        bare = f"http://127.0.0.1:{g.port}/"
        with Chromium((1280, 800)) as b:
            d = b.driver
            d.get(bare)
            assert "forbidden: no valid token" in d.execute_script("return document.body.innerText")
            time.sleep(2.0)
            assert not server.get_clients()
            d.get(url_of(server))
            first_client(server)
            cookie = d.get_cookie(g.cookie)
            assert cookie["value"] == g.token and cookie["httpOnly"] and cookie["sameSite"] == "Strict"
            d.get(bare)
            wait_for(d, "return document.body.innerText.includes('Timeline')")
            assert "forbidden" not in d.execute_script("return document.body.innerText")
    finally:
        stop_server(server)
