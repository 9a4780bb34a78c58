"""`rcmbench play` in a real browser: the live scene, switching, perturbing, the banner, recording."""

import threading
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from rcmbench.cli import _play_scenario, app
from rcmbench.results import read_run
from rcmbench.viewer.browser import Chromium
from rcmbench.viewer.playground import MOTION_NAMES, Playground, motion_table
from rcmbench.viewer.server import first_client, start_server, stop_server, url_of
from rcmbench.viewer.switcher import Pair
from tests.viewer.browsing import drawn, shown, wait_for
from tests.viewer.waiting import until


@pytest.fixture
def playground(tmp_path):
    server = start_server(0)
    pg = Playground(server, _play_scenario(None, None), out=tmp_path / "rec")
    yield pg
    pg.stop()
    stop_server(server)



def _until(check, timeout=20.0):
    return until(check, timeout, poll=0.1)


def test_the_live_scene_runs_and_the_panel_has_every_control(have_browser, playground):
    pg = playground
    with Chromium((1280, 900)) as b:
        b.driver.get(url_of(pg.server))
        client = first_client(pg.server)
        body = wait_for(b.driver, "return document.body.innerText.includes('Perturb') && document.body.innerText")
        for text in ("Method", "RCM model", "controller", "feature set", "Gains and limits", "K_s [1/s]", "Target",
                     "motion", "trocar registration error x [mm]", "image noise [px]", "latency [steps]", "Record",
                     "camera image [px]", "plot window [s]"):
            assert text in body, text
        t0 = pg.live.t
        assert _until(lambda: pg.live.t > t0 + 0.5)  # real time: a simulated second per second
        img0 = client.get_render(300, 400, timeout=30)
        pg.speed.value = "10x"
        pg.play_motion("figure8")
        assert _until(lambda: pg.live.t > t0 + 8.0)
        img1 = client.get_render(300, 400, timeout=30)
        b.driver.save_screenshot(str(pg.out.parent / "playground.png"))
    x = pg.plots[2].data[0]  # d_pivot over the plot window
    assert x.size > 20 and x[-1] - x[0] <= pg.window.value + 1e-9
    assert drawn(img0) > 0.01
    assert (np.abs(img0.astype(int) - img1.astype(int)).max(axis=2) > 40).mean() > 0.001  # the arm followed


def test_switching_perturbing_and_refusals(playground):
    pg = playground
    pg.paused = True
    q = pg.live.u[:6].copy()
    pg.rcm.value = "RCM 3"  # the dropdown's callback asks for the pair; it runs once prepared
    assert pg.settle() and pg.live.scenario.rcm.model == "rcm3" and np.array_equal(pg.live.u[:6], q)
    pg.rcm.value = "RCM 4 (VFI, 1 mm)"
    assert pg.settle() and pg.live.scenario.rcm.model == "vfi"
    assert "pi1" in pg.refused.content and "refused" in pg.refused.content
    pg.r_max.value = 2.0  # the VFI's own option: still the VFI variant, its r_max in the banner
    assert pg.live.scenario.rcm.r_max == 2.0
    pg.controller.value = "pi1"  # refused: the running pair stays, the dropdown shows it again
    assert pg.settle() and pg.live.scenario.controller.name == "qp1" and pg.controller.value == "qp1"
    assert pg.rcm.value == "RCM 4 (VFI, 1 mm)" and pg.r_max.value == 2.0
    assert "not applied" in pg.message and "running:  RCM 4 (VFI, 1 mm) / qp1 / 4dof (r_max 2 mm" in shown(pg.status.content)
    pg.noise.value = -1.0  # refused by the scenario (image_noise_px >= 0): the slider goes back to what runs
    assert pg.settle() and pg.noise.value == pg.live.scenario.perturbation.image_noise_px == 0.0
    assert "not applied" in pg.message and "image_noise_px" in pg.message
    pg.noise.value = 1.5
    pg.latency.value = 3
    pg.registration[0].value = 2.0
    p = pg.live.scenario.perturbation
    assert (p.image_noise_px, p.latency_steps, p.trocar_offset_mm[0]) == (1.5, 3, 2.0)
    pg.K_s.value = 3.0
    assert np.allclose(pg.live.scenario.controller.gains.K_s, 3.0)
    pg.weights["W_u"].value = -2.0
    assert pg.live.scenario.controller.weights.W_u == pytest.approx(1e-2)
    kinds = [e.kind for e in pg.live.events]
    assert kinds.count("switch") == 2 and "perturbation" in kinds and "gains" in kinds


def test_a_run_that_ends_shows_a_banner_and_reset_goes_on(have_browser, playground):
    pg = playground
    with Chromium((1280, 900)) as b:
        b.driver.get(url_of(pg.server))
        first_client(pg.server)
        far = (np.asarray(pg.live.sim.p_tro) * 1e3 + [0.0, 0.0, 400.0]).tolist()
        pg.apply("trocar", {"scene": {"trocar": {"position": far, "lambda0": None}}})
        assert _until(lambda: pg.live.ended)
        assert _until(lambda: "run ended: rcm_lost" in pg.message)
        text = wait_for(b.driver, "return document.body.innerText.includes('rcm_lost') && document.body.innerText")
        assert "Reset" in text
        pg.noise.value = 0.5  # a later message: the banner still says the run has ended
        assert pg.settle() and "perturbation:" in shown(pg.status.content) and "run ended: rcm_lost" in shown(pg.status.content)
        pg.reset()
        assert not pg.live.ended and _until(lambda: pg.live.t > 0.3)
        assert pg.settle() and pg.noise.value == 0.0 and "run ended" not in shown(pg.status.content)


def test_a_recording_is_saved_as_a_run_folder_the_readers_accept(have_browser, playground, tmp_path):
    pg = playground
    pg.paused = True
    pg.toggle_record()
    for _ in range(12):
        pg.step_once()
    pg.drag_target(np.array([-60.0, 540.0, 5.0]))
    for _ in range(8):
        pg.step_once()
    pg.toggle_record()
    folder = pg.save()
    run = read_run(folder)
    assert len(run.trace) == 20 and [e["kind"] for e in run.info["events"]] == ["record", "target"]
    res = CliRunner().invoke(app, ["export", str(folder), "--html", str(tmp_path / "s.html")])
    assert res.exit_code == 0, res.output


def test_every_motion_is_a_valid_trajectory():
    for name in MOTION_NAMES:
        table, duration = motion_table(name, np.array([-50.0, 525.0, 5.0]))
        assert table["kind"] in {"static", "line", "helix", "figure8", "waypoints"} and duration > 0


def test_play_refuses_an_unknown_arm_before_starting():
    res = CliRunner().invoke(app, ["play", "--robot", "nope", "--no-browser"])
    assert res.exit_code == 2 and "unknown arm 'nope'" in res.output


def test_a_dragged_target_is_followed_back_to_the_desired_features(playground):
    pg = playground
    pg.paused = True
    for _ in range(30):
        pg.step_once()  # settled on the held target
    pg.drag_target(np.asarray(pg.live.path.position(pg.live.t)) * 1e3 + [30.0, 0.0, 0.0])
    pg.step_once()
    row = pg.live.last_row()
    after_drag = np.hypot(row["s1"] - row["sd1"], row["s2"] - row["sd2"])  # centroid from the desired one [px]
    for _ in range(40):
        pg.step_once()
    row = pg.live.last_row()
    later = np.hypot(row["s1"] - row["sd1"], row["s2"] - row["sd2"])
    assert after_drag > 10.0 and later < 0.3 * after_drag


def test_switching_the_controller_in_the_page_switches_the_server(have_browser, playground):
    from selenium.webdriver.common.by import By

    pg = playground
    with Chromium((1280, 1400)) as b:
        b.driver.get(url_of(pg.server))
        wait_for(b.driver, "return document.body.innerText.includes('controller')")
        boxes = [e for e in b.driver.find_elements(By.CSS_SELECTOR, "input") if e.get_attribute("value") == "qp1"]
        assert boxes, "no controller dropdown showing qp1"
        boxes[0].click()
        option = wait_for(b.driver, "return [...document.querySelectorAll('[role=option]')].find(o => o.innerText.trim() == 'qp3')")
        option.click()
        assert _until(lambda: pg.live.scenario.controller.name == "qp3")
    assert pg.live.events[-1].kind == "switch" and "qp3" in pg.live.events[-1].detail


def test_the_playground_page_fits_from_1024_px_wide(have_browser, playground):
    pg = playground
    with Chromium((1024, 700)) as b:
        b.driver.get(url_of(pg.server))
        body = wait_for(b.driver, "return document.body.innerText.includes('Perturb') && document.body.innerText")
        width = b.driver.execute_script("return document.documentElement.scrollWidth")
        canvas = b.driver.execute_script("const c = document.querySelector('canvas').getBoundingClientRect(); return [c.right, c.width];")
    for panel in ("Run", "Method", "Gains and limits", "Target", "Perturb"):
        assert panel in body, panel
    assert width <= 1024 and canvas[0] <= 1024 and canvas[1] > 300


def test_dragging_the_gizmo_in_the_page_moves_the_target_and_the_camera_follows(have_browser, playground):
    import pinocchio as pin
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    pg = playground
    pg.paused = True
    for _ in range(30):
        pg.step_once()
    with Chromium((1280, 900)) as b:
        b.driver.get(url_of(pg.server))
        cam = first_client(pg.server).camera
        wait_for(b.driver, "return document.body.innerText.includes('Perturb')")
        time.sleep(1.0)
        canvas = b.driver.find_element(By.CSS_SELECTOR, "canvas")
        W, H = b.driver.execute_script("const r = arguments[0].getBoundingClientRect(); return [r.width, r.height];", canvas)
        R, f = pin.Quaternion(*cam.wxyz).toRotationMatrix(), (H / 2) / np.tan(cam.fov / 2)

        def pixel(p):  # where the page draws p [m] (viser's camera: OpenCV axes)
            x = R.T @ (np.asarray(p) - cam.position)
            return np.array([f * x[0] / x[2] + W / 2, f * x[1] / x[2] + H / 2])

        p0 = np.asarray(pg.gizmo.position)
        grab, further = pixel(p0 + [0.04, 0.0, 0.0]), pixel(p0 + [0.06, 0.0, 0.0])  # on the gizmo's x arrow
        step = (further - grab) / np.linalg.norm(further - grab) * 6.0
        chain = ActionChains(b.driver).move_to_element_with_offset(canvas, grab[0] - W / 2, grab[1] - H / 2).click_and_hold()
        for _ in range(3):
            chain = chain.move_by_offset(step[0], step[1])
        chain.release().perform()
        assert _until(lambda: pg.live.path.hold[0] > p0[0] + 0.005)  # moved along x, by the page
    assert "target" in [e.kind for e in pg.live.events]
    pg.step_once()
    row = pg.live.last_row()
    moved = np.hypot(row["s1"] - row["sd1"], row["s2"] - row["sd2"])
    for _ in range(40):
        pg.step_once()
    row = pg.live.last_row()
    assert moved > 2.0 and np.hypot(row["s1"] - row["sd1"], row["s2"] - row["sd2"]) < 0.3 * moved


FIND = """const input = name => { const l = [...document.querySelectorAll('label')].find(l => l.innerText.trim() == name);
                                return l && document.getElementById(l.htmlFor); };"""
SHOWN = FIND + "return ['RCM model', 'controller', 'feature set'].map(n => input(n) && input(n).value);"


def _shown(driver, want: tuple[str, str, str], timeout: float = 30.0) -> None:
    """Wait until the page's method dropdowns show ``want``; else fail saying what they show."""
    try:
        wait_for(driver, SHOWN.replace("return [", "const v = [") + f" return v.join('|') == {'|'.join(want)!r};", timeout)
    except AssertionError:
        raise AssertionError(f"the page shows {driver.execute_script(SHOWN)}, not {list(want)}") from None


def _choose(driver, label: str, option: str, tries: int = 5) -> None:
    """Pick ``option`` in the page's dropdown ``label`` as a user does (click it, click the option),
    again when the panel was redrawn under the click (a switch redraws the dropdowns' options: the
    element clicked is then gone or hidden, as it would be under a user's pointer)."""
    from selenium.common.exceptions import ElementNotInteractableException, StaleElementReferenceException

    for attempt in range(tries):
        try:
            wait_for(driver, FIND + f"return input({label!r});").click()
            wait_for(driver, "return [...document.querySelectorAll('[role=option]')]"
                             f".find(o => o.innerText.trim() == {option!r})").click()
            return
        except (ElementNotInteractableException, StaleElementReferenceException):
            if attempt == tries - 1:
                raise
            time.sleep(0.2)


def test_rapid_switches_in_the_page_show_the_running_pair_queue_the_last_and_a_refusal_goes_back(have_browser, playground):
    """The issue's case: choices made while a pair is being prepared. Its preparation is held until
    the page has been checked (a pair is built in well under a second: the hold keeps it preparing)."""
    pg = playground
    gate, prepare = threading.Event(), pg.live.prepare

    def held(changes, replace=()):
        assert gate.wait(60.0), "the test never let the preparation go on"
        return prepare(changes, replace)

    pg.live.prepare = held
    pg.toggle_record()  # the feature set cannot change while recording: the refusal below
    with Chromium((1280, 1400)) as b:
        d = b.driver
        d.get(url_of(pg.server))
        _shown(d, ("RCM 2", "qp1", "4dof"))
        _choose(d, "RCM model", "RCM 3")
        assert _until(lambda: pg.switcher.state.preparing == Pair("RCM 3", "qp1", "4dof"))
        _choose(d, "controller", "qp3")  # made on the pair being prepared, queued
        _choose(d, "RCM model", "RCM 1 (rcm-plane)")  # replaces the queued one
        assert _until(lambda: pg.switcher.state.queued == Pair("RCM 1 (rcm-plane)", "qp3", "4dof"))
        _shown(d, ("RCM 2", "qp1", "4dof"))  # what runs, not what was chosen
        text = wait_for(d, "const t = document.body.innerText; return t.includes('queued: RCM 1 (rcm-plane)') && t;")
        assert "running: RCM 2 / qp1 / 4dof" in text and "preparing: RCM 3 / qp1 / 4dof; queued: RCM 1 (rcm-plane) / qp3 / 4dof" in text
        assert pg.live.scenario.rcm.model == "rcm2" and pg.live.scenario.controller.name == "qp1"
        gate.set()
        assert pg.settle(120.0)
        final = "RCM 1 (rcm-plane) / qp3 / 4dof"
        _shown(d, ("RCM 1 (rcm-plane)", "qp3", "4dof"))
        assert wait_for(d, f"return document.body.innerText.includes('running: {final}')")
        _choose(d, "feature set", "2dof")  # refused while recording: the page goes back to what runs
        text = wait_for(d, "const t = document.body.innerText; return t.includes('not applied') && t;")
        assert "cannot change the feature set while recording" in text and f"running: {final}" in text
        _shown(d, ("RCM 1 (rcm-plane)", "qp3", "4dof"))
    switches = [e.detail for e in pg.live.events if e.kind == "switch"]
    assert switches == ["RCM 3 / qp1 / 4dof", final]  # the queued pair replaced by a later choice never ran
    assert (pg.rcm.value, pg.controller.value, pg.features.value) == ("RCM 1 (rcm-plane)", "qp3", "4dof")
    pg.toggle_record()
    info = read_run(pg.save()).info
    assert (info["scenario"]["rcm"]["model"], info["scenario"]["rcm"]["plane"], info["scenario"]["controller"]["name"]) == \
        ("rcm1", "rcm", "qp3")
    assert [e["detail"] for e in info["events"] if e["kind"] == "switch"] == switches


def test_recordings_of_two_sessions_never_replace_each_other(playground, monkeypatch):
    """The issue's case: each session numbered from session001 and saved with force, so a second
    session replaced the first one's recording. Both sessions here save within the same second."""
    monkeypatch.setattr("rcmbench.viewer.playground.utc_stamp", lambda: "20261219-120000")
    pg = playground
    pg.paused = True
    pg.step_once()
    first = pg.save()
    assert first.name == "session-20261219-120000-001"
    before = (first / "run.json").read_bytes()
    server = start_server(0)
    later = Playground(server, _play_scenario(None, None), out=pg.out)  # another `rcmbench play --out` the same folder
    try:
        later.paused = True
        for _ in range(3):
            later.step_once()
        second, rows = later.save(), len(later.live.trace())
    finally:
        later.stop()
        stop_server(server)
    assert second.name == "session-20261219-120000-002"  # the name in use was skipped
    assert (first / "run.json").read_bytes() == before and len(read_run(second).trace) == rows
    assert pg.fresh_folder().name == "session-20261219-120000-003"  # reserved, empty, until a save fills it
    assert sorted(p.name for p in pg.out.iterdir()) == [f"session-20261219-120000-00{i}" for i in (1, 2, 3)]


def test_saving_over_a_folder_needs_the_replace_button_in_the_page(playground):
    from tests.viewer.page import Page

    pg = playground
    pg.paused = True
    pg.step_once()
    with Page(pg.server) as page:
        page.set(pg.record_name, "mine")
        page.set(pg.save_button, True)
        assert _until(lambda: (pg.out / "mine" / "run.json").is_file())
        before, rows = (pg.out / "mine" / "run.json").read_bytes(), len(read_run(pg.out / "mine").trace)
        for _ in range(3):
            pg.step_once()
        page.set(pg.save_button, True)
        assert _until(lambda: "not saved" in pg.message and "click 'Replace mine'" in pg.message)
        assert _until(lambda: pg.replace_button.visible and pg.replace_button.label == "Replace mine")
        assert (pg.out / "mine" / "run.json").read_bytes() == before  # not written over
        page.set(pg.replace_button, True)  # the explicit choice
        assert _until(lambda: (pg.out / "mine" / "run.json").read_bytes() != before)
        assert len(read_run(pg.out / "mine").trace) == rows + 3 and _until(lambda: not pg.replace_button.visible)
        page.set(pg.record_name, "../elsewhere")
        page.set(pg.save_button, True)
        assert _until(lambda: "save as: '../elsewhere' refused" in pg.message)
    assert sorted(p.name for p in pg.out.iterdir()) == ["mine"] and not (pg.out.parent / "elsewhere").exists()


def test_a_step_that_raises_ends_the_run_in_the_page_as_text_and_reset_in_the_page_goes_on(have_browser, playground):
    """An exception in the simulation thread (here a step raising, its message markup) ends the run:
    the banner shows the reason literally (nothing of it runs), and Reset clicked in the page goes on."""
    from selenium.webdriver.common.by import By

    pg = playground
    payload = "<img src=x onerror=\"document.title='pwned'\"> [x](javascript:alert(1))"
    with Chromium((1280, 900)) as b:
        d = b.driver
        d.get(url_of(pg.server))
        wait_for(d, "return document.body.innerText.includes('Perturb')")
        title = d.execute_script("return document.title")
        pg.live.sim.advance = lambda *a, **k: (_ for _ in ()).throw(RuntimeError(payload))
        text = wait_for(d, "const t = document.body.innerText; return t.includes('run ended: error') && t;")
        assert f"RuntimeError: {payload}" in " ".join(text.split()) and pg.thread.is_alive()
        time.sleep(0.5)
        assert d.execute_script("return document.title") == title
        assert d.execute_script("return document.querySelectorAll(\"img[src='x'], a[href^='javascript']\").length") == 0
        reset = [e for e in d.find_elements(By.CSS_SELECTOR, "button") if e.text.strip() == "Reset"]
        reset[0].click()
        assert _until(lambda: not pg.live.ended and pg.live.t > 0.3)
        wait_for(d, "return !document.body.innerText.includes('run ended')")


def test_the_playground_shows_every_text_literally(playground, monkeypatch):
    """The banner, the event list and the refusals hold no markup from a message, an event or a
    controller's name and reason (a plug-in's)."""
    pg = playground
    payload = "<script>document.title='x'</script> <iframe srcdoc=\"<b>\"></iframe> [a](javascript:1) **b**"
    pg.say(payload, error=True)
    pg.live.events.append(type(pg.live.events[0])(0.0, "target", payload))
    monkeypatch.setattr("rcmbench.viewer.playground.refusals", lambda model: {payload: payload})
    pg._show_refusals("rcm2")
    pg.step_once()
    assert pg.settle()
    for content in (pg.status.content, pg.event_list.content, pg.refused.content):
        assert payload in " ".join(shown(content).split())
        for raw in ("<script", "<iframe", "](", "**b"):
            assert raw not in content, (raw, content)
