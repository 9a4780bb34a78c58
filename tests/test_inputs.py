"""Every input is finite, typed and bounded before anything runs: exit 2, the field named, nothing written.

One test per hostile input that used to be accepted (and then ran, or ended in a traceback).
"""

import os
import re

import pytest
from typer.testing import CliRunner

from rcmbench.cli import app
from rcmbench.config import MAX_FILE_BYTES, MAX_STEPS, bundled_dir

runner = CliRunner()
# the bundled line example without its [limits] table, which the optional-table tests append
LINE = re.sub(r"\n# The UR5 with 4 feature rows.*", "\n", (bundled_dir("scenarios") / "line_qp1_rcm2.toml").read_text(),
              flags=re.S)
WAYPOINTS = (bundled_dir("scenarios") / "waypoints_qp3_rcm2.toml").read_text()
SCENE = (bundled_dir("scenes") / "default.toml").read_text()


def sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def refused(tmp_path, data, *words, command="run"):
    """``data`` (text or bytes) as a file given to ``command``: exit 2, ``words`` in the message, no output."""
    f = tmp_path / "input.toml"
    f.write_bytes(data if isinstance(data, bytes) else data.encode())
    out = tmp_path / "out"
    res = runner.invoke(app, [command, str(f), "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert "Traceback" not in res.output
    for w in words:
        assert w in res.output, (w, res.output)
    assert not out.exists()
    return res.output


@pytest.mark.parametrize("old, new, field", [
    ("desired = [128.0, 128.0, 100.0, 70.0]", "desired = [nan, 128.0, 100.0, 70.0]", "features.desired.0"),
    ("desired = [128.0, 128.0, 100.0, 70.0]", "desired = [128.0, inf, 100.0, 70.0]", "features.desired.1"),
    ("K_s = 1.0", "K_s = inf", "controller.gains.K_s"),
    ("K_s = 1.0", "K_s = 1e300", "controller.gains.K_s"),
    ("T = 10.0", "T = inf", "T"),
    ("T = 10.0", 'T = "10"', "T"),
    ("closed_loop = true", 'closed_loop = "yes"', "rcm.closed_loop"),
    ("closed_loop = true", "closed_loop = 1", "rcm.closed_loop"),
    ("n_rcm = 2", "n_rcm = 2.0", "rcm.n_rcm"),
])
def test_non_finite_absurd_or_string_values_are_refused(tmp_path, old, new, field):
    refused(tmp_path, sub(LINE, old, new), field)


@pytest.mark.parametrize("table, field", [
    ("[perturbation]\ndepth_bias = nan\n", "perturbation.depth_bias"),
    ("[perturbation]\nlatency_steps = 1.5\n", "perturbation.latency_steps"),
    ("[limits]\njoint_velocity = 1e-300\n", "limits.joint_velocity"),
    ("[termination]\nmax_lost_steps = 2.5\n", "termination.max_lost_steps"),
    ("[termination]\nmax_pivot = nan\n", "termination.max_pivot"),
    ("[termination]\nmax_wall_s = 0\n", "termination.max_wall_s"),
    ("[termination]\nmax_wall_s = inf\n", "termination.max_wall_s"),
    ('[termination]\nmax_wall_s = "off"\n', "termination.max_wall_s"),
])
def test_bad_values_in_optional_tables_are_refused(tmp_path, table, field):
    refused(tmp_path, LINE + "\n" + table, field)


@pytest.mark.parametrize("T, dt", [("1e7", "0.1"), ("1e6", "0.1"), ("10.0", "1e-300")])
def test_runs_longer_than_the_step_limit_are_refused_with_the_number(tmp_path, T, dt):
    text = sub(sub(LINE, "T = 10.0", f"T = {T}"), "dt = 0.1", f"dt = {dt}")
    out = refused(tmp_path, text, "control steps", str(MAX_STEPS))
    assert "at most" in out


@pytest.mark.parametrize("bad", ["nan", "inf"])
def test_non_finite_waypoint_times_are_refused(tmp_path, bad):
    refused(tmp_path, sub(WAYPOINTS, "times = [0.0, 4.0", f"times = [0.0, {bad}"), "trajectory.times.1")


def _with_scene(tmp_path, scene_text: str) -> str:
    (tmp_path / "scene.toml").write_text(scene_text)
    return sub(LINE, 'scene = "default"', 'scene = "scene.toml"')


def test_nan_joint_limits_are_refused(tmp_path):
    scene = sub(SCENE, "joint_velocity_limit = 180.0", "joint_velocity_limit = 180.0\njoint_lower = [nan, -360, -180, -360, -360, -360]")
    refused(tmp_path, _with_scene(tmp_path, scene), "robot.joint_lower.0")


def test_q0_outside_the_joint_limits_is_refused(tmp_path):
    # the UR5's elbow is limited to +-180 deg by its URDF
    scene = sub(SCENE, "q0 = [90.1712, -69.7359, 40.9812,", "q0 = [90.1712, -69.7359, 200.0,")
    out = refused(tmp_path, _with_scene(tmp_path, scene), "robot", "q3 = 200 not in [-180, 180]")
    scene = sub(SCENE, "joint_velocity_limit = 180.0", "joint_velocity_limit = 180.0\njoint_upper = [360, 360, 30, 360, 360, 360]")
    out = refused(tmp_path, _with_scene(tmp_path, scene), "q3 = 40.9812 not in [-180, 30]")
    assert "joint limits" in out


def test_a_file_that_is_not_utf8_is_refused(tmp_path):
    refused(tmp_path, LINE.replace("QP 1", "Q\xe9P 1").encode("latin-1"), "not UTF-8")


def test_random_binary_data_is_refused(tmp_path):
    refused(tmp_path, os.urandom(4096), "input.toml")


def test_a_folder_given_as_the_file_is_refused(tmp_path):
    (tmp_path / "folder.toml").mkdir()
    res = runner.invoke(app, ["run", str(tmp_path / "folder.toml"), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and "is a folder" in res.output and not (tmp_path / "out").exists()


@pytest.mark.parametrize("nest", [
    lambda n: "deep = " + "[" * n + "]" * n + "\n",  # arrays
    lambda n: f"[{'.'.join(['t'] * n)}]\nx = 1\n",  # tables
    lambda n: "deep = " + "{ a = " * n + "1" + " }" * n + "\n",  # inline tables
])
@pytest.mark.parametrize("depth", [40, 5000])
def test_deeply_nested_files_are_refused(tmp_path, nest, depth):
    refused(tmp_path, LINE + nest(depth), "nested deeper than")


def test_a_file_over_the_size_limit_is_refused(tmp_path):
    refused(tmp_path, LINE + "# " + "x" * MAX_FILE_BYTES + "\n", "larger than")


def test_scene_errors_name_the_scene_file(tmp_path):
    scene = sub(SCENE, "L_rod = 450.0", "L_rod = inf")
    out = refused(tmp_path, _with_scene(tmp_path, scene), "scope.L_rod")
    assert "scene.toml" in out


def test_sweep_grid_latency_must_be_whole_steps(tmp_path):
    text = 'name = "s"\nmotions = ["line"]\n[[pairs]]\nrcm = "RCM 2"\ncontroller = "qp1"\n[grid]\nlatency_steps = [0, 1.5]\n'
    refused(tmp_path, text, "latency_steps", "whole numbers", command="sweep")


def test_sweeps_above_the_run_limit_are_refused_with_the_number(tmp_path):
    from rcmbench.sweep.spec import MAX_SWEEP_RUNS

    text = ('name = "s"\nrepetitions = 20000\nmotions = ["line", "helix"]\n[[pairs]]\nrcm = "RCM 2"\ncontroller = "qp1"\n'
            "[grid]\nimage_noise_px = [0.0, 1.0, 2.0]\n")
    out = refused(tmp_path, text, "120000 runs", str(MAX_SWEEP_RUNS), command="sweep")
    assert re.search(r"at most \d+", out)


@pytest.mark.parametrize("text, word", [
    ('name = "s"\nmotions = ["line"]\nrepetitions = "3"\n[[pairs]]\nrcm = "RCM 2"\ncontroller = "qp1"\n', "repetitions"),
    ('name = "s"\nmotions = ["line"]\n[[pairs]]\nrcm = "RCM 2"\ncontroller = "qp1"\n[grid]\nimage_noise_px = [nan]\n', "grid"),
    ('name = "s"\nmotions = ["line"]\n[[pairs]]\nrcm = "RCM 2"\ncontroller = "qp1"\n[overrides]\nseed = 3\n', "seed"),
    ('name = "s"\nmotions = ["line"]\n[[pairs]]\nrcm = "RCM 2"\ncontroller = "qp1"\n[grid]\nimage_noise_px = [1.0]\n'
     "[overrides.perturbation]\nimage_noise_px = 2.0\n", "both by the grid and by the overrides"),
])
def test_bad_sweep_files_are_refused(tmp_path, text, word):
    refused(tmp_path, text, word, command="sweep")


@pytest.mark.parametrize("command", ["view", "play"])
def test_a_port_in_use_or_out_of_range_is_one_line_with_exit_2(tmp_path, command):
    import socket

    import rcmbench

    run_dir = tmp_path / "run"
    rcmbench.run("line_qp1_rcm2").write(run_dir)
    args = [command] + ([str(run_dir)] if command == "view" else []) + ["--no-browser"]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        res = runner.invoke(app, args + ["--port", str(port)])
    assert res.exit_code == 2 and f"127.0.0.1:{port} cannot be served" in res.output, res.output
    assert "Traceback" not in res.output
    res = runner.invoke(app, args + ["--port", "70000"])
    assert res.exit_code == 2 and "--port" in res.output


@pytest.fixture(scope="module")
def a_run(tmp_path_factory):
    import rcmbench

    return rcmbench.run("line_qp1_rcm2").write(tmp_path_factory.mktemp("run") / "run")


def _serving_args(command, a_run, tmp_path):
    return ([command] + ([str(a_run)] if command == "view" else ["--out", str(tmp_path / "rec")])
            + ["--no-browser", "--port", "0"])


@pytest.mark.parametrize("command", ["view", "play"])
@pytest.mark.parametrize("host, word", [("999.1.1.1", "'999.1.1.1' is not an IP address"),
                                        ("evil.example", "'evil.example' is not an IP address"),
                                        ("192.0.2.1", "192.0.2.1 is not an address of this machine")])
def test_a_bad_host_is_one_line_with_exit_2(a_run, tmp_path, command, host, word):
    res = runner.invoke(app, _serving_args(command, a_run, tmp_path) + ["--host", host])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and lines[0].startswith("error: --host: ") and word in lines[0], res.output
    assert "allowed: an IP address of this machine" in lines[0]


@pytest.mark.parametrize("command", ["view", "play"])
def test_no_way_to_isolate_the_viewer_is_one_line_naming_no_isolation(a_run, tmp_path, monkeypatch, command):
    """No unshare on PATH (a machine without util-linux): refused before anything is served."""
    (tmp_path / "bin").mkdir()
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    res = runner.invoke(app, _serving_args(command, a_run, tmp_path))
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1, res.output
    assert lines[0].startswith("error: --isolation: ") and "unshare is not on PATH" in lines[0] and "--no-isolation" in lines[0]
    assert not (tmp_path / "rec").exists()


TINY_SWEEP = """name = "tiny"
seed = 1
repetitions = 1
motions = ["line"]
traces = true

[[pairs]]
rcm = "RCM 2"
controller = "qp1"

[grid]
image_noise_px = [0.0, 0.5]
"""


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_output_that_cannot_be_stored_is_one_line_with_exit_2(tmp_path, command):
    """A file larger than the process may write (RLIMIT_FSIZE, as a full disk would refuse it): one line naming
    why, exit 2, no traceback, and no half-written run folder."""
    import resource
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "tiny.toml").write_text(TINY_SWEEP)
    args = ["run", "line_qp1_rcm2"] if command == "run" else ["sweep", str(tmp_path / "tiny.toml"), "--workers", "1"]
    out = tmp_path / "out"

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, 30_000))

    res = subprocess.run([str(Path(sys.executable).with_name("rcmbench")), *args, "--out", str(out)], capture_output=True,
                         text=True, preexec_fn=small_files, timeout=300)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "cannot store the output: a file is larger than allowed" in res.stderr and "Traceback" not in res.stderr
    if command == "run":
        assert not out.exists() and not list(tmp_path.glob(".out*"))
