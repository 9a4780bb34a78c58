"""The playground's method switch without a GUI: rapid requests queue (the last one wins), a failing
request leaves the running pair, the state always names the pair that runs."""

import threading

import pytest

from rcmbench.config import validate_scenario
from rcmbench.sim.live import LiveRun
from rcmbench.variants import RCM_VARIANTS
from rcmbench.viewer.switcher import Pair, PairSwitcher, variant_of
from tests.conftest import scenario_dict
from tests.viewer.waiting import until

RCM2 = "RCM 2"
WAIT = 10.0  # [s]: every wait here is a thread handing over, never a compile


class Gate:
    """Stands for :meth:`LiveRun.prepare`: checks the change as it does (compiling nothing) once the
    test opens the gate; ``fail`` maps a controller name to an exception its preparation raises."""

    def __init__(self, live: LiveRun):
        self.live, self.open, self.fail = live, threading.Event(), {}
        self.started: list[str] = []

    def __call__(self, changes, replace=()):
        self.started.append(changes["controller"]["name"])
        assert self.open.wait(WAIT), "the test never opened the gate"
        if changes["controller"]["name"] in self.fail:
            raise self.fail[changes["controller"]["name"]]
        return self.live._changed(changes, replace)


def _changes_of(pair: Pair) -> dict:
    return {"rcm": dict(RCM_VARIANTS[pair.rcm]), "controller": {"name": pair.controller}}


@pytest.fixture
def switch():
    """A live run of RCM 2 with QP 1 (never stepped: nothing compiles), its gated switcher, and the
    states it published, each with the pair the run had when it was published."""
    live = LiveRun(validate_scenario(scenario_dict(rcm=RCM_VARIANTS[RCM2])))
    gate = Gate(live)
    live.prepare = gate
    seen = []
    sw = PairSwitcher(live, threading.RLock(), _changes_of, lambda st: seen.append((st, Pair.of(live.scenario))))
    yield sw, gate, seen
    gate.open.set()
    sw.close()



def _until(check, timeout=WAIT):
    return until(check, timeout, poll=0.01)


def _switches(live):
    return [e.detail for e in live.events if e.kind == "switch"]


def test_requests_made_while_a_pair_is_prepared_are_queued_and_the_last_one_wins(switch):
    sw, gate, seen = switch
    assert sw.running() == Pair(RCM2, "qp1", "4dof")
    sw.request(rcm="RCM 3")
    assert _until(lambda: sw.state.preparing == Pair("RCM 3", "qp1", "4dof"))
    assert sw.request(controller="qp3").queued == Pair("RCM 3", "qp3", "4dof")  # made on the pair being prepared
    assert sw.request(rcm="RCM 1 (rcm-plane)").queued == Pair("RCM 1 (rcm-plane)", "qp3", "4dof")
    st = sw.request(controller="qp2")
    assert (st.last, st.queued, st.running) == ("queued", Pair("RCM 1 (rcm-plane)", "qp2", "4dof"), Pair(RCM2, "qp1", "4dof"))
    assert sw.live.scenario.rcm.model == "rcm2" and not sw.idle  # nothing runs before it is ready
    gate.open.set()
    assert sw.wait_idle(WAIT)
    assert sw.running() == Pair("RCM 1 (rcm-plane)", "qp2", "4dof") == sw.state.running
    assert (sw.live.scenario.rcm.plane, sw.live.scenario.controller.name) == ("rcm", "qp2")
    assert _switches(sw.live) == ["RCM 3 / qp1 / 4dof", "RCM 1 (rcm-plane) / qp2 / 4dof"]  # the replaced ones never ran
    assert gate.started == ["qp1", "qp2"]
    assert all(st.running == run for st, run in seen)  # every state published named the pair running then
    assert [st.last for st, _ in seen if st.last in ("running", "failed")] == ["running", "running"]


def test_a_failing_request_leaves_the_running_pair_and_the_queued_one_runs_after_it(switch):
    sw, gate, seen = switch
    sw.live.change("switch", _changes_of(Pair(RCM2, "pi1", "4dof")), replace=("rcm",))
    sw.request(rcm="RCM 4 (VFI, 1 mm)")  # the VFI refuses PI 1 (inequality rows)
    assert _until(lambda: sw.state.preparing is not None)
    sw.request(controller="qp3")
    gate.open.set()
    assert sw.wait_idle(WAIT)
    failed = [st for st, _ in seen if st.last == "failed"]
    assert len(failed) == 1 and failed[0].error and failed[0].running == Pair(RCM2, "pi1", "4dof")
    assert "not applied: RCM 4 (VFI, 1 mm) / pi1 / 4dof" in failed[0].message and "equalities only" in failed[0].message
    assert sw.running() == Pair("RCM 4 (VFI, 1 mm)", "qp3", "4dof")
    assert _switches(sw.live)[-1] == "RCM 4 (VFI, 1 mm) / qp3 / 4dof"


def test_a_preparation_that_raises_is_reported_and_the_switch_goes_on(switch):
    sw, gate, seen = switch
    gate.fail["qp3"] = RuntimeError("the compiler ran out of memory")
    gate.open.set()
    sw.request(controller="qp3")
    assert sw.wait_idle(WAIT)
    st = sw.state
    assert (st.last, st.error, st.running) == ("failed", True, Pair(RCM2, "qp1", "4dof"))
    assert "RuntimeError: the compiler ran out of memory" in st.message
    sw.request(controller="qp2")
    assert sw.wait_idle(WAIT) and sw.running() == Pair(RCM2, "qp2", "4dof")


def test_asking_for_what_runs_or_is_prepared_queues_nothing(switch):
    sw, gate, seen = switch
    st = sw.request(controller="qp1")
    assert (st.last, st.preparing, st.queued) == ("unchanged", None, None)
    sw.request(controller="qp2")
    assert _until(lambda: sw.state.preparing is not None)
    assert sw.request(controller="qp3").queued == Pair(RCM2, "qp3", "4dof")
    st = sw.request(controller="qp2")  # back to the pair being prepared: the queued one is dropped
    assert (st.last, st.queued) == ("requested", None)
    assert sw.request(controller="qp1").queued == Pair(RCM2, "qp1", "4dof")  # back to the running one, after it
    gate.open.set()
    assert sw.wait_idle(WAIT)
    assert _switches(sw.live) == ["RCM 2 / qp2 / 4dof", "RCM 2 / qp1 / 4dof"]


def test_a_vfi_with_other_options_is_named_by_its_variant():
    assert variant_of({"model": "vfi", "r_max": 2.5, "eta": 0.5}) == "RCM 4 (VFI, 1 mm)"
    assert variant_of(dict(RCM_VARIANTS["RCM 3 (0)"])) == "RCM 3 (0)"
    assert variant_of({"model": "rcm2", "n_rcm": 3, "closed_loop": False}) == "rcm2"  # no variant: the model
