"""The engine's step (cpp/src/step.cpp) against the Python forms of its parts, called one by one.

Each bundled part has a Python form (rcm/, control/, vision/, scene/: plain numpy, daqp's Python
API for the QPs): an independent implementation of the same equations. At sampled states of every
bundled pair, on the UR5, the Panda and the flexible scope (free and locked bending), the engine's
kinematics, RCM terms, view, features, control problem and command (with the step's corrections for a
model with margins, :mod:`rcmbench.sim.corrections`) equal the Python forms' within
round-off of a different order of operations (Eigen's products and SVD against BLAS's and LAPACK's).
"""

from pathlib import Path

import numpy as np
import pytest

from rcmbench.config import load_scene, resolve_scene_path, validate_scenario
from rcmbench.control.base import ControlProblem, SolveStatus
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.sim.corrections import corrected
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import LINE, scenario_dict, valid_pairs

# Round-off of another order of operations, in SI (m, rad, 1/s) and the features' units. A command
# from a pseudoinverse of a near-singular stack amplifies it by the stack's condition number (up to
# ~1e5 here): RTOL on the command scales with its size.
ATOL, RTOL = 1e-10, 1e-7


def _close(a, b, what, atol=ATOL, rtol=RTOL):
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), atol=atol, rtol=rtol,
                               err_msg=what)


def _states(sim, n=4, seed=3):
    """(u, t): the initial state and ``n`` around it (the target stays in view)."""
    rng = np.random.default_rng(seed)
    out = [(sim.u0.copy(), 0.0)]
    for i in range(n):
        u = sim.u0.copy()
        u[: sim.robot.nq] += rng.uniform(-0.05, 0.05, sim.robot.nq)
        if sim.nb and sim.active[sim.robot.nq]:
            u[sim.robot.nq : sim.robot.nq + sim.nb] = rng.uniform(-0.2, 0.2, sim.nb)
        out.append((u, 0.3 * (i + 1)))
    return out


def _assert_step_is_its_parts(sim):
    nq, nb = sim.robot.nq, sim.nb
    for u, t in _states(sim):
        st = sim.control_step(u, t, None)
        kin = sim.robot.kinematics(u[:nq], u[nq : nq + nb] if nb else None)
        for f in ("p_b", "p_e", "p_c", "R", "R_c", "bJ_b", "eJ_e", "cJ_c"):
            _close(getattr(st.kin, f), getattr(kin, f), f"kinematics {f}")
        terms = sim.rcm.evaluate(kin, u[nq + nb :])
        J = terms.J if not nb else np.insert(terms.J, [nq] * nb, 0.0, axis=1)
        _close(st.terms.J, J, "J_rcm")
        _close(st.terms.v_des, terms.v_des, "v_rcm,des")
        _close(st.terms.p_rcm, terms.p_rcm, "p_rcm")
        _close(st.terms.lam, terms.lam, "lambda")
        _close(st.p_tar, sim.target.position(t), "p_tar", atol=0.0, rtol=1e-14)
        Xc, uv, behind, visible = sim.camera.view(sim.target.vertices(t), kin.p_c, kin.R_c)
        assert not behind and st.visible == visible
        _close(st.Xc, Xc, "Xc")
        _close(st.uv, uv, "uv", atol=1e-8)
        s, J_s, J_t = sim.features.evaluate_task(Xc, uv, None, kin.cJ_c)
        _close(st.s, s, "s", atol=1e-8)
        p = st.problem
        _close(p.J_s, J_s, "J_s", atol=1e-7)
        a = np.flatnonzero(sim.active)
        _close(p.J_t[:, : nq + nb], J_t[:, [i for i in a if i < nq + nb]], "J_t", atol=1e-7)
        lb, ub = sim.velocity_box(u)
        _close(p.lb, lb[a], "lb")
        _close(p.ub, ub[a], "ub")
        _close(p.sdot_des, -sim.K_s * (s - sim.desired(t)), "s_dot_des", atol=1e-7)
        res, passes = corrected(sim, u, p, sim.controller.solve(p), sim.controller.solve)
        assert st.r.corrections == passes
        assert st.result.status == res.status, (st.result.note, res.note)
        scale = max(1.0, float(np.abs(res.u_dot).max()))
        _close(st.result.u_dot[a], res.u_dot, "u_dot", atol=1e-7 * scale, rtol=1e-6)


BUNDLED = sorted(CONTROLLERS.bundled)


@pytest.mark.parametrize("label, name", valid_pairs(BUNDLED))
def test_every_bundled_pairs_step_is_its_parts_python_forms(label, name):
    _assert_step_is_its_parts(Simulation(validate_scenario(scenario_dict(rcm=RCM_VARIANTS[label], controller=name,
                                                                         trajectory=LINE, T=3.0))))


@pytest.mark.parametrize("over", [
    {"features": {"set": "2dof"}},
    {"features": {"set": "4dof", "depth": "s3"}},
    {"features": {"set": "4dof", "depth": "desired"}},
    {"perturbation": {"depth_bias": 1.2, "focal_error_pct": 5.0, "trocar_error_mm": 1.0}},
    {"trajectory": {"kind": "helix", "center": [-50.0, 500.0, 5.0], "radius": 25.0, "rise": 5.0}},
    {"trajectory": {"kind": "figure8", "center": [-50.0, 525.0, 5.0], "a": 20.0, "b": 10.0}},
    {"trajectory": {"kind": "waypoints", "times": [0.0, 1.0, 3.0], "interpolation": "pchip",
                    "positions": [[-50.0, 525.0, 5.0], [-20.0, 530.0, 8.0], [10.0, 520.0, 5.0]]}},
], ids=["2dof", "depth_s3", "depth_desired", "perturbed", "helix", "figure8", "waypoints"])
def test_options_paths_and_perturbations_step_as_their_parts(over):
    two = over.get("features", {}).get("set") == "2dof"  # its own static target (conftest.STATIC_2DOF)
    d = scenario_dict(T=3.0, **(over if two else {"trajectory": LINE} | over))
    _assert_step_is_its_parts(Simulation(validate_scenario(d)))


@pytest.mark.parametrize("scene, locked", [("paper_flexible", False), ("paper_flexible", True), ("paper_panda", False)])
@pytest.mark.parametrize("controller", ["qp1", "qp3", "pi2", "ik"])
def test_flexible_scopes_and_other_arms_step_as_their_parts(scene, locked, controller):
    s = load_scene(resolve_scene_path(scene, None)).model_dump(mode="json")
    s["scope"]["bending_locked"] = locked
    d = scenario_dict(scene=s, controller=controller, trajectory=LINE, T=2.0)
    if controller == "ik":
        if scene == "paper_flexible":
            pytest.skip("IK runs with a rigid scope only")
        d["rcm"] = RCM_VARIANTS["RCM 2 (0)"]
    _assert_step_is_its_parts(Simulation(validate_scenario(d)))


def test_the_posture_task_is_the_parts_preferred_velocity():
    d = scenario_dict(trajectory=LINE, T=2.0)
    d["controller"]["posture_gain"] = 0.5
    sim = Simulation(validate_scenario(d))
    for u, t in _states(sim):
        p = sim.control_step(u, t, None).problem
        _close(p.u_pref, sim.preferred_velocity(u), "u_pref")


@pytest.mark.parametrize("model", ["rcm2", "vfi"])
@pytest.mark.parametrize("name", ["qp1", "qp2", "qp3"])
def test_a_qp_law_takes_the_form_for_its_models_rows(model, name):
    rows = RCM_MODELS[model].inequality
    d = scenario_dict(rcm=RCM_VARIANTS["RCM 4 (VFI, 1 mm)" if rows else "RCM 2"], controller=name, T=0.5)
    sim = Simulation(validate_scenario(d))
    st = sim.control_step(sim.u0.copy(), 0.1, None)
    assert st.problem.rcm_inequality == rows
    _close(st.result.u_dot, sim.controller.solve(st.problem).u_dot, "u_dot", atol=1e-9)


@pytest.mark.parametrize("name", ["qp1", "qp2"])
@pytest.mark.parametrize("model", ["rcm2", "vfi"])
def test_a_qp_that_cannot_hold_falls_back_alike_in_the_engine_and_in_python(name, model):
    """An infeasible QP (a box too small for the RCM equalities, or VFI rows ``J u_dot <= -1``): both
    fall back to the RCM-first hierarchy, with the same command and status."""
    rows = RCM_MODELS[model].inequality
    d = scenario_dict(rcm=RCM_VARIANTS["RCM 4 (VFI, 1 mm)" if rows else "RCM 2"], controller=name, T=0.5)
    sim = Simulation(validate_scenario(d))
    p = sim.control_step(sim.u0 + 0.02, 0.1, None).problem
    p.lb, p.ub = np.full(p.n_u, -1e-4), np.full(p.n_u, 1e-4)
    if rows:
        p.v_rcm_des = np.full_like(p.v_rcm_des, -1.0)
    py = sim.controller.solve(p)
    engine = _engine_solve(name, p)
    assert py.status is SolveStatus.FALLBACK and engine.status is SolveStatus.FALLBACK
    _close(engine.u_dot, py.u_dot, "u_dot", atol=1e-9)


def _engine_solve(name: str, p: ControlProblem):
    """The engine's bundled law ``name`` on ``p`` (its Problem record)."""
    from rcmbench import _engine as E
    from rcmbench.control.base import ControlResult
    from rcmbench.sim.engine_step import STATUS

    r = E.Problem()
    r.J_t, r.J_rcm, r.sdot, r.v_rcm, r.lb, r.ub = p.J_t, p.J_rcm, p.sdot_des, p.v_rcm_des, p.lb, p.ub
    r.W_u, r.W_s, r.W_rcm, r.J_s, r.bJ = p.W_u, p.W_s, p.W_rcm, p.J_s, p.bJ_b
    r.L_rod, r.lam, r.u_pref, r.rcm_inequality = p.L_rod, p.lam, p.preferred(), p.rcm_inequality
    out = E.law(name).solve(r)
    return ControlResult(np.asarray(out.u_dot), STATUS[out.status], out.note)


def _still_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """A law in plain numpy: stand still."""
    return np.zeros(W_u.size), 0, -1, 0


def test_a_controller_with_a_plain_python_law_runs_in_the_engines_step(monkeypatch):
    from rcmbench.control.base import ControlResult
    from rcmbench.control.pseudoinverse import StackedPseudoinverse
    from rcmbench.sim.engine_parts import PythonLaw

    class Still(StackedPseudoinverse):
        law = staticmethod(_still_law)

        def result(self, u, flag, code, fb_flag):
            return ControlResult(u)

    monkeypatch.setitem(CONTROLLERS, "pi1", Still)
    sim = Simulation(validate_scenario(scenario_dict(controller="pi1", T=0.5)))
    assert isinstance(sim.plan.parts[2], PythonLaw)
    buf, term, _ = sim.run()
    assert term.reason == "completed" and np.all(buf.frame()["dq1"] == 0.0)
    assert np.isfinite(buf.frame()["sigma_min"]).all()


@pytest.mark.parametrize("kind, attr", [("controller", "law"), ("RCM model", "terms"), ("RCM model", "row_function"),
                                        ("feature set", "features"), ("feature set", "defaults")])
def test_a_class_missing_part_of_its_interface_is_refused_at_registration(kind, attr):
    from rcmbench.control.pseudoinverse import StackedPseudoinverse
    from rcmbench.rcm.base import RcmModel
    from rcmbench.rcm.shaft_projection import ShaftProjectionRcm
    from rcmbench.registry import PluginError
    from rcmbench.vision.features import Features4Dof

    registry, base = {"controller": (CONTROLLERS, StackedPseudoinverse), "RCM model": (RCM_MODELS, ShaftProjectionRcm),
                      "feature set": (FEATURE_SETS, Features4Dof)}[kind]
    broken = type("Broken", (base,), {attr: RcmModel.row_function if attr == "row_function" else None})
    with pytest.raises(PluginError, match=f"{kind} 'broken'.*does not define: {attr}"):
        registry["broken"] = broken
    assert "broken" not in registry
    with pytest.raises(PluginError, match="is not a subclass"):
        registry["broken"] = dict


@pytest.mark.parametrize("controller", ["qp1", "qp2", "qp3"])
def test_the_steps_corrections_are_their_python_form(controller):
    """Along a run whose second-order motion would carry the shaft out of the VFI's polygon (a 30 px
    error from d = 0), the engine corrects its commands as rcmbench.sim.corrections does, pass for pass."""
    # the reference traces' pinned scene (so that a new paper scene leaves this test as it is)
    scene = load_scene(Path(__file__).parents[1] / "data" / "reference_scene.toml").model_dump(mode="json")
    d = scenario_dict(rcm={"model": "vfi", "r_max": 0.3}, controller=controller,
                      features={"set": "4dof", "desired": [158.0, 98.0, 100.0, 70.0]},
                      trajectory={"kind": "static", "position": [-50.0, 525.0, 5.0]}, T=1.0, scene=scene)
    sim = Simulation(validate_scenario(d))
    u, s_prev, dt, passes_seen = sim.u0.copy(), None, sim.scenario.dt, 0
    for i in range(8):
        st = sim.control_step(u, i * dt, s_prev)
        p = st.problem
        res, passes = corrected(sim, u, p, sim.controller.solve(p), sim.controller.solve)
        assert st.r.corrections == passes, i
        _close(st.result.u_dot, res.u_dot, f"u_dot at step {i}", atol=1e-7 * max(1.0, float(np.abs(res.u_dot).max())),
               rtol=1e-6)
        passes_seen += passes
        u, s_prev = u + st.result.u_dot * dt, st.s
    assert passes_seen > 0  # the corrections ran
