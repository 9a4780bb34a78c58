from typer.testing import CliRunner

from rcmbench.cli import app

runner = CliRunner()

SMALL = """
name = "cli"
seed = 5
repetitions = 2
motions = ["static_2dof"]
[[pairs]]
rcm = "RCM 2"
controller = "qp1"
[grid]
image_noise_px = [0.0, 1.0]
[overrides]
T = 0.5
"""


def test_sweep_command_runs_resumes_and_reruns(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SMALL)
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "4 runs done now, 0 already done" in res.output
    again = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--workers", "1"])
    assert "0 runs done now, 4 already done" in again.output
    rid = sorted(p.name for p in (out / "runs").iterdir())[0]
    one = runner.invoke(app, ["sweep", str(f), "--out", str(out), "--rerun", rid])
    assert one.exit_code == 0 and (out / "rerun" / rid / "trace.parquet").exists()


def test_bad_sweep_file_exits_2_naming_the_field(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SMALL.replace("image_noise_px", "image_noise"))
    res = runner.invoke(app, ["sweep", str(f), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and "grid" in res.output and "image_noise_px" in res.output
    assert not (tmp_path / "out").exists()


def test_matrix_rejects_an_unknown_motion(tmp_path):
    res = runner.invoke(app, ["matrix", "--motions", "line,spiral", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "spiral" in res.output


def test_a_matrix_with_no_motion_or_no_valid_pair_is_refused_in_one_line(tmp_path):
    for args, what in ((["--motions", "", "--controller", "pi1"], "no motion given"),
                       (["--motions", "line", "--rcm", "RCM 4 (VFI, 1 mm)", "--controller", "pi1"], "no valid pair")):
        res = runner.invoke(app, ["matrix", *args, "--out", str(tmp_path / "m")])
        assert res.exit_code == 2 and what in res.output and "Traceback" not in res.output, res.output
        assert not (tmp_path / "m").exists()


def test_throughput_prints_one_worker_and_all_cores():
    res = runner.invoke(app, ["throughput", "--runs", "4"])
    assert res.exit_code == 0, res.output
    assert "control steps/s" in res.output and "runs/s" in res.output
