"""`rcmbench reproduce` end to end: every file it promises, and one test per claim of the paper."""

import json
import os
import re

import pandas as pd
import pytest
from typer.testing import CliRunner

from rcmbench.cases import bundled_cases
from rcmbench.cli import app
from rcmbench.report.claims import CLAIM_IDS

# Claims this reproduction measures as not holding, each with the measured reason (see the report).
# xfail(strict=True): if one starts to hold, the suite says so and this list must be updated.
KNOWN_FAILING = {
    "C4.4": "QP 1 ends the helix early near the singularity it crosses in the paper scene (the best set-up of the "
            "widened space, 15 of 16 claims: C4.4 conflicts with C4.1 over it)",
}

RUN_METRICS = [
    "peak_abs_ercm_rx_mm", "peak_abs_ercm_ry_mm", "peak_abs_ercm_rz_mm", "final_abs_ercm_rx_mm", "final_abs_ercm_ry_mm",
    "final_abs_ercm_rz_mm", "rms_norm_ercm_mm", "peak_d_pivot_mm", "final_d_pivot_mm", "final_abs_feature_error_u_px",
    "convergence_time_s", "joint_motion_cost_rad2", "lambda_range", "min_sigma_min", "max_condition_number",
    "failure_t_s", "termination_reason", "fallback_steps",
]


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory):
    """One reproduction for the whole module, into a relative --out as `make reproduce` does."""
    work = tmp_path_factory.mktemp("work")
    cwd = os.getcwd()
    os.chdir(work)
    try:
        res = CliRunner().invoke(app, ["reproduce", "--out", "results"])
    finally:
        os.chdir(cwd)
    assert res.exit_code == 0, res.output
    return work / "results", res.output


@pytest.fixture(scope="session")
def claims(reproduction):
    return {c["id"]: c for c in json.loads((reproduction[0] / "claims.json").read_text())}


def test_index_lists_every_run_with_its_files(reproduction):
    out, _ = reproduction
    index = pd.read_csv(out / "index.csv")
    assert list(index.columns) == ["case", "run", "path", "rcm", "controller", "status"]
    from rcmbench.vfi_study import study_cases

    cases = [(c.id, n) for c in bundled_cases() for n in c.scenarios]
    vfi = [(c.id, n) for c in study_cases() for n in c.scenarios]  # the VFI study's runs, the dt study's too
    assert list(zip(index["case"], index["run"])) == cases + vfi
    md = (out / "report.md").read_text()
    for case, path in zip(index["case"], index["path"]):
        assert (out / path / "trace.parquet").exists()
        if case != "vfi":
            assert (out / path / "replay.html").stat().st_size > 10_000  # each case run's replay, linked from the report
            assert f"({path}/replay.html)" in md
        info = json.loads((out / path / "run.json").read_text())
        for key in RUN_METRICS:
            assert key in info["metrics"], key
    assert not index["status"].str.startswith("error").any()


def test_run_json_is_strict_json(reproduction):
    out, _ = reproduction
    for p in out.glob("*/*/run.json"):
        json.loads(p.read_text(), parse_constant=lambda c: pytest.fail(f"{p}: non-JSON constant {c}"))


def test_claims_json_has_every_claim_with_its_fields(claims):
    assert list(claims) == CLAIM_IDS
    for c in claims.values():
        assert set(c) == {"id", "claim", "paper", "measured", "criterion", "pass", "margin"}
        assert isinstance(c["pass"], bool) and c["measured"] and c["criterion"]
        assert (c["margin"] >= 0.0 if c["pass"] else c["margin"] <= 0.0), c  # the margin's sign is the verdict


EXPECTED_FIGURES = [
    "case1_rcm_error", "case1_features", "case1_rcm1_s_plane_snapshot_0s", "case1_rcm1_s_plane_snapshot_10s",
    "case2_rcm_error", "case2_features", "case2_rcm3_n2_snapshot_5s",
    "case3_rcm_error", "case3_features", "case4a_rcm_error", "case4a_features",
    "case4b_rcm_error", "case4b_features", "case4b_singularity",
    "case4b_pi1_snapshot_0s", "case4b_pi1_snapshot_44p2s", "case4b_pi1_snapshot_48s",
    "case5_rcm_error", "case5_features", "case5_lambda", "case5_joints",
    "case5_rcm2_n2_snapshot_0s", "case5_rcm2_n2_snapshot_5s", "case5_rcm2_n3_snapshot_5s",
]


@pytest.mark.parametrize("name", EXPECTED_FIGURES)
def test_every_figure_is_written_as_png_and_pdf(reproduction, name):
    out, _ = reproduction
    png, pdf = out / "figures" / f"{name}.png", out / "figures" / f"{name}.pdf"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_report_is_complete_and_the_html_self_contained(reproduction, claims):
    out, output = reproduction
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for cid in claims:
        assert f"| {cid} |" in md and f"<td class='nw'>{cid}</td>" in html  # an id never wraps
    assert "Case 1 u_c" in md and "residual" in md  # calibration residuals
    assert "Sensitivity to the unstated parameters" in md
    assert html.count("data:image/png;base64,") == len(EXPECTED_FIGURES)
    assert "http://" not in html and "https://" not in html and "src='figures" not in html
    assert "wall time" in output and "claims reproduced" in output
    links = re.findall(r"\]\(([^)]+\.png)\)", md)
    assert len(links) == len(EXPECTED_FIGURES)
    for link in re.findall(r"\]\(([^)]+)\)", md) + re.findall(r"href=\"([^\"]+)\"", html):
        assert (out / link).exists(), link  # every link relative to the report's folder, so it works from any install
    assert "<div class='wide'><table>" in html  # wide tables scroll inside the page instead of running past it


@pytest.mark.parametrize(
    "cid",
    [pytest.param(c, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILING[c])) if c in KNOWN_FAILING else c for c in CLAIM_IDS],
)
def test_claim(claims, cid):
    assert claims[cid]["pass"], claims[cid]["measured"]


def test_failing_claims_are_explained_in_the_report(reproduction, claims):
    md = (reproduction[0] / "report.md").read_text()
    for cid, c in claims.items():
        if not c["pass"]:
            assert f"**{cid} does not reproduce.**" in md


def test_flexible_scope_reproduction_adds_every_case_and_the_comparison(tmp_path):
    from rcmbench.reproduce import reproduce

    cases = [c for c in bundled_cases() if c.id in ("case4a", "case5")]
    rep = reproduce(tmp_path, cases=cases, replays=False, scope="flexible")
    index = pd.read_csv(tmp_path / "index.csv")
    flex = index[index["case"].str.endswith("_flexible")]
    assert set(flex["case"]) == {"case4a_flexible", "case5_flexible"}
    assert "ik" not in set(flex["controller"]) and len(flex) == 5 + 4
    md = (tmp_path / "report.md").read_text()
    assert "## Rigid vs flexible scope" in md and "arm motion taken over by the bending" in md
    assert "dropped: case4a/ik" in md
    for name in ("case4a_flexible_rcm_error.png", "case5_flexible_lambda.png", "case5_flexible_joints.png"):
        assert (tmp_path / "figures" / name).exists()
    m = rep.results[("case5_flexible", "rcm2_n3")].metrics
    assert m["peak_abs_bend_deg"] > 0.5 and m["arm_motion_cost_rad2"] < rep.results[("case5", "rcm2_n3")].metrics["arm_motion_cost_rad2"]


def test_reproduce_on_every_arm_writes_the_cross_robot_table(tmp_path):
    from rcmbench.cases import bundled_cases
    from rcmbench.reproduce import reproduce
    from rcmbench.robot_files import BUNDLED_ARMS

    cases = [c for c in bundled_cases() if c.id == "case5"]
    rep = reproduce(tmp_path / "all", cases=cases, replays=False, robot="all")
    assert list(rep.by_robot) == list(BUNDLED_ARMS)
    rows = json.loads((tmp_path / "all" / "claims_by_robot.json").read_text())
    assert {r["robot"] for r in rows} == set(BUNDLED_ARMS)
    c51 = {r["robot"]: r for r in rows if r["id"] == "C5.1"}
    assert all(r["pass"] for r in c51.values())  # RCM 2 with N_rcm = 3 holds lambda on every arm
    report = (tmp_path / "all" / "report.md").read_text()
    assert "## Across arms" in report and "Franka Emika Panda (panda)" in report
    for arm in ("ur10", "panda", "xarm7"):
        assert (tmp_path / "all" / f"case5_{arm}" / "rcm2_n2" / "trace.parquet").exists()
    panda = reproduce(tmp_path / "panda", cases=cases, replays=False, robot="panda")
    assert panda.robot == "panda" and "on the Franka Emika Panda" in (tmp_path / "panda" / "report.md").read_text()
    assert [c.passed for c in panda.claims] == [r["pass"] for r in rows if r["robot"] == "panda" and r["set_up"] == "ur5"]
    # each other arm at its own best set-up too (data/robustness/best_setups.toml), in the column beside it
    from rcmbench.cases import best_setups

    adopted = [a for a in ("ur10", "panda", "xarm7") if a in best_setups()]
    assert adopted == ["ur10", "panda", "xarm7"]
    assert list(rep.by_robot_best) == adopted and {r["robot"] for r in rows if r["set_up"] == "own best"} == set(adopted)
    assert "its best set-up" in report and "Claims reproduced at its own best set-up:" in report
    for arm in adopted:
        assert (tmp_path / "all" / f"case5_{arm}_best" / "rcm2_n2" / "trace.parquet").exists()


def test_the_flexible_scope_is_refused_on_an_arm_without_its_scene(tmp_path):
    from typer.testing import CliRunner

    from rcmbench.cli import app

    res = CliRunner().invoke(app, ["reproduce", "--robot", "panda", "--scope", "flexible", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and "paper_flexible" in res.output and not (tmp_path / "r").exists()


def test_the_progress_bar_counts_runs_and_ends_at_its_total(reproduction):
    """One tick per run, whatever its outcome (runs that stop early included), the VFI study's too."""
    from rcmbench.vfi_study import study_size

    _, output = reproduction
    n = sum(len(c.scenarios) for c in bundled_cases()) + study_size()
    assert f"{n}/{n} runs" in output
    assert "reproduce: report" in output  # the stages after the runs say what they do, on the same line (the last)


def test_a_damaged_robustness_table_is_refused_before_any_run(tmp_path, monkeypatch):
    """A claims_robustness.csv with wrong columns crashed reproduce after all its runs and wrote nothing: it is
    refused first (named with --robustness, exit 2) or skipped with one line (the default folder)."""
    import rcmbench.reproduce as rp

    rob = tmp_path / "robustness"
    rob.mkdir()
    (rob / "claims_robustness.csv").write_text("a,b\n1,2\n")
    (rob / "robustness.json").write_text("{}")
    res = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path / "out"), "--robustness", str(rob)])
    assert res.exit_code == 2 and "missing column(s) claim" in res.output, res.output
    assert not (tmp_path / "out").exists()

    (rob / "claims_robustness.csv").write_text(
        "claim,holds_fraction,ci95_low,ci95_high,samples,decisive_parameters\nC1.1,0.5,0.2,0.8,8,x\n")
    with pytest.raises(rp.RobustnessFolderError, match="robustness.json: needs the keys samples"):
        rp.read_robustness(rob)

    handed = {}

    def stop_before_the_runs(out, **kw):  # what reproduce is handed is what matters here
        handed.update(kw)
        raise SystemExit(0)

    monkeypatch.chdir(tmp_path)  # the default folder, robustness/, is the damaged one
    monkeypatch.setattr(rp, "reproduce", stop_before_the_runs)
    res = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path / "out2")])
    assert "skipped the robustness section" in res.output and handed["robustness"] is None, res.output
