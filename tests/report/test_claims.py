"""Each claim's margin agrees with its verdict, whatever the numbers (hypothesis over run metrics)."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcmbench.report.claims import CLAIM_IDS, RunView, any_of, at_least, at_most, evaluate_claims, every

RUNS = {
    "case1": ("rcm1_s_plane", "rcm1_rcm_plane"), "case2": ("rcm3_n2", "rcm3_n3"),
    "case3": ("rcm1", "rcm2_open", "rcm3_open", "rcm2_closed", "rcm3_closed"),
    "case4a": ("ik", "pi1", "pi2", "qp1", "qp2", "qp3"), "case4b": ("pi1", "ik", "qp1"),
    "case5": ("rcm2_n2", "rcm2_n3", "rcm3_free", "rcm3_const"),
}
# numbers spread around every threshold of SPEC section 8 (1 mm, 0.05 mm, 20 mm, 5 mm, 0.005, ...)
size = st.one_of(st.sampled_from([0.0, 0.005, 0.05, 1.0, 2.0, 5.0, 20.0]), st.floats(0.0, 60.0), st.floats(0.0, 0.1))


@st.composite
def run_view(draw):
    m = {f"peak_abs_ercm_r{a}_mm": draw(size) for a in "xyz"}
    m["final_norm_ercm_mm"], m["peak_norm_ercm_mm"], m["peak_d_pivot_mm"] = draw(size), draw(size), draw(size)
    reason = draw(st.sampled_from(["completed", "rcm_lost", "target_lost"]))
    m.update(termination_reason=reason, completed=reason == "completed", termination_t_s=draw(st.floats(0.0, 60.0)),
             always_visible=draw(st.booleans()), fallback_steps=0, joint_motion_cost_rad2=draw(size),
             final_abs_feature_error_u_px=1.0)
    margin = draw(st.one_of(st.just(0.0), st.floats(-1.0, 1.0)))
    m["features_convergence_margin"], m["features_converged"] = margin, bool(margin >= 0.0)
    lam0, lam_t = draw(st.floats(0.5, 0.9)), draw(st.floats(0.5, 0.9))
    m.update(lambda_initial=lam0, lambda_final=lam_t, lambda_range=draw(size))
    t = np.linspace(0.0, 60.0, 13)
    trace = pd.DataFrame({"t": t, "d_pivot": [draw(size) for _ in t], "visible": [draw(st.booleans()) for _ in t]})
    return RunView(m, trace)


@st.composite
def all_runs(draw):
    return {(case, name): draw(run_view()) for case, names in RUNS.items() for name in names}


@settings(max_examples=80, deadline=None)
@given(all_runs())
def test_every_claims_margin_has_the_sign_of_its_verdict(runs):
    claims = evaluate_claims(runs)
    assert [c.id for c in claims] == CLAIM_IDS
    for c in claims:
        assert np.isfinite(c.margin), c
        assert (c.margin >= 0.0) if c.passed else (c.margin <= 0.0), (c.id, c.passed, c.margin, c.measured)


def test_a_missing_run_fails_with_a_negative_margin():
    claims = evaluate_claims({})
    assert all(not c.passed and c.margin < 0 for c in claims)


@pytest.mark.parametrize("x, t, expected", [(0.961, 1.0, 0.039), (2.0, 1.0, -1.0), (0.0, 0.05, 1.0)])
def test_at_most_is_relative_to_the_threshold(x, t, expected):
    assert at_most(x, t) == pytest.approx(expected)
    assert at_least(t + (t - x), t) == pytest.approx(expected)


def test_and_takes_the_smallest_or_the_largest_and_an_undefined_number_fails():
    assert every(0.2, -0.1, 0.5) == -0.1 and any_of(-0.3, 0.4) == 0.4
    assert every(0.5, float("nan")) == -1.0 and any_of(float("nan"), -0.5) == -0.5
