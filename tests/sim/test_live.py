"""The playground's engine: a live run is the simulation's own loop, and changes carry its state."""

import numpy as np
import pytest

from rcmbench.config import ConfigError, validate_scenario
from rcmbench.motions import motion_scenario
from rcmbench.results import read_run
from rcmbench.sim.live import LiveRun
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import RCM_VARIANTS


def scenario(motion="static_2dof", rcm="RCM 2", controller="qp1"):
    return validate_scenario(motion_scenario(motion, RCM_VARIANTS[rcm], controller, name="live"))


def test_a_live_run_steps_as_the_simulation_loop_does():
    sc = scenario()
    buf, term, _ = Simulation(sc).run()
    live = LiveRun(sc)
    assert live.step(30) == 30
    ref = buf.frame().iloc[:30].drop(columns=["solve_us"])  # wall time, not physics
    got = live.trace().drop(columns=["solve_us"])
    assert list(got.columns) == list(ref.columns)
    np.testing.assert_allclose(got.to_numpy(dtype=float), ref.to_numpy(dtype=float), rtol=0, atol=1e-9)


def test_a_switch_carries_the_joint_state_and_is_an_event():
    live = LiveRun(scenario())
    live.step(10)
    q = live.u[:6].copy()
    live.change("switch", {"rcm": RCM_VARIANTS["RCM 3"], "controller": {"name": "qp3"}}, replace=("rcm",))
    assert live.scenario.rcm.model == "rcm3" and live.scenario.controller.name == "qp3"
    np.testing.assert_array_equal(live.u[:6], q)
    assert live.u.size == 7 and 0.0 < live.u[6] < 1.0  # RCM 3's lambda from the current pose
    assert live.events[-1].kind == "switch" and live.events[-1].t == pytest.approx(1.0)
    live.step(5)
    assert live.k == 15 and not live.ended


def test_a_refused_change_raises_and_leaves_the_run_as_it_was():
    live = LiveRun(scenario())
    live.step(3)
    before = (live.scenario, live.u.copy(), len(live.events))
    with pytest.raises(ConfigError, match="inequality"):
        live.change("switch", {"rcm": RCM_VARIANTS["RCM 4 (VFI, 1 mm)"], "controller": {"name": "pi1"}}, replace=("rcm",))
    assert live.scenario is before[0] and np.array_equal(live.u, before[1]) and len(live.events) == before[2]
    live.start_recording()
    with pytest.raises(ConfigError, match="while recording"):
        live.change("switch", {"features": {"set": "4dof", "desired": None}})


def test_preparing_a_change_checks_it_on_a_throwaway_simulation_and_leaves_the_run_as_it_was():
    live = LiveRun(scenario())
    live.step(3)
    before = (live.scenario, live.u.copy(), len(live.events), live.k, live.sim)
    new = live.prepare({"rcm": RCM_VARIANTS["RCM 3"], "controller": {"name": "qp3"}}, replace=("rcm",))
    assert (new.rcm.model, new.controller.name) == ("rcm3", "qp3")
    assert live.scenario is before[0] and np.array_equal(live.u, before[1]) and len(live.events) == before[2]
    assert live.k == before[3] and live.sim is before[4]
    with pytest.raises(ConfigError, match="inequality"):
        live.prepare({"rcm": RCM_VARIANTS["RCM 4 (VFI, 1 mm)"], "controller": {"name": "pi1"}}, replace=("rcm",))
    live.start_recording()
    with pytest.raises(ConfigError, match="while recording"):
        live.prepare({"features": {"set": "4dof", "desired": None}})


def test_a_run_that_ends_waits_for_a_reset():
    live = LiveRun(scenario())
    live.step(2)
    far = (np.asarray(live.sim.p_tro) * 1e3 + [0.0, 0.0, 400.0]).tolist()  # above {b}: the shaft is out of it
    live.change("trocar", {"scene": {"trocar": {"position": far, "lambda0": None}}})
    live.step(5)
    assert live.ended and live.termination.reason == "rcm_lost" and live.events[-1].kind == "ended"
    assert live.step(5) == 0
    live.reset()  # the starting scene and perturbations again, with the method in use
    assert not live.ended and live.k == 0 and live.step(2) == 2
    assert live.scenario.scene == live.initial.scene


def test_a_recording_is_an_ordinary_run_folder_with_its_events(tmp_path):
    live = LiveRun(scenario("line"))
    live.step(5)
    live.start_recording()
    live.step(20)
    live.drag_target([-60.0, 540.0, 5.0])
    live.change("perturbation", {"perturbation": {"image_noise_px": 0.5}})
    live.step(20)
    folder = live.write(tmp_path / "session")
    run = read_run(folder)
    assert len(run.trace) == 40 and run.trace["t"].iloc[0] == pytest.approx(0.5)
    kinds = [e["kind"] for e in run.info["events"]]
    assert kinds == ["record", "target", "perturbation"]
    assert run.info["termination"]["reason"] == "stopped" and run.info["metrics"]["completed"] is False
