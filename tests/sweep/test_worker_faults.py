"""Faults end runs, not processes: workers SIGKILLed at random moments (idle, mid-run, while the pool
stops) in the pool every local sweep, matrix, robustness design and best-setup search runs on. Each
command ends within a bound (a subprocess timeout: a hang fails), keeps every finished run, records
the runs it lost as ``worker_died``, and a resume finishes them."""

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from rcmbench.sweep.execute import PoolRunner, execute, load_records
from rcmbench.sweep.spec import RunSpec
from tests.processes import all_gone, children

ROOT = Path(__file__).resolve().parents[2]
BOUND_S = 240  # one command, kills included: far above its run time, a bound on a hang (not a speed figure)
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds the workers in /proc")


def kill_one(pid: int, rng: random.Random) -> bool:
    """SIGKILL one of ``pid``'s workers, chosen by ``rng``; False when it has none now."""
    workers = children(pid)
    if not workers:
        return False
    try:
        os.kill(rng.choice(workers), signal.SIGKILL)
    except ProcessLookupError:
        return False
    return True


def nap(spec: RunSpec) -> dict:
    """A run without a simulation: sleeps the ``point``'s seconds (so kills land mid-run and idle);
    first leaves a file named by its process id in the folder RCMBENCH_TEST_NAPPING names, if any."""
    if os.environ.get("RCMBENCH_TEST_NAPPING"):
        (Path(os.environ["RCMBENCH_TEST_NAPPING"]) / str(os.getpid())).touch()
    time.sleep(spec.point["nap_s"])
    return {"run_id": spec.run_id, "motion": spec.motion, "pair": spec.pair, "point": spec.point,
            "repetition": spec.repetition, "seed": spec.seed, "scenario": {}, "status": "completed", "error": None,
            "metrics": {"pid": os.getpid()}, "wall_s": spec.point["nap_s"]}


def nap_specs(n: int, rng: random.Random) -> list[RunSpec]:
    return [RunSpec(f"r{i:03d}", "none", "none", {"nap_s": rng.uniform(0.0, 0.15)}, 0, i, {}) for i in range(n)]


def statuses(out: Path) -> dict[str, str]:
    return {r["run_id"]: r["status"] for r in load_records(out)}


@pytest.mark.parametrize("seed", range(3))
def test_a_pool_survives_workers_killed_at_random_moments_and_resumes(tmp_path, seed):
    """A killer thread SIGKILLs a random worker every 0-0.3 s, 12 times, during a 60-run batch and
    between two batches (idle workers): each batch ends, within the bound; a lost run is recorded
    as worker_died (never more of them than kills); a resume runs exactly those again."""
    rng = random.Random(seed)
    specs = nap_specs(60, rng)
    runner = PoolRunner(2)
    kills, stop = [], threading.Event()

    def killer():
        while not stop.is_set() and len(kills) < 12:
            time.sleep(rng.uniform(0.0, 0.3))
            if kill_one(os.getpid(), rng):
                kills.append(time.monotonic())

    t = threading.Thread(target=killer, daemon=True)
    t0 = time.monotonic()
    t.start()
    try:
        first = execute(specs[:30], tmp_path, runner=runner, run_fn=nap)
        time.sleep(0.5)  # idle workers, killed meanwhile
        second = execute(specs, tmp_path, runner=runner, run_fn=nap)
    finally:
        stop.set()
        t.join()
    assert time.monotonic() - t0 < BOUND_S
    assert first["finished"] == 30 and second["skipped"] + second["finished"] == 60
    st = statuses(tmp_path)
    lost = [r for r, s in st.items() if s == "worker_died"]
    assert len(st) == 60 and set(st.values()) <= {"completed", "worker_died"} and len(lost) <= len(kills)
    assert kills, "the killer found no worker to kill"
    again = execute(specs, tmp_path, runner=runner, run_fn=nap)  # the resume: only the lost runs, on replaced workers
    runner.close()
    assert again["finished"] == len(lost) and set(statuses(tmp_path).values()) == {"completed"}
    assert not children(os.getpid()), "the pool left workers behind"


def test_a_worker_killed_idle_costs_no_run(tmp_path):
    rng = random.Random(5)
    specs = nap_specs(6, rng)
    with_pool = PoolRunner(2)
    try:
        execute(specs[:3], tmp_path, runner=with_pool, run_fn=nap)
        idle = children(os.getpid())
        assert len(idle) == 2
        for w in idle:  # both workers die idle
            os.kill(w, signal.SIGKILL)
        time.sleep(0.2)
        c = execute(specs, tmp_path, runner=with_pool, run_fn=nap)
    finally:
        with_pool.close()
    assert c == {"total": 6, "skipped": 3, "finished": 3} and set(statuses(tmp_path).values()) == {"completed"}


def test_a_worker_that_outlives_its_killed_parent_exits_and_frees_the_folder(tmp_path):
    """The sweep's process SIGKILLed while a worker sleeps in a run: the worker is gone within
    seconds, so the folder's lock is free and the resumed sweep is not refused as running."""
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from tests.sweep.test_worker_faults import nap, nap_specs
        from rcmbench.sweep.execute import execute
        from rcmbench.sweep.pipeline import sweep_lock
        import random
        specs = nap_specs(4, random.Random(1))
        for s in specs:
            s.point["nap_s"] = 60.0
        with sweep_lock(__import__("pathlib").Path({str(tmp_path)!r})):
            execute(specs, {str(tmp_path)!r}, workers=2, run_fn=nap)
    """)
    napping = tmp_path / "napping"
    napping.mkdir()
    p = subprocess.Popen([sys.executable, "-c", script], start_new_session=True,
                         env={**os.environ, "RCMBENCH_TEST_NAPPING": str(napping)})
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not any(napping.iterdir()):
            time.sleep(0.05)
        workers = [int(f.name) for f in napping.iterdir()]  # in their runs
        assert workers, "no worker started its run"
        p.kill()
        p.wait(10)
        assert all_gone(workers, within_s=10.0), "a worker outlived its killed parent"
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert _lock_free(tmp_path / ".lock", within_s=5.0), f"the folder's lock is held by {_holders(tmp_path / '.lock')}"


def _lock_free(path: Path, within_s: float) -> bool:
    """Whether ``path`` can be locked (as a resumed sweep does) within ``within_s``."""
    import fcntl

    deadline = time.time() + within_s
    with open(path, "a+") as fh:
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return True
            except BlockingIOError:
                if time.time() > deadline:
                    return False
                time.sleep(0.02)


def _holders(path: Path) -> list[int]:
    """The processes with ``path`` open (from /proc)."""
    found = []
    for fd in Path("/proc").glob("[0-9]*/fd/*"):
        try:
            if os.readlink(fd) == str(path):
                found.append(int(fd.parts[2]))
        except OSError:
            continue
    return found



# the four commands, each small: (argv after "python", the runs it makes, how to count what it saved)
SWEEP = """
    name = "faults"
    repetitions = 8
    motions = ["static_2dof"]
    [[pairs]]
    rcm = "RCM 2"
    controller = "qp1"
    [overrides]
    T = 2.0
"""
BEST = """
import sys
from rcmbench.robustness.best import run_search
res = run_search(sys.argv[1], trials=6, seed=3, batch=3, cases=("case1",), workers=2)
sys.exit(0 if res["complete"] else 1)
"""


def command(kind: str, tmp_path: Path) -> tuple[list[str], int]:
    out = tmp_path / "out"
    py = [sys.executable, "-m", "rcmbench.cli"]
    if kind == "sweep":
        f = tmp_path / "faults.toml"
        f.write_text(textwrap.dedent(SWEEP))
        return py + ["sweep", str(f), "--out", str(out), "--workers", "2"], 8
    if kind == "matrix":
        return py + ["matrix", "--motions", "static_2dof,line,step", "--controller", "qp1", "--rcm", "RCM 2",
                     "--out", str(out), "--workers", "2"], 3
    if kind == "robustness":
        return py + ["robustness", "--samples", "4", "--case", "case1", "--out", str(out), "--workers", "2"], 4
    f = tmp_path / "best.py"
    f.write_text(BEST)
    return [sys.executable, str(f), str(out)], 6


def saved(out: Path) -> dict[str, str]:
    runs = out / "runs"
    found = {}
    for d in runs.glob("*/run.json") if runs.is_dir() else ():
        found[d.parent.name] = json.loads(d.read_text())["status"]
    return found


@pytest.mark.parametrize("kind", ["sweep", "matrix", "robustness", "best-setup"])
def test_each_command_ends_and_resumes_with_workers_killed_mid_run_and_while_it_stops(tmp_path, kind):
    """Two workers killed at random moments of a run, then Ctrl-C to the command with a worker
    killed at once (while the pool stops): each time the command ends within the bound, without a
    traceback; then the same command, run again, completes every run."""
    argv, n = command(kind, tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    rng = random.Random(kind)
    for attempt in ("kill mid-run", "kill while stopping"):
        p = subprocess.Popen(argv, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=env, cwd=tmp_path)
        try:
            deadline = time.time() + BOUND_S
            while p.poll() is None and not children(p.pid) and time.time() < deadline:
                time.sleep(0.05)
            if attempt == "kill mid-run":
                for _ in range(2):
                    time.sleep(rng.uniform(0.5, 3.0))
                    kill_one(p.pid, rng)
            else:
                while p.poll() is None and len(children(p.pid)) < 2 and time.time() < deadline:
                    time.sleep(0.05)
                time.sleep(rng.uniform(0.0, 1.0))
                if p.poll() is None:
                    os.killpg(p.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the command and its workers
                    kill_one(p.pid, rng)
            stdout, stderr = p.communicate(timeout=BOUND_S)  # a hang fails here
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        assert "Traceback" not in stderr, stderr
        assert p.returncode in (0, 1, 130), (attempt, p.returncode, stdout, stderr)
        assert not children(p.pid)
        assert all(saved(out).values())  # every saved run has its status (a lost one: worker_died)
    done = subprocess.run(argv, capture_output=True, text=True, timeout=BOUND_S, env=env, cwd=tmp_path)
    st = saved(out)
    assert done.returncode == 0, done.stdout + done.stderr
    assert len(st) == n and "worker_died" not in st.values(), st
