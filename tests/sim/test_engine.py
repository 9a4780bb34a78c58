"""The C++ step engine (cpp/, ``rcmbench._engine``) against the numba step, pair by pair: the same
trace within stated physical tolerances, the same ending, the same fallbacks. (The migration's green
step: the numba path stays until the engine reproduces every bundled pair; docs/performance.md.)"""

import numpy as np
import pytest

from rcmbench.config import load_scene, resolve_scene_path, validate_scenario
from rcmbench.registry import CONTROLLERS
from rcmbench.sim.engine_parts import ENGINE_FEATURES, ENGINE_LAWS, ENGINE_RCM
from rcmbench.sim.engine_step import EnginePlan
from rcmbench.sim.simulator import Simulation
from rcmbench.sim.trace import trace_columns
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import LINE, scenario_dict, valid_pairs

# Round-off between Eigen's SVD and products and LAPACK's and BLAS's, integrated over a run. Measured
# over every case below: at most 4.4e-7 in the runs whose QPs switch active sets (the VFI with QP 2 and
# QP 3; QP 3 on the flexible scope and on the Panda), under 1e-10 in every other. A difference past
# 1e-6 (mm, px, rad, deg) is a different step, not round-off.
ATOL, RTOL = 1e-6, 1e-9


def _assert_same(d):
    sc = validate_scenario(d)
    a, b = Simulation(sc, engine="numba"), Simulation(sc, engine="cpp")
    assert isinstance(b.plan, EnginePlan)
    (ta, xa, ra), (tb, xb, rb) = a.run(), b.run()
    fa, fb = ta.frame().drop(columns="solve_us"), tb.frame().drop(columns="solve_us")
    assert list(fa.columns) == list(fb.columns) and len(fa) == len(fb)
    np.testing.assert_allclose(fb.to_numpy(dtype=float), fa.to_numpy(dtype=float), rtol=RTOL, atol=ATOL)
    assert (xa.reason, xa.detail) == (xb.reason, xb.detail) and xa.t == pytest.approx(xb.t)
    assert ra.fallback_steps == rb.fallback_steps
    np.testing.assert_allclose(rb.sigma_max, ra.sigma_max, rtol=1e-9)


@pytest.mark.parametrize("label, name", valid_pairs(sorted(ENGINE_LAWS & set(CONTROLLERS))))
def test_every_bundled_pair_gives_the_numba_steps_trace(label, name):
    _assert_same(scenario_dict(rcm=RCM_VARIANTS[label], controller=name, trajectory=LINE, T=3.0))


WAYPOINTS = {"kind": "waypoints", "times": [0.0, 1.0, 3.0], "interpolation": "pchip",
             "positions": [[-50.0, 525.0, 5.0], [-20.0, 530.0, 8.0], [10.0, 520.0, 5.0]]}


@pytest.mark.parametrize("over", [
    {"features": {"set": "2dof"}},
    {"features": {"set": "4dof", "depth": "s3"}, "trajectory": LINE},
    {"features": {"set": "4dof", "depth": "desired"}, "trajectory": LINE},
    {"perturbation": {"image_noise_px": 0.5, "depth_bias": 1.2, "focal_error_pct": 5.0, "trocar_error_mm": 1.0}},
    {"perturbation": {"velocity_limit_scale": 0.2}},
    {"perturbation": {"latency_steps": 2}},
    {"posture_gain": 0.5},
    {"trajectory": WAYPOINTS},
    {"trajectory": {"kind": "helix", "center": [-50.0, 500.0, 5.0], "radius": 25.0, "rise": 5.0}},
    {"trajectory": {"kind": "figure8", "center": [-50.0, 525.0, 5.0], "a": 20.0, "b": 10.0}},
    {"trajectory": LINE, "features": {"set": "4dof", "step": {"time": 1.5, "desired": [330.0, 250.0, 100.0, 10.0]}}},
    {"trajectory": {"kind": "static", "position": [-50.0, 525.0, 900.0]}},  # behind the camera
], ids=["2dof", "depth_s3", "depth_desired", "perturbed", "slow", "latency", "posture", "waypoints", "helix",
        "figure8", "feature_step", "behind"])
def test_options_paths_and_perturbations_give_the_numba_steps_trace(over):
    over = dict(over)
    gain = over.pop("posture_gain", None)
    d = scenario_dict(T=3.0, **over)
    if gain is not None:
        d["controller"]["posture_gain"] = gain
    _assert_same(d)


@pytest.mark.parametrize("scene, locked", [("paper_flexible", False), ("paper_flexible", True), ("paper_panda", False)])
@pytest.mark.parametrize("controller", ["qp1", "qp3", "pi2"])
def test_flexible_scopes_and_other_arms_give_the_numba_steps_trace(scene, locked, controller):
    s = load_scene(resolve_scene_path(scene, None)).model_dump(mode="json")
    s["scope"]["bending_locked"] = locked
    _assert_same(scenario_dict(scene=s, controller=controller, trajectory=LINE, T=2.0))


def test_the_engines_trace_columns_are_the_trace_format():
    from rcmbench import _engine

    for nt, nf in ((6, 4), (7, 2), (9, 3)):
        assert _engine.trace_columns(nt, nf) == trace_columns(nt, nf)


def test_the_engine_has_every_bundled_part_and_no_other():
    from rcmbench.registry import FEATURE_SETS, RCM_MODELS

    assert ENGINE_RCM == set(RCM_MODELS.bundled)
    assert ENGINE_LAWS == set(CONTROLLERS.bundled)
    assert ENGINE_FEATURES == set(FEATURE_SETS.bundled)


@pytest.mark.parametrize("what, name", [("rcm_model", "rcm9"), ("law", "qp9"), ("feature_set", "5dof")])
def test_an_unknown_part_is_refused_by_name(what, name):
    from rcmbench import _engine

    args = {"rcm_model": (name, _engine.RcmOptions()), "law": (name,), "feature_set": (name, _engine.PolygonOptions())}
    bundled = ", ".join(getattr(_engine, f"{what}_names")())
    with pytest.raises(ValueError, match=f"unknown .*'{name}'; bundled: {bundled}$"):
        getattr(_engine, what)(*args[what])
