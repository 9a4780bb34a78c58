"""A small robustness design: deterministic, resumable, the same on Dask, failures counted, and
scored by the report's own claim code."""

import json

import numpy as np
import pandas as pd
import pytest

from rcmbench.config import load_scene, resolve_scene_path

from rcmbench.report.claims import CLAIM_IDS
from rcmbench.robustness import sample as sample_module
from rcmbench.robustness.pipeline import run_robustness, specs_for
from rcmbench.robustness.sample import run_sample
from rcmbench.robustness.space import apply, design, load_space, space_text
from rcmbench.robustness.summary import first_order, wilson

CASES = ("case1", "case2")
N = 8


def _table(out):
    df = pd.read_parquet(out / "samples.parquet")
    return df.drop(columns=["wall_s"])


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("rob") / "local"
    res = run_robustness(out, samples=N, seed=7, cases=CASES, workers=2)
    return out, res


def test_the_design_is_seeded_and_inside_the_space():
    space = load_space()
    a, b, c = design(space, 32, seed=1), design(space, 32, seed=1), design(space, 32, seed=2)
    pd.testing.assert_frame_equal(a, b)
    assert not a.equals(c)
    for k, (lo, hi) in space.parameters.items():
        assert a[k].between(lo, hi).all(), k
    assert a["ik_branch"].dtype.kind == "i"


def test_a_small_design_scores_the_claims_of_its_cases(local):
    out, res = local
    assert res["complete"] and sum(res["statuses"].values()) == N
    claims = pd.read_csv(out / "claims_robustness.csv")
    assert set(claims["claim"]) == {"C1.1", "C1.2", "C1.3", "C2.1", "C2.2", "C2.3"}  # the claims of Cases 1 and 2
    assert ((claims["ci95_low"] <= claims["holds_fraction"]) & (claims["holds_fraction"] <= claims["ci95_high"])).all()
    assert (claims["samples"] == res["statuses"].get("scored", 0)).all()
    meta = json.loads((out / "robustness.json").read_text())
    assert meta["samples"] == N and meta["seed"] == 7 and meta["cases"] == list(CASES)
    for name in ("claims_hold_fraction", "claims_sensitivity", "claims_partial_dependence"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 5000


def test_the_scoring_is_the_reports_own(local, monkeypatch):
    """One sample scored again through the report's claim code gives the same passes and numbers."""
    from rcmbench.calibrate import score_scene

    out, _ = local
    df = _table(out)
    row = df[df["status"] == "scored"].iloc[0]
    spec = [s for s in specs_for(N, 7, cases=CASES) if s.run_id == row["sample"]][0]
    captured = {}
    real = sample_module.score_scene

    def spy(scene, cases, overrides):
        captured.update(scene=scene, cases=cases, overrides=overrides)
        return real(scene, cases, overrides)

    monkeypatch.setattr(sample_module, "score_scene", spy)
    rec = run_sample(spec)
    again = {c.id: c for c in score_scene(captured["scene"], captured["cases"], captured["overrides"])}
    for cid, c in rec["claims"].items():
        assert c["pass"] == again[cid].passed and c["measured"] == again[cid].measured
        assert c["margin"] == again[cid].margin and row[f"{cid} margin"] == c["margin"]
        assert float(row[f"{cid} pass"]) == float(c["pass"])


def test_resuming_after_an_interruption_gives_the_same_table(local, tmp_path):
    out, _ = local
    part = tmp_path / "resumed"
    first = run_robustness(part, samples=N, seed=7, cases=CASES, workers=1, max_runs=3)
    assert first["counts"]["finished"] == 3 and not first["complete"]
    again = run_robustness(part, samples=N, seed=7, cases=CASES, workers=2)
    assert again["counts"] == {"total": N, "skipped": 3, "finished": N - 3}
    pd.testing.assert_frame_equal(_table(part), _table(out))


def test_dask_gives_the_same_table(local, tmp_path):
    from dask.distributed import Client, LocalCluster

    out, _ = local
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, Client(cluster) as client:
        run_robustness(tmp_path / "dask", samples=N, seed=7, cases=CASES, scheduler=client)
    pd.testing.assert_frame_equal(_table(tmp_path / "dask"), _table(out))


def test_samples_that_cannot_be_calibrated_are_counted(tmp_path):
    space = tmp_path / "far.toml"
    space.write_text('design = "paper_design"\n[parameters]\nbase_x = [-3000.0, -2500.0]\nbase_y = [900.0, 900.0]\n')
    res = run_robustness(tmp_path / "far", samples=4, seed=0, space_path=space, cases=("case1",), workers=1)
    assert res["statuses"] == {"no_branch": 4}  # 2.5 m away: the arm cannot reach the stated camera pose
    df = _table(tmp_path / "far")
    assert len(df) == 4 and df[[f"{c} pass" for c in CLAIM_IDS]].isna().all().all()
    assert res["claims"].empty


def test_the_interval_and_the_index():
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    for n in range(1, 40):  # the interval holds the observed fraction, even at 0 and 1 (round-off)
        for k in range(n + 1):
            lo, hi = wilson(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0, (k, n)
    x = pd.Series(np.linspace(0, 1, 200), name="L_rod [mm]")
    assert first_order(x, pd.Series((x > 0.5).astype(float))) > 0.9  # decided by x
    rng = np.random.default_rng(0)
    assert first_order(x, pd.Series(rng.integers(0, 2, 200).astype(float))) < 0.1  # unrelated


def test_the_report_adds_the_robustness_section(local, tmp_path):
    from rcmbench.cases import bundled_cases
    from rcmbench.reproduce import reproduce

    out, _ = local
    cases = [c for c in bundled_cases() if c.id == "case1"]
    rep = reproduce(tmp_path / "rep", cases=cases, replays=False, robustness=out)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "Robustness: the claims over the space of unstated set-ups" in md
    assert f"a scrambled Sobol design of {N} set-ups (seed 7" in md and "| C1.3 |" in md
    assert "The design is too small to name decisive parameters" in md and "(S = " not in md  # 8 < MIN_SCORED
    assert f"over the space of paper_space (bundled) ({space_text(load_space())})" in md  # the ranges, named
    assert "mount_tilt_y -30..30 deg" in md and "base_y 0..1100 mm" in md
    assert (tmp_path / "rep" / "figures" / "robustness_hold_fraction.png").is_file()
    assert rep.robustness is not None


def test_restart_discards_the_samples_of_another_design(tmp_path):
    out = tmp_path / "restarted"
    run_robustness(out, samples=2, seed=7, cases=("case1",), workers=1)
    again = run_robustness(out, samples=2, seed=8, cases=("case1",), workers=1, restart=True)
    assert again["counts"]["finished"] == 2  # nothing of seed 7 is taken for seed 8's samples
    want = design(load_space(), 2, seed=8)
    np.testing.assert_allclose(_table(out)["base_x [mm]"], want["base_x"])


def test_the_widened_space_covers_where_laparoscope_holders_stand():
    """Issue 33: either side of the port and beside it, any yaw, from below the table to the port's
    height, the mount tilted about both flange axes, bariatric scopes."""
    p = load_space().parameters
    assert p["base_y"][0] <= 0.0 and p["base_y"][1] >= 1100.0 and p["base_x"] == (-500.0, 500.0)
    assert p["base_yaw"] == (-180.0, 180.0) and p["base_z"][0] < 0.0 and p["base_z"][1] >= 297.0  # the trocar's z
    assert p["mount_tilt"] == p["mount_tilt_y"] == (-30.0, 30.0) and p["L_rod"][1] >= 550.0


@pytest.mark.parametrize("robot", ["ur5", "ur10", "panda", "xarm7"])
def test_the_widened_space_is_sampled_and_calibrated_on_every_bundled_arm(robot):
    """Samples of the widened space, each arm's design scene: the mount tilts about both axes as sampled,
    and the near side of the port (base y below the trocar's) calibrates to the stated initial conditions."""
    from rcmbench.robustness.pipeline import design_name
    from rcmbench.robustness.sample import calibrated

    space = load_space()
    name = design_name(space, robot)
    pts = design(space, 16, seed=3)
    scene, _ = apply(load_scene(resolve_scene_path(name, None)), pts.iloc[0].to_dict())
    assert scene.scope.mount.rpy[0] == pytest.approx(pts["mount_tilt"].iloc[0])
    assert scene.scope.mount.rpy[1] == pytest.approx(pts["mount_tilt_y"].iloc[0])
    near = {"base_x": -300.0, "base_y": 300.0, "base_z": 0.0, "base_yaw": 0.0, "mount_offset": 20.0,
            "mount_tilt": 0.0, "mount_tilt_y": 10.0, "L_rod": 500.0, "ik_branch": 0}
    found = []
    for yaw in (0.0, 90.0, 180.0, -90.0):  # the heading that lets this arm reach the port from the near side
        status, scene, _, res = calibrated(name, {**near, "base_yaw": yaw})
        found.append(status)
        if status == "scored":
            break
    assert "scored" in found, (robot, found)
    assert scene.robot.base.xyz[1] == 300.0 and scene.scope.L_rod == 500.0


def test_an_ik_branch_outside_the_joint_limits_is_counted_implausible_not_an_error():
    """On the xArm 7 a straight-down branch may lie outside the joint limits: before, validating its q0 raised
    and the sample was recorded as an error (97 of 200 trials of a best-setup search); it is implausible."""
    from rcmbench.robustness.sample import calibrated, run_sample, sample_spec

    point = {"base_x": 266.3, "base_y": 131.3, "base_z": 206.7, "base_yaw": -150.66, "mount_offset": 61.65,
             "mount_tilt": 10.58, "mount_tilt_y": 18.03, "L_rod": 301.9, "ik_branch": 3, "K_s": 0.937, "K_rcm": 9.6,
             "log10_W_u": -1.63, "joint_velocity": 58.1}
    assert calibrated("paper_design_xarm7", point)[0] == "implausible"
    rec = run_sample(sample_spec(0, point, 0, "paper_design_xarm7", ("case1",)))
    assert rec["status"] == "implausible" and rec["error"] is None
