"""The one step path: compiled per pair, or run by Python around its parts, with the same results."""

from types import FunctionType

import numpy as np
import pytest

from rcmbench.config import validate_scenario
from rcmbench.control.fallback import deferred_form
from rcmbench.control.laws import LAWS
from rcmbench.control.rows import form_for
from rcmbench.jit import Kernel, _names
from rcmbench.rcm.kernels import TERMS
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import LINE, scenario_dict, valid_pairs


def _runs(d):
    a = Simulation(validate_scenario(d))
    b = Simulation(validate_scenario(d), compiled=False)
    compiled = all(isinstance(f, Kernel) for f in (type(a.rcm).terms, type(a.controller).law, type(a.features).features))
    assert isinstance(a.plan.kernel, FunctionType) is not compiled and isinstance(b.plan.kernel, FunctionType)
    (ta, xa, ra), (tb, xb, rb) = a.run(), b.run()
    return ta, xa, ra, tb, xb, rb


def _assert_same(d):
    ta, xa, ra, tb, xb, rb = _runs(d)
    fa, fb = ta.frame().drop(columns="solve_us"), tb.frame().drop(columns="solve_us")
    assert list(fa.columns) == list(fb.columns) and len(fa) == len(fb)
    # the same kernels either way: round-off at most (1e-9 in mm, rad, deg; px columns are ~1e2)
    np.testing.assert_allclose(fa.to_numpy(dtype=float), fb.to_numpy(dtype=float), rtol=1e-11, atol=1e-9)
    assert (xa.reason, xa.t, xa.detail) == (xb.reason, xb.t, xb.detail)
    assert ra.fallback_steps == rb.fallback_steps
    np.testing.assert_allclose(ra.sigma_max, rb.sigma_max, rtol=1e-9)


@pytest.mark.parametrize("label, name", valid_pairs())
def test_every_pair_gives_the_same_trace_compiled_or_not(label, name):
    _assert_same(scenario_dict(rcm=RCM_VARIANTS[label], controller=name, trajectory=LINE, T=3.0))


@pytest.mark.parametrize("over", [
    {"features": {"set": "2dof"}},
    {"features": {"set": "4dof", "depth": "s3"}},
    {"features": {"set": "4dof", "depth": "desired"}},
    {"perturbation": {"image_noise_px": 0.5, "depth_bias": 1.2, "focal_error_pct": 5.0, "trocar_error_mm": 1.0}},
    {"perturbation": {"velocity_limit_scale": 0.2}},
])
def test_options_and_perturbations_give_the_same_trace_compiled_or_not(over):
    over = dict(over)
    _assert_same(_scenario(over.pop("features", "4dof"), over))


WAYPOINTS = {"kind": "waypoints", "times": [0.0, 1.0, 3.0], "interpolation": "pchip",
             "positions": [[-50.0, 525.0, 5.0], [-20.0, 530.0, 8.0], [10.0, 520.0, 5.0]]}
HELIX = {"kind": "helix", "center": [-50.0, 500.0, 5.0], "radius": 25.0, "rise": 5.0}
EIGHT = {"kind": "figure8", "center": [-50.0, 525.0, 5.0], "a": 20.0, "b": 10.0}


@pytest.mark.parametrize("over", [
    {"trajectory": WAYPOINTS},  # evaluated in Python, passed to the kernel
    {"trajectory": HELIX},
    {"trajectory": EIGHT},
    {"trajectory": LINE, "features": {"set": "4dof", "step": {"time": 1.5, "desired": [330.0, 250.0, 100.0, 10.0]}}},
])
def test_paths_and_a_feature_step_give_the_same_trace_compiled_or_not(over):
    over = dict(over)
    _assert_same(scenario_dict(features=over.pop("features", "4dof"), T=3.0, **over))


def _scenario(feats, over):
    d = scenario_dict(features=feats, T=3.0, **over)
    if d["features"]["set"] == "4dof":
        d["trajectory"] = LINE
    return d


def test_a_target_behind_the_camera_ends_the_run_alike_compiled_or_not():
    d = scenario_dict(trajectory={"kind": "static", "position": [-50.0, 525.0, 900.0]}, T=1.0)
    ta, xa, _, tb, xb, _ = _runs(d)
    assert xa.reason == xb.reason == "target_behind_camera"
    np.testing.assert_allclose(ta.frame().drop(columns="solve_us").to_numpy(float),
                               tb.frame().drop(columns="solve_us").to_numpy(float), rtol=1e-11, atol=1e-9)


def test_step_objects_agree_compiled_or_not():
    d = scenario_dict(rcm=RCM_VARIANTS["RCM 3"], controller="qp3", trajectory=LINE)
    a, b = Simulation(validate_scenario(d)), Simulation(validate_scenario(d), compiled=False)
    u = a.u0 + 0.01
    sa, sb = a.control_step(u, 0.5, None), b.control_step(u, 0.5, None)
    close = dict(rtol=1e-12, atol=1e-12)
    for f in ("s", "uv", "J_t", "p_tar", "verts", "Xc"):
        np.testing.assert_allclose(getattr(sa, f), getattr(sb, f), **close)
    for f in ("p_b", "p_e", "p_c", "R", "R_c", "bJ_b", "eJ_e", "cJ_c", "J_b", "J_e", "q"):
        np.testing.assert_allclose(getattr(sa.kin, f), getattr(sb.kin, f), **close)
    for f in ("J", "v_des", "p_rcm", "lam"):
        np.testing.assert_allclose(getattr(sa.terms, f), getattr(sb.terms, f), **close)
    for f in ("J_t", "sdot_des", "J_rcm", "v_rcm_des", "lb", "ub", "J_s", "bJ_b"):
        np.testing.assert_allclose(getattr(sa.problem, f), getattr(sb.problem, f), **close)
    np.testing.assert_allclose(sa.result.u_dot, sb.result.u_dot, **close)
    assert (sa.result.status, sa.result.note, sa.visible) == (sb.result.status, sb.result.note, sb.visible)


def test_step_objects_match_the_parts_called_one_by_one():
    """The step's kinematics, RCM terms and features are the parts' own results at that state."""
    sim = Simulation(validate_scenario(scenario_dict(trajectory=LINE)))
    u = sim.u0 + 0.01
    st = sim.control_step(u, 0.5, None)
    kin = sim.robot.kinematics(u[: sim.robot.nq])
    terms = sim.rcm.evaluate(kin, u[sim.robot.nq :])
    np.testing.assert_allclose(st.terms.J, terms.J, atol=1e-15)
    np.testing.assert_allclose(st.kin.cJ_c, kin.cJ_c, atol=1e-15)
    Xc, uv, behind, visible = sim.camera.view(sim.target.vertices(0.5), kin.p_c, kin.R_c)
    s, J_s, J_t = sim.features.evaluate_task(Xc, uv, None, kin.cJ_c)
    np.testing.assert_allclose(st.s, s, atol=1e-12)
    np.testing.assert_allclose(st.problem.J_s, J_s, atol=1e-12)
    problem = st.problem
    assert not problem.J_t.flags.c_contiguous  # numpy's fancy indexing of the active columns
    res = sim.controller.solve(problem)
    np.testing.assert_allclose(st.result.u_dot, res.u_dot, atol=1e-12)
    # solve passes the step's array types (writeable, C-ordered): the law compiled inside the step serves
    arrays = [a for sig in sim.controller.law.dispatcher.signatures for a in sig if hasattr(a, "layout")]
    assert arrays and all(a.layout == "C" and a.mutable for a in arrays)


def test_every_registered_model_and_controller_has_a_compiled_kernel():
    from rcmbench.sim.step import _part_key

    assert {_part_key(RCM_MODELS[k].terms, TERMS) for k in RCM_MODELS.bundled} == set(TERMS)
    composed = {_part_key(f, LAWS) for k in CONTROLLERS.bundled for rows in (False, True)
                for f in (form_for(CONTROLLERS[k].law, rows), deferred_form(form_for(CONTROLLERS[k].law, rows)))}
    assert composed == set(LAWS)


@pytest.mark.parametrize("model", ["rcm2", "vfi"])
@pytest.mark.parametrize("name", ["qp1", "qp2", "qp3"])
def test_a_pairs_step_composes_only_the_laws_form_for_its_rows(model, name):
    """The QPs' laws come in two forms; the step takes the one its model's rows need (the other is
    not compiled into it), and the joined law (what ``solve`` calls) gives that form's command."""
    from rcmbench.sim.step import step_keys, step_parts

    rows = RCM_MODELS[model].inequality
    law = CONTROLLERS[name].law
    keys = step_keys(step_parts(RCM_MODELS[model], CONTROLLERS[name], FEATURE_SETS["4dof"]))
    assert keys[1] == f"{name}_{'inequality' if rows else 'equality'}_law"
    other = law.forms[not rows]
    assert other.py_func.__name__ not in _names(LAWS[keys[1]].py_func.__code__)
    d = scenario_dict(rcm=RCM_VARIANTS["RCM 4 (VFI, 1 mm)" if rows else "RCM 2"], controller=name, T=0.5)
    sim = Simulation(validate_scenario(d))
    st = sim.control_step(sim.u0.copy(), 0.1, None)
    p = st.problem
    assert p.rcm_inequality == rows
    np.testing.assert_array_equal(sim.controller.solve(p).u_dot, st.result.u_dot)


@pytest.mark.parametrize("kind", ["latency", "flexible", "flexible_locked"])
def test_flexible_scopes_and_latency_take_the_compiled_step(kind):
    from rcmbench.config import load_scene, resolve_scene_path

    flex = load_scene(resolve_scene_path("paper_flexible", None)).model_dump(mode="json")
    if kind == "flexible_locked":
        flex["scope"]["bending_locked"] = True
    d = scenario_dict(perturbation={"latency_steps": 2}, T=2.0) if kind == "latency" else scenario_dict(scene=flex, T=2.0)
    sim = Simulation(validate_scenario(d))
    assert not isinstance(sim.plan.kernel, FunctionType)
    _assert_same(d)


def _still_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """A law in plain numpy: stand still."""
    return np.zeros(W_u.size), 0, -1, 0


def test_a_controller_with_a_plain_python_law_runs_through_the_same_step(monkeypatch):
    from rcmbench.control.pseudoinverse import StackedPseudoinverse

    class Still(StackedPseudoinverse):
        law = staticmethod(_still_law)

        def result(self, u, flag, code, fb_flag):
            from rcmbench.control.base import ControlResult

            return ControlResult(u)

    monkeypatch.setitem(CONTROLLERS, "pi1", Still)
    sim = Simulation(validate_scenario(scenario_dict(controller="pi1", T=0.5)))
    assert isinstance(sim.plan.kernel, FunctionType)
    buf, term, _ = sim.run()
    assert term.reason == "completed" and np.all(buf.frame()["dq1"] == 0.0)
    assert np.isfinite(buf.frame()["sigma_min"]).all()


@pytest.mark.parametrize("kind, attr", [("controller", "law"), ("RCM model", "terms"), ("RCM model", "row_function"),
                                        ("feature set", "features"), ("feature set", "defaults")])
def test_a_class_missing_part_of_its_interface_is_refused_at_registration(kind, attr):
    from rcmbench.control.pseudoinverse import StackedPseudoinverse
    from rcmbench.rcm.base import RcmModel
    from rcmbench.rcm.shaft_projection import ShaftProjectionRcm
    from rcmbench.registry import FEATURE_SETS, PluginError
    from rcmbench.vision.features import Features4Dof

    registry, base = {"controller": (CONTROLLERS, StackedPseudoinverse), "RCM model": (RCM_MODELS, ShaftProjectionRcm),
                      "feature set": (FEATURE_SETS, Features4Dof)}[kind]
    broken = type("Broken", (base,), {attr: RcmModel.row_function if attr == "row_function" else None})
    with pytest.raises(PluginError, match=f"{kind} 'broken'.*does not define: {attr}"):
        registry["broken"] = broken
    assert "broken" not in registry
    with pytest.raises(PluginError, match="is not a subclass"):
        registry["broken"] = dict


def test_the_step_is_composed_per_pair_and_an_unknown_part_is_an_error():
    """No dispatch to fall through: each pair is its own kernel; a part not in the tables raises."""
    from rcmbench.sim.step import _pair_kernel

    a = _pair_kernel("shaft_projection_terms", "qp1_equality_law")
    b = _pair_kernel("shaft_projection_terms", "qp3_equality_law")
    assert a is _pair_kernel("shaft_projection_terms", "qp1_equality_law") and a is not b
    assert a.py_func.__qualname__ == "step_into__shaft_projection_terms__qp1_equality_law"
    with pytest.raises(KeyError):
        _pair_kernel("no_such_terms", "qp1_equality_law")
    with pytest.raises(KeyError):
        _pair_kernel("shaft_projection_terms", "no_such_law")
