"""End to end: the loop, the results format, failures, determinism."""

import json

import numpy as np
import pandas as pd
import pytest

import rcmbench
from rcmbench.config import DEFAULT_MAX_PIVOT_MM, validate_scenario
from rcmbench.metrics import shaft_lambda_rows
from rcmbench.registry import CONTROLLERS, RCM_MODELS
from rcmbench.sim.trace import trace_columns
from rcmbench.variants import PAPER_PAIRS, RCM_VARIANTS
from tests.conftest import LINE, scenario_dict

CONVERGED = {"u_px": 1.0, "v_px": 1.0, "s3_mm": 1.0, "alpha_deg": 0.5}


@pytest.mark.parametrize("label, controller, features", PAPER_PAIRS, ids=lambda x: str(x))
def test_every_paper_pair_servos_a_static_target_to_convergence(label, controller, features):
    r = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS[label], controller=controller, features=features))
    assert r.termination.reason == "completed"
    for key, tol in CONVERGED.items():
        k = f"final_abs_feature_error_{key}"
        if k in r.metrics:
            assert r.metrics[k] <= tol, (k, r.metrics[k])
    cfg = RCM_VARIANTS[label]
    if cfg.get("closed_loop") and (cfg["model"] == "rcm2" or cfg["n_rcm"] == 3):
        assert r.metrics["peak_d_pivot_mm"] <= 1.0
    if label == "RCM 3 (N_rcm=2)":
        # The paper's Case 2: the free axial row lets the model's point slide along the shaft,
        # so the feedback acts at the wrong place; d_pivot is not held to 1 mm (about 1.1 here).
        assert r.metrics["peak_abs_ercm_rz_mm"] > 20.0
        assert r.metrics["peak_d_pivot_mm"] <= 2.0


def _valid_variants():
    for label, cfg in RCM_VARIANTS.items():
        yield label, cfg
    yield "none", {"model": "none"}


REGISTRY_PAIRS = []
for _label, _cfg in _valid_variants():
    for _name in sorted(CONTROLLERS):
        try:
            validate_scenario(scenario_dict(rcm=_cfg, controller=_name))
        except rcmbench.ConfigError:
            continue
        REGISTRY_PAIRS.append((_label, _name))


def test_every_registered_model_and_controller_is_exercised():
    assert {RCM_VARIANTS.get(lbl, {"model": "none"})["model"] for lbl, _ in REGISTRY_PAIRS} == set(RCM_MODELS)
    assert {n for _, n in REGISTRY_PAIRS} == set(CONTROLLERS)


@pytest.mark.parametrize("label, controller", REGISTRY_PAIRS)
def test_every_valid_pair_runs_the_line_and_records_its_outcome(label, controller):
    cfg = RCM_VARIANTS.get(label, {"model": "none"})
    r = rcmbench.run(scenario_dict(rcm=cfg, controller=controller, trajectory=LINE))
    assert r.termination.reason in ("completed", "rcm_lost", "target_lost", "non_finite", "solver_breakdown",
                                    "target_behind_camera")
    assert list(r.trace.columns) == trace_columns(6, 4)
    assert len(r.trace) == r.metrics["steps"] >= 1
    assert np.isfinite(r.trace["d_pivot"]).all()
    lam_geo, _ = shaft_lambda_rows(r.trace)
    d, bound = r.trace["d_pivot"].to_numpy(), DEFAULT_MAX_PIVOT_MM
    inside = (lam_geo > 0.0) & (lam_geo < 1.0) & (d <= bound)
    if r.termination.reason == "rcm_lost":  # the step that lost it (off the shaft, or levered past 10 mm) is the last
        assert not inside[-1] and inside[:-1].all()
    else:  # never a run with the trocar off the shaft or the shaft levered past the bound
        assert inside.all()


def test_free_camera_baseline_loses_the_pivot_that_rcm2_keeps():
    free = rcmbench.run(scenario_dict(rcm={"model": "none"}, trajectory=LINE))
    held = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS["RCM 2"], trajectory=LINE))
    assert free.metrics["peak_d_pivot_mm"] > 10 * held.metrics["peak_d_pivot_mm"]


def test_trace_has_exactly_the_spec_columns_and_units():
    r = rcmbench.run(scenario_dict(trajectory=LINE, T=1.0))
    cols = list(r.trace.columns)
    assert cols[:2] == ["k", "t"] and cols[-4:] == ["visible", "solver_ok", "solve_us", "sigma_min"]
    assert cols == trace_columns(6, 4)
    t = r.trace
    np.testing.assert_allclose(t["t"], (t["k"] - 1) * 0.1)
    assert len(t) == 11  # K = T/dt + 1
    np.testing.assert_allclose(t[["ptar_x", "ptar_y", "ptar_z"]].iloc[0], [-50.0, 525.0, 5.0])  # mm
    np.testing.assert_allclose(t[["ptar_x", "ptar_y", "ptar_z"]].iloc[-1], [50.0, 525.0, 5.0])  # p_K at t = T
    assert t["dlam"].isna().all()  # not RCM 3
    # integration u_{k+1} = u_k + u_dot_k dt
    q = t[[f"q{i}" for i in range(1, 7)]].to_numpy()
    dq = t[[f"dq{i}" for i in range(1, 7)]].to_numpy()
    np.testing.assert_allclose(q[1:], q[:-1] + 0.1 * dq[:-1], atol=1e-15)
    # e = p_tro - p_rcm, in {s} and rotated into {rcm}
    e = t[["ptro_x", "ptro_y", "ptro_z"]].to_numpy() - t[["prcm_x", "prcm_y", "prcm_z"]].to_numpy()
    np.testing.assert_allclose(e, t[["ercm_x", "ercm_y", "ercm_z"]].to_numpy(), atol=1e-9)
    R = t[[f"Rc_{i}{j}" for i in range(1, 4) for j in range(1, 4)]].to_numpy().reshape(-1, 3, 3)
    np.testing.assert_allclose(np.einsum("kji,kj->ki", R, e), t[["ercm_rx", "ercm_ry", "ercm_rz"]], atol=1e-9)


def test_rcm3_logs_lambda_and_its_rate():
    r = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS["RCM 3"], features="2dof", T=2.0))
    lam, dlam = r.trace["lam"].to_numpy(), r.trace["dlam"].to_numpy()
    np.testing.assert_allclose(lam[1:], lam[:-1] + 0.1 * dlam[:-1], atol=1e-15)


def test_result_writes_parquet_and_run_json(tmp_path):
    r = rcmbench.run(scenario_dict(trajectory=LINE, T=1.0))
    out = r.write(tmp_path / "run")
    back = pd.read_parquet(out / "trace.parquet")
    pd.testing.assert_frame_equal(back, r.trace)
    info = json.loads((out / "run.json").read_text())
    for key in ("case", "run", "rcm", "controller", "features", "dt", "T", "camera", "scene", "metrics", "termination", "versions"):
        assert key in info
    assert set(info["rcm"]) == {"model", "plane", "n_rcm", "closed_loop", "const_lambda"}
    assert {"name", "gains", "weights"} <= set(info["controller"])
    assert set(info["camera"]) == {"width", "height", "fx", "fy", "cx", "cy"}
    assert info["termination"]["reason"] == "completed" and info["termination"]["t"] == pytest.approx(1.0)


def test_a_run_json_holds_the_whole_scenario_and_running_it_again_gives_the_same_trace(tmp_path):
    """Perturbations, termination limits and the posture gain are in run.json (``scenario``), so a run
    folder alone reproduces its run; the units name every feature column."""
    d = scenario_dict(trajectory=LINE, T=1.0, controller="qp1", perturbation={"image_noise_px": 2.0, "trocar_error_mm": 1.0},
                      termination={"max_pivot": 3.0})
    d["controller"]["posture_gain"] = 0.5
    first = rcmbench.run(d)
    info = json.loads((first.write(tmp_path / "run") / "run.json").read_text())
    sc = info["scenario"]
    assert sc["perturbation"]["image_noise_px"] == 2.0 and sc["perturbation"]["trocar_error_mm"] == 1.0
    assert sc["termination"]["max_pivot"] == 3.0 and sc["controller"]["posture_gain"] == 0.5
    again = rcmbench.run(sc).trace
    pd.testing.assert_frame_equal(again.drop(columns="solve_us"), first.trace.drop(columns="solve_us"), check_exact=True)
    assert info["units"]["feature columns"] == {"s1": "u_c [px]", "s2": "v_c [px]", "s3": "s3 [mm]", "s4": "alpha [deg]"}


def test_every_trace_column_has_its_unit_in_run_json_and_in_the_parquet_file(tmp_path):
    import pyarrow.parquet as pq

    r = rcmbench.run(scenario_dict(features="2dof", T=0.5))
    out = r.write(tmp_path / "run")
    in_file = json.loads(pq.read_schema(out / "trace.parquet").metadata[b"rcmbench.units"])
    assert in_file == json.loads((out / "run.json").read_text())["units"]["columns"]
    assert list(in_file) == list(r.trace.columns)
    expected = {"t": "s", "q1": "rad", "dq6": "rad/s", "s1": "px", "sd2": "px", "d_pivot": "mm", "ercm_rz": "mm",
                "img4_v": "px", "Rc_33": "1", "solve_us": "us", "dlam": "1/s"}
    assert {c: in_file[c] for c in expected} == expected
    pd.testing.assert_frame_equal(pd.read_parquet(out / "trace.parquet"), r.trace)  # pandas reads it as before


def test_same_scenario_twice_gives_identical_traces():
    d = scenario_dict(rcm=RCM_VARIANTS["RCM 3"], controller="qp3", trajectory=LINE)
    a, b = rcmbench.run(d).trace, rcmbench.run(d).trace
    wall_clock = ["solve_us"]
    pd.testing.assert_frame_equal(a.drop(columns=wall_clock), b.drop(columns=wall_clock), check_exact=True)


def test_target_leaving_the_view_stops_the_run_with_its_reason():
    outside = {"kind": "static", "position": [300.0, 525.0, 5.0]}  # in front of the camera, off the image
    # (no lateral bound: chasing a target off the image levers the shaft past 10 mm within 0.2 s)
    r = rcmbench.run(scenario_dict(trajectory=outside, T=10.0, termination={"max_lost_steps": 3, "max_pivot": "none"}))
    assert r.termination.reason == "target_lost"
    assert r.termination.t == pytest.approx(0.2)
    assert r.metrics["completed"] is False
    assert (~r.trace["visible"]).sum() == 3


def test_non_finite_command_stops_the_run_instead_of_raising(monkeypatch):
    """A command that turns NaN at the fourth step (a controller's ``result``, outside its law's
    contract) ends the run as ``non_finite``, naming the entries."""
    from rcmbench.control.pseudoinverse import StackedPseudoinverse
    from rcmbench.registry import CONTROLLERS

    calls = {"n": 0}

    class Poisoned(StackedPseudoinverse):
        def result(self, *law_output):
            calls["n"] += 1
            res = super().result(*law_output)
            if calls["n"] == 4:
                res.u_dot = res.u_dot * np.nan
            return res

    monkeypatch.setitem(CONTROLLERS, "pi1", Poisoned)
    r = rcmbench.run(scenario_dict(controller="pi1", trajectory=LINE))
    assert r.termination.reason == "non_finite"
    assert r.termination.t == pytest.approx(0.3)
    assert len(r.trace) == 4
    assert r.termination.detail.startswith("non-finite u_dot[0], u_dot[1]")  # says which entries


def test_a_feature_set_giving_nan_ends_the_run_naming_that_feature():
    from rcmbench.registry import FEATURE_SETS
    from rcmbench.vision.features import Features4Dof, polygon_feature_set

    def no_alpha(Xc, uv, s_prev, params, cJ_c):
        s, J_s, J_t = polygon_feature_set(Xc, uv, s_prev, params, cJ_c)
        s = s.copy()
        s[3] = np.nan
        return s, J_s, J_t

    class NoAlpha(Features4Dof):
        features = staticmethod(no_alpha)

    FEATURE_SETS["no_alpha"] = NoAlpha
    try:
        r = rcmbench.run(scenario_dict(features="no_alpha", T=1.0))
    finally:
        del FEATURE_SETS["no_alpha"]
    assert r.termination.reason == "plugin_error"  # a plug-in's (this module's) part: sim/plugin_guard.py
    d = r.termination.detail
    assert d.startswith("feature set 'no_alpha' (tests.sim.test_simulation.") and \
        "NoAlpha) features returned non-finite s: alpha; expected a tuple (s: 4 finite floats" in d, d


def test_qp_fallback_steps_are_flagged_in_the_trace():
    r = rcmbench.run(scenario_dict(trajectory=LINE, T=2.0, limits={"joint_velocity": 0.5}))
    assert r.metrics["fallback_steps"] > 0
    assert (~r.trace["solver_ok"]).sum() == r.metrics["fallback_steps"]
    dq = r.trace[[f"dq{i}" for i in range(1, 7)]].abs().to_numpy()
    assert dq.max() <= np.radians(0.5) + 1e-9


def test_joint_position_limits_hold_through_dt():
    sc = scenario_dict(trajectory=LINE, T=3.0)
    q0 = sc["scene"]["robot"]["q0"]
    sc["scene"]["robot"]["joint_lower"] = [q - 2.0 for q in q0]  # [deg] a 2-degree band
    sc["scene"]["robot"]["joint_upper"] = [q + 2.0 for q in q0]
    r = rcmbench.run(sc)
    q = np.degrees(r.trace[[f"q{i}" for i in range(1, 7)]].to_numpy())
    assert np.all(q >= np.array(q0) - 2.0 - 1e-7) and np.all(q <= np.array(q0) + 2.0 + 1e-7)
