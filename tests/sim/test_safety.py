"""The trocar watch: a run whose shaft leaves the trocar ends ``rcm_lost``, whatever the model."""

import numpy as np
import pandas as pd
import pytest

import rcmbench
from rcmbench.metrics import shaft_lambda_rows
from rcmbench.sweep.summary import failed, matrix_heatmaps, summarize
from tests.conftest import scenario_dict

# the target runs away along +y: every controller follows it until the connector reaches the trocar
AWAY_Y = {"kind": "line", "start": [-50.0, 525.0, 5.0], "end": [-50.0, 1200.0, 5.0]}


@pytest.mark.parametrize("controller", ["qp1", "qp2", "qp3", "pi1", "pi2"])
def test_a_shaft_pulled_out_of_the_trocar_ends_the_run_rcm_lost(controller):
    r = rcmbench.run(scenario_dict(controller=controller, trajectory=AWAY_Y))
    assert r.termination.reason == "rcm_lost"
    assert "connector" in r.termination.detail and "lambda_geo" in r.termination.detail
    lam, _ = shaft_lambda_rows(r.trace)
    assert lam[-1] <= 0.0 < lam[:-1].min()  # the trace keeps the step that lost it, and ends there
    assert r.termination.t == pytest.approx(r.trace["t"].iloc[-1])
    m = r.metrics
    assert not m["completed"] and not m["features_converged"] and m["lambda_geo_min"] <= 0.0
    assert m["failure_t_s"] == pytest.approx(r.termination.t)


def test_the_free_camera_baseline_is_never_reported_as_completed_with_the_shaft_out():
    r = rcmbench.run(scenario_dict(rcm={"model": "none"}, trajectory=AWAY_Y))
    lam, _ = shaft_lambda_rows(r.trace)
    assert r.termination.reason != "completed" or ((lam > 0) & (lam < 1)).all()


def test_d_pivot_grows_past_the_connector_instead_of_staying_small():
    r = rcmbench.run(scenario_dict(controller="qp1", trajectory=AWAY_Y))
    tr = r.trace.iloc[-1]
    p_b, p_tro = (np.array([tr[f"{p}_{a}"] for a in "xyz"]) for p in ("pb", "ptro"))
    assert tr["d_pivot"] == pytest.approx(np.linalg.norm(p_tro - p_b), rel=1e-9)  # distance to the end b, not the line


TOWARD_Y = {"kind": "line", "start": [-50.0, 525.0, 5.0], "end": [-50.0, 300.0, 5.0]}


@pytest.mark.parametrize("limit, value", [("max_pivot", 0.3), ("min_outside", 200.0), ("min_insertion", 160.0)])
def test_termination_limits_end_the_run_rcm_lost(limit, value):
    # the default scene: L_rod 450 mm, lambda0 0.66 (297 mm outside, 153 mm inside); along this line
    # the scope goes in (156 mm left outside) and d_pivot peaks at 0.45 mm
    base = rcmbench.run(scenario_dict(controller="qp1", trajectory=TOWARD_Y, T=4.0))
    assert base.termination.reason == "completed"
    r = rcmbench.run(scenario_dict(controller="qp1", trajectory=TOWARD_Y, T=4.0, termination={limit: value}))
    assert r.termination.reason == "rcm_lost" and f"termination.{limit}" in r.termination.detail
    lam, L_rod = shaft_lambda_rows(r.trace)
    if limit == "min_outside":
        assert lam[-1] * L_rod <= value < lam[:-1].min() * L_rod
    elif limit == "min_insertion":  # 153 mm inside from the start: the first step ends it
        assert len(r.trace) == 1 and (1 - lam[0]) * L_rod <= value
    else:
        assert r.trace["d_pivot"].iloc[-1] > value >= r.trace["d_pivot"].iloc[:-1].max()


def test_limits_that_leave_no_shaft_are_refused():
    with pytest.raises(rcmbench.ConfigError) as e:
        rcmbench.validate_scenario(scenario_dict(termination={"min_insertion": 300.0, "min_outside": 200.0}))
    assert "min_insertion" in str(e.value) and "L_rod" in str(e.value)


def test_summaries_and_heatmaps_count_rcm_lost_as_a_failure(tmp_path):
    df = pd.DataFrame({"motion": ["line", "line"], "pair": ["RCM 2 / qp1", "RCM 2 / pi1"],
                       "status": ["rcm_lost", "completed"], "peak_d_pivot_mm": [9.0, 0.3]})
    assert failed(df).tolist() == [True, False]
    s = summarize(df)
    assert s.set_index("pair").loc["RCM 2 / qp1", "failure_rate"] == 1.0
    assert matrix_heatmaps(df, tmp_path, ["line"])


def test_a_shaft_levered_past_a_trocar_ports_scale_ends_rcm_lost_by_default():
    """SPEC section 5: termination.max_pivot defaults to 10 mm. The helix under RCM 1 (rcm-plane) and PI 1,
    on the matrix's scene, levers the shaft past 10 mm; with no bound ("none") it goes on past it."""
    from rcmbench.config import DEFAULT_MAX_PIVOT_MM
    from rcmbench.motions import motion_scenario
    from rcmbench.variants import RCM_VARIANTS

    rcm = RCM_VARIANTS["RCM 1 (rcm-plane)"]
    r = rcmbench.run(motion_scenario("helix", rcm, "pi1"))
    assert DEFAULT_MAX_PIVOT_MM == 10.0
    assert r.termination.reason == "rcm_lost" and "termination.max_pivot 10 mm" in r.termination.detail
    assert r.trace["d_pivot"].iloc[-1] > 10.0 >= r.trace["d_pivot"].iloc[:-1].max()
    assert r.run_record()["scenario"]["termination"]["max_pivot"] == 10.0
    unbounded = rcmbench.run(motion_scenario("helix", rcm, "pi1", overrides={"termination": {"max_pivot": "none"}}))
    assert "max_pivot" not in unbounded.termination.detail and unbounded.metrics["peak_d_pivot_mm"] > 10.0
    assert unbounded.termination.t > r.termination.t  # it goes on past the bound (until the target is lost)


@pytest.mark.parametrize("value, ok", [("none", True), (None, True), (5.0, True), ("off", False), (0.0, False)])
def test_max_pivot_takes_a_distance_or_none(value, ok):
    d = scenario_dict(termination={"max_pivot": value})
    if ok:
        assert rcmbench.validate_scenario(d).termination.max_pivot == (None if value in ("none", None) else value)
    else:
        with pytest.raises(rcmbench.ConfigError, match="termination.max_pivot"):
            rcmbench.validate_scenario(d)
