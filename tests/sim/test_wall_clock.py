"""A run has a wall-clock limit (``termination.max_wall_s``): a plug-in law that sleeps ends its run
``wall_time_exceeded`` (trace kept, never completed), through the alarm inside a call on the main
thread, through the watchdog inside a call on any other thread (when the call next runs Python code),
through the between-steps check always; one that never returns ends within a bound (on a thread: one
that spins in Python, or swallows the first interruptions); the watchdog raises nothing once the run
has ended; the CLI exits 1 with the reason; a sweep records such a run and finishes the others."""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

import rcmbench
from rcmbench.registry import CONTROLLERS
from tests.conftest import scenario_dict
from tests.fake_dist import write_dist_info

ROOT = Path(__file__).resolve().parents[2]

PLUGIN = '''
import time

from rcmbench.control.base import Controller
from rcmbench.control.pseudoinverse import StackedPseudoinverse

pi1_law = StackedPseudoinverse.law
SECONDS = {"sound": 0.0}


def sleeping(seconds):
    def law(*args):
        time.sleep(seconds)
        return pi1_law(*args)
    return law


def forever_law(*args):
    time.sleep(1e6)


def spin_law(*args):
    while True:
        pass


def stubborn_spin_law(*args):
    """Spins, and swallows the first two interruptions; the third ends it."""
    for _ in range(2):
        try:
            while True:
                pass
        except BaseException:
            pass
    while True:
        pass


def busy_law(*args):
    """2 ms of work in Python a call."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < 0.002:
        pass
    return pi1_law(*args)


def deaf_law(*args):
    """What compiled code that never returns looks like to the clock: the alarm blocked, a call that
    does not come back to Python."""
    import signal

    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
    time.sleep(1e6)


def stubborn_law(*args):
    """Swallows the first two rings; the third ends it."""
    for _ in range(2):
        try:
            time.sleep(1e6)
        except BaseException:
            pass
    time.sleep(1e6)


def controller(name, law):
    cls = type(name, (Controller,), {"label": name, "law": staticmethod(law)})
    cls.__module__ = __name__
    return cls


Sound = controller("Sound", sleeping(0.0))
Slow = controller("Slow", sleeping(2.0))  # 2 s per call
Lagging = controller("Lagging", sleeping(0.3))  # 0.3 s per call
Forever = controller("Forever", forever_law)
Spin = controller("Spin", spin_law)
Stubborn = controller("Stubborn", stubborn_law)
StubbornSpin = controller("StubbornSpin", stubborn_spin_law)
Deaf = controller("Deaf", deaf_law)
Busy = controller("Busy", busy_law)
'''

NAMES = ("Sound", "Slow", "Lagging", "Forever", "Spin", "Stubborn", "StubbornSpin", "Deaf", "Busy")


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    d = tmp_path_factory.mktemp("wallplugin")
    (d / "sleepyparts.py").write_text(PLUGIN)
    sys.path.insert(0, str(d))
    for n in NAMES:
        CONTROLLERS[f"wall_{n.lower()}"] = f"sleepyparts:{n}"
    # the first run of the process (imports, the arm) here once, outside any timed run
    assert rcmbench.run(scenario(controller="wall_sound", max_wall_s=None)).termination.reason == "completed"
    yield d
    for n in NAMES:
        del CONTROLLERS[f"wall_{n.lower()}"]
    sys.path.remove(str(d))


def scenario(controller: str, max_wall_s, T: float = 1.0) -> dict:
    return scenario_dict(controller=controller, T=T, termination={"max_wall_s": max_wall_s})


def _ended_by_the_clock(r, steps: int) -> None:
    t = r.termination
    assert t.reason == "wall_time_exceeded" and "termination.max_wall_s = 1 s" in t.detail, t
    assert len(r.trace) == steps and r.trace["t"].iloc[-1] == pytest.approx(t.t)
    assert not r.metrics["completed"] and r.metrics["termination_reason"] == "wall_time_exceeded"


def test_the_limit_is_600_s_by_default_and_none_or_a_number_when_set():
    from rcmbench.config import ConfigError, validate_scenario

    assert validate_scenario(scenario_dict(T=1.0)).termination.max_wall_s == 600.0
    assert validate_scenario(scenario("qp1", "none")).termination.max_wall_s is None
    assert validate_scenario(scenario("qp1", None)).termination.max_wall_s is None
    assert validate_scenario(scenario("qp1", 86400)).termination.max_wall_s == 86400.0
    for bad in (0, -1.0, "1", "off", True, 1e9):
        with pytest.raises(ConfigError) as e:
            validate_scenario(scenario("qp1", bad))
        assert e.value.problems[0][0] == "termination.max_wall_s", e.value.problems


def test_a_law_sleeping_2_s_per_call_ends_at_the_limit_in_its_first_call(plugin):
    from rcmbench.config import validate_scenario
    from rcmbench.sim.simulator import Simulation

    sim = Simulation(validate_scenario(scenario("wall_slow", 1.0)))
    t0 = time.monotonic()
    sim.run()
    took = time.monotonic() - t0  # the loop alone: the limit's clock
    assert took < 1.9, took  # the 2 s sleep was cut short, not waited out
    r = rcmbench.run(scenario("wall_slow", 1.0))
    _ended_by_the_clock(r, 1)
    assert "a call was interrupted" in r.termination.detail and r.termination.t == 0.0


def _on_a_thread(fn):
    """fn() on a new thread: (its result, the seconds it took)."""
    out = {}
    th = threading.Thread(target=lambda: out.update(r=fn()))
    t0 = time.monotonic()
    th.start()
    th.join(60)
    assert not th.is_alive()
    return out["r"], time.monotonic() - t0


def test_off_the_main_thread_a_sleeping_call_ends_when_its_sleep_returns(plugin):
    """No alarm in a thread: the watchdog's exception fires when the law's 0.3 s sleep returns past
    the limit, inside that call (a blocking C call is not cut short there)."""
    r, took = _on_a_thread(lambda: rcmbench.run(scenario("wall_lagging", 1.0)))
    steps = len(r.trace)
    _ended_by_the_clock(r, steps)
    assert "a call was interrupted" in r.termination.detail and 3 <= steps <= 6, (steps, r.termination)
    assert took < 3.0


@pytest.mark.parametrize("name, bound", [("wall_spin", 1.9), ("wall_stubbornspin", 2.9)])
def test_off_the_main_thread_a_law_spinning_in_python_ends_at_the_limit(plugin, name, bound):
    """Spinning forever, or swallowing the first two interruptions (0.5 s apart): the watchdog ends the
    run at the limit (1 s) plus what was swallowed. Then the thread goes on undisturbed: a whole run
    and a sleep past the watchdog's next repeat raise nothing."""

    def runs():
        t0 = time.monotonic()
        r = rcmbench.run(scenario(name, 1.0))
        took = time.monotonic() - t0
        after = rcmbench.run(scenario("wall_sound", 1.0, T=0.2))
        time.sleep(1.2)
        return r, took, after

    (r, took, after), _ = _on_a_thread(runs)
    _ended_by_the_clock(r, 1)
    assert "a call was interrupted" in r.termination.detail and took < bound, (took, r.termination)
    assert after.termination.reason == "completed"


def test_limits_that_fall_as_runs_end_never_let_the_exception_out(plugin):
    """On a thread, 40 runs of a law busy 2 ms a call (6 calls, ~15-30 ms a run) under limits from 1 to
    500 ms, spaced geometrically, so that the watchdog's deadline falls before, during and right at the
    end of the runs, whatever the machine's load: each ends completed or wall_time_exceeded, none lets
    WallTimeExceeded out, and none reaches the code after them."""
    import numpy as np

    def runs():
        reasons = [rcmbench.run(scenario("wall_busy", float(limit), T=0.5)).termination.reason
                   for limit in np.geomspace(0.001, 0.5, 40)]
        time.sleep(0.7)  # past a repeat of any watchdog left behind
        return reasons

    reasons, _ = _on_a_thread(runs)
    assert set(reasons) <= {"completed", "wall_time_exceeded"} and len(reasons) == 40, reasons
    assert {"completed", "wall_time_exceeded"} <= set(reasons), reasons  # the limits span the runs' ends


def test_no_limit_lets_a_slow_law_complete(plugin):
    r = rcmbench.run(scenario("wall_lagging", "none", T=0.3))
    assert r.termination.reason == "completed" and len(r.trace) == 4


def _in_a_process(plugin, script: str, timeout: float):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin), str(ROOT)])}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_a_call_that_never_returns_ends_within_a_bound(plugin):
    """Sleeping forever, spinning forever, or swallowing the first two rings: each run ends at the
    limit (1 s) plus the repeats it swallowed (0.5 s each). In a process of its own, bounded, should
    the alarm fail."""
    p = _in_a_process(plugin, """
        import time
        import rcmbench
        from rcmbench.registry import CONTROLLERS
        from tests.conftest import scenario_dict
        for n in ("Sound", "Forever", "Spin", "Stubborn"):
            CONTROLLERS[n] = "sleepyparts:" + n
        rcmbench.run(scenario_dict(controller="Sound", T=0.2))  # the first run: not timed
        for n in ("Forever", "Spin", "Stubborn"):
            t0 = time.monotonic()
            r = rcmbench.run(scenario_dict(controller=n, T=1.0, termination={"max_wall_s": 1.0}))
            print(n, r.termination.reason, len(r.trace), round(time.monotonic() - t0, 2))
    """, timeout=240)
    assert p.returncode == 0, p.stderr[-2000:]
    lines = dict((ln.split()[0], ln.split()[1:]) for ln in p.stdout.splitlines())
    for n, bound in (("Forever", 3.0), ("Spin", 3.0), ("Stubborn", 4.0)):  # [s], the set-up of the run included
        reason, rows, took = lines[n]
        assert reason == "wall_time_exceeded" and rows == "1" and float(took) < bound, (n, lines[n])


def test_the_cli_exits_1_naming_the_reason(plugin, tmp_path):
    write_dist_info(tmp_path, "sleepyparts", {"rcmbench.controllers": ["wall_slow = sleepyparts:Slow"]})
    text = (Path(rcmbench.__file__).parent / "data" / "scenarios" / "line_qp1_rcm2.toml").read_text()
    f = tmp_path / "slow.toml"
    f.write_text(text.replace('name = "qp1"', 'name = "wall_slow"') + "\n[termination]\nmax_wall_s = 1.0\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(plugin)])}
    p = subprocess.run([sys.executable, "-m", "rcmbench.cli", "run", str(f), "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 1 and "Traceback" not in p.stderr, (p.stdout, p.stderr)
    assert "wall_time_exceeded" in p.stdout and "max_wall_s" in " ".join(p.stdout.split()), p.stdout
    import json

    rec = json.loads((tmp_path / "run" / "run.json").read_text())
    assert rec["termination"]["reason"] == "wall_time_exceeded" and rec["scenario"]["termination"]["max_wall_s"] == 1.0


def test_a_sweep_records_the_run_past_its_limit_and_finishes_the_others(plugin, tmp_path):
    """Two local workers (forked: each run on its worker's main thread)."""
    from rcmbench.sweep.pipeline import run_sweep
    from rcmbench.sweep.spec import PairSpec, SweepConfig

    cfg = SweepConfig(name="wall", motions=["line"], repetitions=1,
                      pairs=[PairSpec(rcm="RCM 2", controller="wall_slow"), PairSpec(rcm="RCM 2", controller="pi1")],
                      overrides={"T": 1.0, "termination": {"max_wall_s": 1.0}})
    res = run_sweep(cfg, tmp_path / "sweep", workers=2, plots=False)
    df = res["metrics"].set_index("pair")
    assert res["complete"] and len(df) == 2
    slow = [p for p in df.index if "wall_slow" in p][0]
    fine = [p for p in df.index if "pi1" in p][0]
    assert df.loc[slow, "status"] == "wall_time_exceeded" and not df.loc[slow, "completed"]
    assert df.loc[fine, "status"] == "completed" and df.loc[fine, "completed"]


def test_a_pool_worker_whose_run_its_clock_cannot_end_is_killed_and_the_run_recorded(plugin, tmp_path, monkeypatch):
    """A law that blocks the alarm and never returns (as compiled code would): the pool kills its worker
    KILL_GRACE_S past max_wall_s (1 s here, 30 s by default), records the run ``wall_time_exceeded``
    without a trace, finishes the other run, and a resume neither reruns it nor calls it damaged."""
    from rcmbench.sweep import execute
    from rcmbench.sweep.pipeline import run_sweep
    from rcmbench.sweep.spec import PairSpec, SweepConfig

    monkeypatch.setattr(execute, "KILL_GRACE_S", 1.0)
    cfg = SweepConfig(name="deaf", motions=["line"], repetitions=1, traces=True,
                      pairs=[PairSpec(rcm="RCM 2", controller="wall_deaf"), PairSpec(rcm="RCM 2", controller="pi1")],
                      overrides={"T": 1.0, "termination": {"max_wall_s": 1.0}})
    t0 = time.monotonic()
    res = run_sweep(cfg, tmp_path / "sweep", workers=2, plots=False)
    assert time.monotonic() - t0 < 30.0
    df = res["metrics"].set_index("pair")
    deaf = [p for p in df.index if "wall_deaf" in p][0]
    fine = [p for p in df.index if "pi1" in p][0]
    assert res["complete"] and df.loc[deaf, "status"] == "wall_time_exceeded" and df.loc[deaf, "completed"] is not True
    assert df.loc[fine, "status"] == "completed"
    import json

    rec = json.loads((tmp_path / "sweep" / "runs" / df.loc[deaf, "run_id"] / "run.json").read_text())
    assert "killed" in rec["error"] and rec["no_trace"] and not (tmp_path / "sweep" / "runs" / rec["run_id"] /
                                                                  "trace.parquet").exists()
    again = run_sweep(cfg, tmp_path / "sweep", workers=2, plots=False)
    assert again["counts"]["finished"] == 0 and not again["resume"].damaged and again["complete"]


def test_rcmbench_run_exits_1_when_its_run_does_not_return_past_the_limit(plugin, tmp_path):
    """The same law under ``rcmbench run``: a native timer ends the process KILL_GRACE_S past the limit
    (1 s here, 30 s by default) with exit code 1 and the reason, writing nothing."""
    scenario_file = _scenario_file(tmp_path / "deaf.toml", "wall_deaf")
    p = _in_a_process(plugin, f"""
        import sys
        import rcmbench.sim.wall_clock as wall_clock
        from rcmbench.registry import CONTROLLERS
        from rcmbench.cli import main
        wall_clock.KILL_GRACE_S = 1.0
        CONTROLLERS["wall_deaf"] = "sleepyparts:Deaf"
        sys.argv = ["rcmbench", "run", {str(scenario_file)!r}, "--out", {str(tmp_path / "run")!r}, "--quiet"]
        main()
    """, timeout=60)
    assert p.returncode == 1, (p.returncode, p.stderr[-2000:])
    assert "had not returned 1 s past termination.max_wall_s = 1 s" in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "run").exists()


def _scenario_file(path: Path, controller: str) -> Path:
    text = (Path(rcmbench.__file__).parent / "data" / "scenarios" / "line_qp1_rcm2.toml").read_text()
    path.write_text(text.replace('name = "qp1"', f'name = "{controller}"') + "\n[termination]\nmax_wall_s = 1.0\n")
    return path


def test_after_runs_on_a_thread_the_interpreter_is_left_as_it_was(plugin):
    """A run on a thread (one the watchdog ends, one that completes), then a profiled call on the main
    thread: it returns. (Clearing an async exception a thread does not hold left CPython 3.11's eval
    breaker set for good, and cProfile then looped at a function's entry.) In a process of its own,
    bounded."""
    p = _in_a_process(plugin, """
        import cProfile, threading
        import rcmbench
        from rcmbench.registry import CONTROLLERS
        from tests.conftest import scenario_dict
        CONTROLLERS["Busy"] = "sleepyparts:Busy"
        for limit in (0.001, 5.0):
            th = threading.Thread(target=lambda: rcmbench.run(scenario_dict(
                controller="Busy", T=0.3, termination={"max_wall_s": limit})))
            th.start()
            th.join()
        def work():
            return sum(i * i for i in range(20000))
        pr = cProfile.Profile()
        pr.enable()
        work()
        pr.disable()
        print("profiled")
    """, timeout=60)
    assert p.returncode == 0 and "profiled" in p.stdout, (p.returncode, p.stderr[-2000:])

