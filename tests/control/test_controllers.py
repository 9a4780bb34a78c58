"""Controllers on real problems built by the simulator at random configurations."""

import numpy as np
import pytest

from rcmbench.control.base import ControlProblem, SolveStatus
from rcmbench.control.hierarchical import rcm_first
from rcmbench.registry import CONTROLLERS
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import make_sim, random_configurations

# The equalities each law enforces exactly when no bound is active.
ENFORCED = {name: CONTROLLERS[name].enforces for name in CONTROLLERS}  # QP 3: soft by design, its hierarchy below
# (variant, feature set) combinations where rows <= unknowns, so every equality can hold at once
SQUARE_OR_WIDE = [
    ("RCM 2", "4dof"),
    ("RCM 2 (0)", "4dof"),
    ("RCM 1 (rcm-plane)", "4dof"),
    ("RCM 1 (s-plane)", "4dof"),
    ("RCM 3", "4dof"),
    ("RCM 3 (N_rcm=2)", "4dof"),
    ("RCM 2 (N_rcm=3)", "2dof"),
    ("RCM 3", "2dof"),
]


def build_problem(sim, q, wide_bounds=True) -> ControlProblem:
    k = sim.robot.kinematics(q)
    Xc = sim.camera.to_camera(sim.target.vertices(0.0), k.p_c, k.R)
    uv = sim.camera.project(Xc)
    s, J_s = sim.features.evaluate(Xc, uv)
    u = np.concatenate((q, sim.rcm.initial_extra(k) + 0.02))
    terms = sim.rcm.evaluate(k, u[6:])
    J_t = np.hstack((J_s @ k.cJ_c, np.zeros((sim.features.n, sim.n_u - 6))))
    lb, ub = (np.full(sim.n_u, -1e3), np.full(sim.n_u, 1e3)) if wide_bounds else sim.velocity_box(u)
    return ControlProblem(
        J_t=J_t, sdot_des=-sim.K_s * (s - sim.s_star), J_rcm=terms.J, v_rcm_des=terms.v_des + 1e-3,
        lb=lb, ub=ub, W_u=sim.W_u, W_s=sim.W_s, W_rcm=sim.W_rcm, J_s=J_s, bJ_b=k.bJ_b, L_rod=k.L_rod, lam=terms.lam,
    )


def problems(label, features, n=20):
    sim = make_sim(rcm=RCM_VARIANTS[label], features=features)
    return [build_problem(sim, q) for q in random_configurations(sim, n=n, spread=0.2)]


EQUALITY_CASES = [
    (name, label, features)
    for name in sorted(CONTROLLERS)
    for label, features in SQUARE_OR_WIDE
    if name != "ik" or label == "RCM 2 (0)"  # IK runs with open-loop RCM 2 only
]


@pytest.mark.parametrize("name, label, features", EQUALITY_CASES)
def test_enforced_equalities_hold_without_active_bounds(name, label, features):
    ctrl = CONTROLLERS[name]()
    for p in problems(label, features, n=5):
        if name == "ik":
            p.v_rcm_des = np.zeros_like(p.v_rcm_des)
        res = ctrl.solve(p)
        assert res.status is SolveStatus.OK, res.note
        if "rcm" in ENFORCED[name]:
            assert np.max(np.abs(p.J_rcm @ res.u_dot - p.v_rcm_des)) <= 1e-9
        if "task" in ENFORCED[name]:
            r = p.J_t @ res.u_dot - p.sdot_des
            assert np.max(np.abs(r)) <= 1e-9 * max(1.0, np.max(np.abs(p.sdot_des)))


def _rcm_alone_residual(p, name):
    if name == "pi2":
        u = np.linalg.pinv(p.J_rcm) @ p.v_rcm_des
    else:  # qp3: its level 1 alone
        u, _ = rcm_first(
            ControlProblem(J_t=np.zeros((0, p.n_u)), sdot_des=np.zeros(0), J_rcm=p.J_rcm, v_rcm_des=p.v_rcm_des,
                           lb=p.lb, ub=p.ub, W_u=p.W_u, W_s=np.zeros(0), W_rcm=p.W_rcm)
        )
    return np.linalg.norm(p.J_rcm @ u - p.v_rcm_des)


@pytest.mark.parametrize("name", ["pi2", "qp3"])
@pytest.mark.parametrize("label", ["RCM 2", "RCM 2 (N_rcm=3)", "RCM 3", "RCM 1 (s-plane)"])
@pytest.mark.parametrize("tight", [False, True])
def test_rcm_first_laws_never_worsen_the_rcm_residual(name, label, tight):
    sim = make_sim(rcm=RCM_VARIANTS[label], limits={"joint_velocity": 2.0})
    for q in random_configurations(sim, n=10, spread=0.2):
        p = build_problem(sim, q, wide_bounds=not tight)
        res = CONTROLLERS[name]().solve(p)
        assert np.linalg.norm(p.J_rcm @ res.u_dot - p.v_rcm_des) <= _rcm_alone_residual(p, name) + 1e-12


@pytest.mark.parametrize("name", [n for n, c in sorted(CONTROLLERS.items()) if c.bounded])
@pytest.mark.parametrize("label", ["RCM 2", "RCM 3", "RCM 1 (s-plane)"])
def test_qp_outputs_respect_the_box(name, label):
    sim = make_sim(rcm=RCM_VARIANTS[label], limits={"joint_velocity": 1.0})  # 1 deg/s: bounds bind
    for q in random_configurations(sim, n=10, spread=0.2):
        p = build_problem(sim, q, wide_bounds=False)
        res = CONTROLLERS[name]().solve(p)
        assert res.status is not SolveStatus.FAILED
        assert np.all(res.u_dot >= p.lb - 1e-9) and np.all(res.u_dot <= p.ub + 1e-9)


@pytest.mark.parametrize("name", ["qp1", "qp2"])
def test_infeasible_problem_falls_back_and_flags(name):
    sim = make_sim(rcm=RCM_VARIANTS["RCM 2"])
    p = build_problem(sim, sim.robot.q0 + 0.05)
    p.lb, p.ub = np.full(p.n_u, -1e-4), np.full(p.n_u, 1e-4)  # the equalities cannot hold in this box
    res = CONTROLLERS[name]().solve(p)
    assert res.status is SolveStatus.FALLBACK and "fallback" in res.note
    assert np.all(np.abs(res.u_dot) <= 1e-4 + 1e-9)
    # the fallback keeps the RCM first: its RCM residual is the best the box allows
    best = _rcm_alone_residual(p, "qp3")
    assert np.linalg.norm(p.J_rcm @ res.u_dot - p.v_rcm_des) <= best + 1e-12


def test_broken_problem_is_flagged_failed_not_raised():
    sim = make_sim(rcm=RCM_VARIANTS["RCM 2"])
    p = build_problem(sim, sim.robot.q0)
    p.J_rcm = np.full_like(p.J_rcm, np.nan)
    for name in ("qp1", "qp2", "qp3"):
        res = CONTROLLERS[name]().solve(p)
        assert res.status is SolveStatus.FAILED
        np.testing.assert_array_equal(res.u_dot, 0.0)


def test_qp3_level_two_is_the_task_in_the_rcm_null_space():
    """With wide bounds QP 3's task residual is the weighted least squares in the null space."""
    sim = make_sim(rcm=RCM_VARIANTS["RCM 2"], features="2dof")
    p = build_problem(sim, sim.robot.q0 + 0.03)
    res = CONTROLLERS["qp3"]().solve(p)
    assert np.linalg.norm(p.J_t @ res.u_dot - p.sdot_des) <= 1e-6 * np.linalg.norm(p.sdot_des)
