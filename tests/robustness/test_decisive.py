"""Which parameters a design may call decisive: none below MIN_SCORED scored samples, none that a
parameter without effect could reach, and the one that decides when the design is large enough;
the CLI table and the report say so. Synthetic sample tables, no simulation."""

import re

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from rcmbench.report.claims import CLAIM_IDS
from rcmbench.robustness.space import PARAMETERS
from rcmbench.robustness.summary import (MIN_SCORED, _decisive, claims_rows, claims_table, figures, too_small,
                                         too_small_note)
from tests.report.figure_checks import small_texts

PARAMS = [f"{k} [{u}]" for k, u in PARAMETERS.items()]
DECIDER = "L_rod [mm]"


def _samples(n: int, seed: int = 0) -> pd.DataFrame:
    """n scored samples over the unit cube: C1.1 decided by L_rod (plus 10 % label noise), C1.2 a
    coin toss, C1.3 always held; the other claims not scored."""
    rng = np.random.default_rng(seed)
    df = pd.DataFrame(rng.random((n, len(PARAMS))), columns=PARAMS)
    df["sample"], df["status"] = [f"s{i:05d}" for i in range(n)], "scored"
    for cid in CLAIM_IDS:
        df[f"{cid} pass"] = np.nan
    flip = rng.random(n) < 0.1
    df["C1.1 pass"] = ((df[DECIDER] > 0.5) ^ flip).astype(float)
    df["C1.2 pass"] = (rng.random(n) < 0.5).astype(float)
    df["C1.3 pass"] = 1.0
    return df


def _row(claims: pd.DataFrame, cid: str) -> pd.Series:
    return claims.set_index("claim").loc[cid]


@pytest.mark.parametrize("n", [8, MIN_SCORED - 1])
def test_a_design_too_small_names_no_decisive_parameter(n):
    claims = claims_table(_samples(n))
    assert list(claims["claim"]) == ["C1.1", "C1.2", "C1.3"]
    for cid in claims["claim"]:
        assert _row(claims, cid)["decisive_parameters"] == too_small(n), cid
        assert not isinstance(_row(claims, cid)["decisive"], str) or _row(claims, cid)["decisive"] == ""
    assert f"at least {MIN_SCORED} needed" in too_small(n)
    assert too_small_note(claims).startswith("The design is too small")


def test_an_older_table_of_a_small_design_is_shown_without_decisive_parameters():
    """A claims_robustness.csv written before the rule listed parameters at any size; the rows the CLI
    and the report show do not."""
    claims = claims_table(_samples(8))
    claims["decisive_parameters"] = "base_x [mm] (S = 0.14); base_y [mm] (S = 0.14)"
    assert all(row[-1] == too_small(8) for row in claims_rows(claims))


def test_a_large_enough_design_names_only_the_parameter_that_decides():
    claims = claims_table(_samples(400))
    assert too_small_note(claims) == ""
    decided = _row(claims, "C1.1")
    assert decided["decisive"] == DECIDER
    assert decided["decisive_parameters"].startswith(f"{DECIDER} (S = ")
    assert decided[f"S {DECIDER} ci95_low"] > decided["S_no_effect_95"]  # the rule, read back from the table
    others = [p for p in PARAMS if p != DECIDER]
    assert all(decided[f"S {p} ci95_low"] <= decided["S_no_effect_95"] for p in others)
    assert all(decided[f"S {p} ci95_low"] <= decided[f"S {p}"] <= decided[f"S {p} ci95_high"] for p in PARAMS)
    assert _row(claims, "C1.2")["decisive_parameters"].startswith("none: every S's 95 % interval starts below")
    assert _row(claims, "C1.3")["decisive_parameters"] == "none: the claim held in every scored sample"


def test_parameters_without_effect_are_rarely_called_decisive():
    """Over 20 designs of 200 samples where pass/fail is a coin toss, 12 parameters each: the rule
    names at most one of the 240 (a 95 % interval above a 95 % null level is a strict test)."""
    named = sum(len(_decisive(_row(claims_table(_samples(200, seed)), "C1.2"))) for seed in range(20))
    assert named <= 1


def test_the_cli_table_says_the_design_is_too_small(tmp_path, monkeypatch):
    from rcmbench.cli import app

    claims = claims_table(_samples(8))
    monkeypatch.setattr("rcmbench.robustness.pipeline.run_robustness", lambda *a, **k: {
        "counts": {"finished": 8, "skipped": 0}, "statuses": {"scored": 8}, "claims": claims})
    res = CliRunner().invoke(app, ["robustness", "--samples", "8", "--out", str(tmp_path / "rob")])
    assert res.exit_code == 0, res.output
    text = " ".join(re.sub(r"[│┃]", " ", res.output).split())  # a cell may wrap within its column (80 columns)
    assert "The design is too small to name decisive parameters" in text
    assert text.count("none: design too small (8 scored samples") == 3 and "(S = " not in text
    assert f"scored on at least {MIN_SCORED} samples" in text  # the rule is printed


def test_the_report_says_the_design_is_too_small(tmp_path):
    from rcmbench.report.document import Document
    from rcmbench.reproduce import add_robustness

    doc = Document("t")
    meta = {"samples": 8, "seed": 0, "robot": "ur5", "cases": ["case1"], "space": "s", "statuses": {"scored": 8}}
    add_robustness(doc, {"meta": meta, "claims": claims_table(_samples(8)), "figure": None, "best": None})
    md = doc.markdown(tmp_path)
    assert "**The design is too small to name decisive parameters" in md
    assert md.count("none: design too small (8 scored samples") == 3 and "(S = " not in md
    assert f"scored on at least {MIN_SCORED} samples" in md


@pytest.mark.parametrize("n", [8, 400])
def test_the_sensitivity_figures_say_what_is_decisive(tmp_path, monkeypatch, n):
    figs = []
    monkeypatch.setattr("rcmbench.robustness.summary.save", lambda fig, path: figs.append((path.name, fig)) or [])
    df = _samples(n)
    figures(df, claims_table(df), tmp_path)
    drawn = dict(figs)
    assert set(drawn) == {"claims_hold_fraction", "claims_sensitivity", "claims_partial_dependence"}
    for name, fig in drawn.items():
        assert not small_texts(fig), (name, small_texts(fig)[:3])
    sens, pd_fig = drawn["claims_sensitivity"], drawn["claims_partial_dependence"]
    boxes = [p for p in sens.axes[0].patches if p.get_edgecolor()[:3] == (1.0, 0.0, 0.0)]
    title = sens.axes[0].get_title()
    labels = [ax.get_xlabel() for ax in pd_fig.axes]
    if n < MIN_SCORED:
        assert not boxes and "design too small" in title and "too small" in pd_fig._suptitle.get_text()
        assert all(lab.endswith(", not decisive") for lab in labels)
    else:
        assert len(boxes) == 1 and boxes[0].get_xy() == (PARAMS.index(DECIDER) - 0.5, -0.5)  # C1.1's row, L_rod's column
        assert labels[0].startswith(DECIDER) and labels[0].endswith(", decisive")


def test_claim_names_from_the_tables_are_drawn_as_typed(tmp_path, monkeypatch):
    """A claim named with ``$`` in a results folder's tables: the three figures save and draw it as typed."""
    from rcmbench.robustness import summary
    from tests.report.figure_checks import texts_showing

    hostile = r"C1.1 $x$ $\frac{$"
    df = _samples(60).rename(columns={"C1.1 pass": f"{hostile} pass"})
    claims = claims_table(_samples(60))
    claims["claim"] = claims["claim"].replace("C1.1", hostile)
    real_save, showing = summary.save, {}

    def keep(fig, path):
        showing[path.name] = texts_showing(fig, hostile)
        return real_save(fig, path)

    monkeypatch.setattr(summary, "save", keep)
    paths = figures(df, claims, tmp_path)
    assert len(paths) == 6 and all(p.stat().st_size for p in paths)
    assert all(showing.values()) and len(showing) == 3, showing


def test_the_figures_of_a_design_with_one_scored_sample_are_drawn(tmp_path):
    """A design with a single scored sample (a worker-fault test's four samples, three unscored) drew no figure:
    its equal-count bins had one edge; it crashed `rcmbench robustness` after all its runs."""
    df = _samples(1)
    paths = figures(df, claims_table(df), tmp_path)
    assert paths and all(p.stat().st_size > 0 for p in paths)
