"""Sweeps are exact about what they ran: merged overrides, a hash per folder, a lock, workers that die
with their parent, --rerun only of this sweep's runs, a clean error for an unreachable scheduler."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rcmbench.cli import app
from rcmbench.sweep.execute import SchedulerError, run_one
from rcmbench.sweep.pipeline import SweepFolderError, run_sweep, sweep_lock
from rcmbench.sweep.spec import PairSpec, SweepConfig, expand, sweep_hash
from tests.processes import all_gone

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]


def cfg(**over) -> SweepConfig:
    base = dict(name="t", seed=5, motions=["static_2dof"], pairs=[PairSpec(rcm="RCM 2", controller="qp1")],
                grid={"image_noise_px": [0.0, 4.0]}, overrides={"T": 1.0})
    base.update(over)
    return SweepConfig(**base)


SMALL_SWEEP = """
    name = "t"
    motions = ["static_2dof"]
    [[pairs]]
    rcm = "RCM 2"
    controller = "qp1"
    [overrides]
    T = {T}
"""


def sweep_file(tmp_path, text: str) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(textwrap.dedent(text))
    return f


def invoke(*args):
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert "Traceback" not in res.output
    return res


def test_an_overrides_perturbation_table_merges_with_the_grid():
    specs = expand(cfg(overrides={"T": 1.0, "perturbation": {"depth_bias": 1.2}}))
    assert {s.point["image_noise_px"] for s in specs} == {0.0, 4.0}
    for s in specs:  # the grid's noise is what ran, beside the overrides' depth bias
        assert s.scenario["perturbation"]["image_noise_px"] == s.point["image_noise_px"]
        assert s.scenario["perturbation"]["depth_bias"] == 1.2


def test_the_hash_changes_with_what_the_sweep_resolves_to():
    assert sweep_hash(expand(cfg())) == sweep_hash(expand(cfg()))
    assert sweep_hash(expand(cfg())) != sweep_hash(expand(cfg(overrides={"T": 2.0})))
    assert sweep_hash(expand(cfg())) != sweep_hash(expand(cfg(seed=6)))


def test_resuming_a_folder_of_an_edited_sweep_is_refused_unless_restarted(tmp_path):
    run_sweep(cfg(), tmp_path, workers=1, plots=False)
    saved = json.loads((tmp_path / "sweep.json").read_text())
    assert saved["hash"] == sweep_hash(expand(cfg())) and saved["runs"] == 2
    with pytest.raises(SweepFolderError, match="different sweep"):
        run_sweep(cfg(overrides={"T": 2.0}), tmp_path, workers=1, plots=False)
    with pytest.raises(SweepFolderError, match="different sweep"):
        run_sweep(cfg(seed=9), tmp_path, workers=1, plots=False)
    res = run_sweep(cfg(overrides={"T": 2.0}), tmp_path, workers=1, plots=False, restart=True)
    assert res["counts"] == {"total": 2, "skipped": 0, "finished": 2}
    assert all(r["t"] == 2.0 for r in [json.loads(p.read_text())["termination"] for p in (tmp_path / "runs").glob("*/run.json")])
    again = run_sweep(cfg(overrides={"T": 2.0}), tmp_path, workers=1, plots=False)  # the same sweep resumes
    assert again["counts"]["skipped"] == 2


def test_the_cli_refuses_an_edited_sweep_and_restarts_on_request(tmp_path):
    text = SMALL_SWEEP
    out = tmp_path / "out"
    assert invoke("sweep", sweep_file(tmp_path, text.replace("{T}", "1.0")), "--out", out, "--workers", 1).exit_code == 0
    res = invoke("sweep", sweep_file(tmp_path, text.replace("{T}", "2.0")), "--out", out, "--workers", 1)
    assert res.exit_code == 2 and "--restart" in res.output
    res = invoke("sweep", sweep_file(tmp_path, text.replace("{T}", "2.0")), "--out", out, "--workers", 1, "--restart")
    assert res.exit_code == 0 and "1 runs done now, 0 already done" in res.output


def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path):
    with sweep_lock(tmp_path):  # a sweep is writing there
        with pytest.raises(SweepFolderError, match="another sweep is writing"):
            run_sweep(cfg(), tmp_path, workers=1, plots=False)
    assert not (tmp_path / "runs").exists()
    assert run_sweep(cfg(), tmp_path, workers=1, plots=False)["complete"]  # once it is done, the folder is free


def test_a_foreign_folder_is_refused(tmp_path):
    (tmp_path / "data.csv").write_text("mine")
    with pytest.raises(SweepFolderError, match="not written by `rcmbench sweep`"):
        run_sweep(cfg(), tmp_path, workers=1, plots=False)


def test_rerun_accepts_only_ids_of_this_sweep(tmp_path):
    f = sweep_file(tmp_path, SMALL_SWEEP.replace("{T}", "1.0"))
    out = tmp_path / "out"
    assert invoke("sweep", f, "--out", out, "--workers", 1).exit_code == 0
    rid = next(p.name for p in (out / "runs").iterdir())
    (tmp_path / "secret").mkdir()
    for bad in ("no_such_run", "../../secret", "../runs/" + rid, "/etc"):
        res = invoke("sweep", f, "--out", out, "--rerun", bad)
        assert res.exit_code == 2 and "not a run of this sweep" in res.output
    assert not (out / "rerun").exists() and list((tmp_path / "secret").iterdir()) == []
    res = invoke("sweep", f, "--out", out, "--rerun", rid)  # metrics with NaN (null in run.json) rerun fine
    assert res.exit_code == 0 and (out / "rerun" / rid / "trace.parquet").exists()


def test_an_unreachable_scheduler_is_a_clean_error(tmp_path, monkeypatch):
    from rcmbench.sweep import execute as execute_module

    monkeypatch.setattr(execute_module, "SCHEDULER_TIMEOUT_S", 1.0)  # the refusal is the same, sooner
    t0 = time.perf_counter()
    with pytest.raises(SchedulerError, match="cannot reach the Dask scheduler"):
        run_sweep(cfg(), tmp_path / "a", scheduler="tcp://127.0.0.1:9", plots=False)
    assert time.perf_counter() - t0 < 60  # a bound on a hang, not a speed figure
    assert not (tmp_path / "a").exists() or not any((tmp_path / "a").iterdir())  # the folder is not taken
    f = sweep_file(tmp_path, 'name = "t"\nmotions = ["static_2dof"]\n[[pairs]]\nrcm = "RCM 2"\ncontroller = "qp1"\n')
    res = invoke("sweep", f, "--out", tmp_path / "b", "--scheduler", "tcp://127.0.0.1:9")
    assert res.exit_code == 2 and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in res.output


def sleeper(spec):
    """A run that takes a minute in a pool worker, except the pool's first (its warm-up run goes alone,
    so it ends at once), and instantly in the sweep's own process."""
    if os.getpid() != int(os.environ["RCMBENCH_TEST_PARENT"]):
        try:
            os.close(os.open(os.environ["RCMBENCH_TEST_FIRST"], os.O_CREAT | os.O_EXCL))
        except FileExistsError:
            time.sleep(60)
    return run_one(spec)


def _children(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                stat = (p / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(p.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process parents from /proc")
def test_pool_workers_die_with_their_parent(tmp_path):
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(ROOT)!r})
        os.environ["RCMBENCH_TEST_PARENT"] = str(os.getpid())
        os.environ["RCMBENCH_TEST_FIRST"] = {str(tmp_path / 'first-run')!r}
        from tests.sweep.test_sweep_safety import cfg, sleeper
        from rcmbench.sweep.pipeline import run_sweep
        run_sweep(cfg(grid={{"image_noise_px": [0.0, 1.0, 2.0, 4.0]}}), {str(tmp_path / 'out')!r}, workers=2,
                  run_fn=sleeper, plots=False)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    try:
        deadline = time.time() + 120
        workers = []
        while time.time() < deadline and len(workers) < 2:
            time.sleep(0.5)
            workers = _children(parent.pid)
            assert parent.poll() is None, "the sweep ended before its workers started"
        assert len(workers) >= 2, workers
        time.sleep(1.0)  # the workers are inside their minute-long runs
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        assert all_gone(workers, within_s=20.0, poll_s=0.2), "pool workers outlived their parent"
    finally:
        if parent.poll() is None:
            parent.kill()
        for w in _children(parent.pid):
            os.kill(w, signal.SIGKILL)


def test_ctrl_c_during_a_pool_sweep_ends_it_at_once_and_cleanly(tmp_path):
    """A terminal's Ctrl-C reaches the sweep and its workers (one process group): the sweep says it was
    interrupted and exits 130, within a run's time, without worker tracebacks, and resuming finishes
    it. Before the workers left SIGINT to their parent, about one interrupt in twelve hung."""
    sweep = tmp_path / "noise.toml"
    sweep.write_text(textwrap.dedent("""
        name = "noise"
        repetitions = 20
        motions = ["static_2dof"]
        [[pairs]]
        rcm = "RCM 2"
        controller = "qp1"
        [grid]
        image_noise_px = [0.0, 1.0, 2.0, 4.0]
    """))
    out = tmp_path / "out"
    cli = [sys.executable, "-m", "rcmbench.cli", "sweep", str(sweep), "--out", str(out), "--workers", "2"]
    for after in (1, 4, 9, 16):  # interrupt at different points of the sweep
        p = subprocess.Popen(cli, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.time() + 120
            while time.time() < deadline and len(list((out / "runs").glob("*/run.json"))) < after and p.poll() is None:
                time.sleep(0.05)
            os.killpg(p.pid, signal.SIGINT)  # as a terminal does: the sweep and its workers
            stdout, stderr = p.communicate(timeout=60)  # a hang fails here
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        if p.returncode == 0:  # it had finished before the interrupt
            break
        assert p.returncode == 130 and "interrupted" in stdout, (p.returncode, stdout, stderr)
        assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    done = subprocess.run(cli, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and len(list((out / "runs").glob("*/run.json"))) == 80, done.stdout + done.stderr
