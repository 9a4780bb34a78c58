"""Values a page sends that no control offers (NaN, an unknown option), sent as a page sends them
(viser's WebSocket protocol, :mod:`tests.viewer.page`): refused in the page with a message naming the
control, the control put back, and the simulation or the replay goes on. An exception in either
thread ends the run (the playback) with its reason, and Reset (Play) goes on."""

import math

import numpy as np
import pytest

from rcmbench.cli import _play_scenario
from rcmbench.viewer import page_values
from rcmbench.viewer.playground import Playground
from rcmbench.viewer.replay import Replay
from rcmbench.viewer.server import start_server, stop_server
from tests.viewer.browsing import shown
from tests.viewer.page import Page
from tests.viewer.waiting import until

NAN = float("nan")



def _until(check, timeout=10.0):
    return until(check, timeout, poll=0.02)


@pytest.fixture
def playground(tmp_path):
    server = start_server(0)
    pg = Playground(server, _play_scenario(None, None), out=tmp_path / "rec")
    page = Page(server)
    yield pg, page
    page.close()
    pg.stop()
    stop_server(server)


@pytest.fixture
def replay(runs):
    server = start_server(0)
    r = Replay(server, runs)
    page = Page(server)
    yield r, page
    page.close()
    r.close()
    stop_server(server)


def _goes_on(pg, seconds=0.3):
    """The simulation thread is alive and advances the run."""
    t0 = pg.live.t
    return pg.thread.is_alive() and _until(lambda: pg.live.t > t0 + seconds) and not pg.live.ended


def test_the_checks_name_the_control_and_what_it_allows():
    assert page_values.number("w [s]", "5", 5.0, 60.0) == 5.0
    for bad in (NAN, math.inf, "x", None, 61.0):
        with pytest.raises(ValueError, match=r"w \[s\]: .*allowed: a finite number from 5 to 60"):
            page_values.number("w [s]", bad, 5.0, 60.0)
    with pytest.raises(ValueError, match="speed: unknown value 'nanx'; allowed: 1x, 2x"):
        page_values.speed("speed", "nanx", ("1x", "2x"))
    assert page_values.speed("speed", "2x", ("1x", "2x")) == 2.0
    with pytest.raises(ValueError, match="three finite coordinates"):
        page_values.point("gizmo", (0.0, NAN, 0.0))
    for bad in ("../x", "/etc", ".hidden", "", "a/b", "x" * 101):
        with pytest.raises(ValueError, match="save as: .* refused; allowed: 1-100 letters"):
            page_values.folder_name("save as", bad)


def test_play_refuses_a_nan_plot_window_and_goes_on(playground):
    pg, page = playground
    page.set(pg.window, NAN)
    assert _until(lambda: "plot window [s]: nan refused; allowed: a finite number from 5 to 60" in pg.message)
    assert _until(lambda: pg.window.value == 20.0)  # put back
    assert _until(lambda: "plot window" in shown(pg.status.content))  # shown in the page
    assert _goes_on(pg)
    t = pg.plots[2].data[0]
    assert t.size > 1 and np.isfinite(t).all()  # the plots are drawn over the window accepted
    page.set(pg.window, 10.0)
    assert _until(lambda: pg._window_s == 10.0)


def test_play_refuses_an_unknown_speed_and_goes_on(playground):
    pg, page = playground
    page.set(pg.speed, "nanx")
    assert _until(lambda: "speed: unknown value 'nanx'; allowed: 0.1x, 0.25x" in pg.message)
    assert _until(lambda: pg.speed.value == "1x") and pg._speed_x == 1.0
    assert _goes_on(pg)
    page.set(pg.speed, "10x")
    assert _until(lambda: pg._speed_x == 10.0)


def test_play_refuses_other_values_no_control_offers(playground):
    pg, page = playground
    page.set(pg.K_s, NAN)
    assert _until(lambda: "K_s [1/s]: nan refused" in pg.message)
    assert _until(lambda: pg.K_s.value == float(np.mean(pg.live.scenario.controller.gains.K_s)))
    page.set(pg.controller, "nope")
    assert _until(lambda: "controller: unknown value 'nope'" in pg.message) and _until(lambda: pg.controller.value == "qp1")
    page.set(pg.motion, "warp")
    assert _until(lambda: "motion: unknown value 'warp'" in pg.message) and _until(lambda: pg.motion.value == "line")
    hold = pg.live.path.hold.copy()
    page.move(pg.gizmo, (NAN, 0.5, 0.0))
    assert _until(lambda: "target gizmo" in pg.message and "three finite coordinates" in pg.message)
    assert _until(lambda: np.isfinite(pg.gizmo.position).all())  # put back on viser's loop, after the message
    assert np.array_equal(pg.live.path.hold, hold)
    assert _goes_on(pg) and [e.kind for e in pg.live.events] == ["start"]  # nothing was applied


@pytest.mark.parametrize("where", ["step", "redraw"])
def test_an_exception_in_the_simulation_thread_ends_the_run_and_reset_goes_on(playground, where):
    pg, page = playground
    if where == "step":
        pg.live.sim.advance = lambda *a, **k: (_ for _ in ()).throw(RuntimeError("boom in the step"))
    else:
        draw = pg._draw_plots
        pg._draw_plots = lambda: (_ for _ in ()).throw(RuntimeError("boom in the plots"))
    assert _until(lambda: pg.live.ended)
    term = pg.live.termination
    assert term.reason == "error" and f"RuntimeError: boom in the {'step' if where == 'step' else 'plots'}" in term.detail
    assert _until(lambda: "run ended: error" in shown(pg.status.content) and "boom" in shown(pg.status.content))
    assert pg.thread.is_alive()
    if where == "redraw":
        pg._draw_plots = draw
    page.set(pg.reset_button, True)  # a click in the page (Reset makes a new simulation: the step is whole again)
    assert _until(lambda: not pg.live.ended) and _goes_on(pg)
    assert _until(lambda: "run ended" not in shown(pg.status.content))


def test_view_refuses_a_nan_time_and_play_goes_on(replay):
    r, page = replay
    r.seek(1.0)
    page.set(r.time, NAN)
    assert _until(lambda: "t [s]: nan refused; allowed: a finite number from 0 to 3" in shown(r.status.content))
    assert _until(lambda: r.time.value == pytest.approx(1.0)) and r.t == pytest.approx(1.0)
    page.set(r.play_button, True)
    assert _until(lambda: r.playing and r.t > 1.3) and r._thread.is_alive()
    page.set(r.time, 2.5)  # a finite time is taken
    assert _until(lambda: r.t >= 2.5)


def test_view_refuses_an_unknown_speed_and_play_goes_on(replay):
    r, page = replay
    page.set(r.speed, "nanx")
    assert _until(lambda: "speed: unknown value 'nanx'; allowed: 0.25x" in shown(r.status.content))
    assert _until(lambda: r.speed.value == "1x") and r._speed_x == 1.0
    page.set(r.play_button, True)
    assert _until(lambda: r.playing and r.t > 0.3) and r._thread.is_alive()


def test_view_refuses_an_unknown_run_and_its_plots_go_on(replay):
    r, page = replay
    page.set(r.selected, "no/such_run")
    assert _until(lambda: "camera and plots of: unknown value 'no/such_run'" in shown(r.status.content))
    assert _until(lambda: r.selected.value == r.runs[0].name) and r._selected == 0
    page.set(r.selected, r.runs[1].name)
    assert _until(lambda: r._selected == 1)
    page.set(r.play_button, True)
    assert _until(lambda: r.t > 0.3 and len(r.plots[2].data[0]) > 1) and r._thread.is_alive()


def test_an_exception_in_the_replay_thread_stops_the_playback_with_its_reason(replay):
    r, page = replay
    seek = r.seek
    r.seek = lambda *a, **k: (_ for _ in ()).throw(RuntimeError("boom in seek"))
    r.toggle()
    assert _until(lambda: "playback stopped: RuntimeError: boom in seek" in shown(r.status.content))
    assert not r.playing and r.play_button.label == "Play" and r._thread.is_alive()
    r.seek = seek
    page.set(r.play_button, True)
    assert _until(lambda: r.playing and r.t > 0.3)
