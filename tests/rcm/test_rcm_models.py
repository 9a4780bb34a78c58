"""Every RCM variant's Jacobian against finite differences of the quantity it constrains."""

import numpy as np
import pytest

from rcmbench.config import RcmConfig
from rcmbench.rcm.base import pivot_distance, shaft_lambda
from rcmbench.registry import RCM_MODELS
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import RCM_TABLES, central_difference, make_sim, random_configurations, rel_err

TOL = 1e-5


def _constrained_point(sim, u0, terms0):
    """The function of u whose derivative J_rcm must be: the model's own row function."""
    nq = sim.robot.nq
    f = sim.rcm.row_function(sim.robot.kinematics(u0[:nq]), terms0)
    return lambda u: f(sim.robot.kinematics(u[:nq]), u[nq:])


@pytest.mark.parametrize("label", sorted(RCM_TABLES))
def test_J_rcm_matches_finite_differences(label):
    sim = make_sim(rcm=RCM_TABLES[label])
    for q in random_configurations(sim, n=20, spread=0.4):
        u = np.concatenate((q, sim.rcm.initial_extra(sim.robot.kinematics(q)) + 0.01))
        terms = sim.rcm.evaluate(sim.robot.kinematics(q), u[6:])
        J_fd = central_difference(_constrained_point(sim, u, terms), u)
        assert terms.J.shape == (RCM_MODELS[sim.rcm.cfg.model].rows(sim.rcm.cfg), sim.n_u)
        assert rel_err(terms.J, J_fd) <= TOL


def test_rcm1_rcm_plane_equals_rcm2_open_loop_n2():
    a = make_sim(rcm=RCM_VARIANTS["RCM 1 (rcm-plane)"])
    b = make_sim(rcm=RCM_VARIANTS["RCM 2 (0)"])
    for q in random_configurations(a, n=20, spread=0.4):
        k = a.robot.kinematics(q)
        ta, tb = a.rcm.evaluate(k, np.zeros(0)), b.rcm.evaluate(k, np.zeros(0))
        np.testing.assert_allclose(ta.J, tb.J, atol=1e-12)
        np.testing.assert_allclose(ta.p_rcm, tb.p_rcm, atol=1e-12)
        assert np.isclose(ta.lam, tb.lam)
        np.testing.assert_array_equal(ta.v_des, tb.v_des)


def test_rcm1_s_plane_differs_from_rcm_plane_when_the_shaft_is_tilted():
    a = make_sim(rcm=RCM_VARIANTS["RCM 1 (s-plane)"])
    b = make_sim(rcm=RCM_VARIANTS["RCM 1 (rcm-plane)"])
    k = a.robot.kinematics(a.robot.q0 + 0.2)
    assert not np.allclose(a.rcm.evaluate(k, np.zeros(0)).J, b.rcm.evaluate(k, np.zeros(0)).J)


@pytest.mark.parametrize("label", sorted(RCM_VARIANTS))
def test_model_puts_its_rcm_point_on_the_trocar_at_q0(label):
    """The trocar is placed at lambda0 on the shaft, so every model starts with zero error."""
    sim = make_sim(rcm=RCM_VARIANTS[label])
    k = sim.robot.kinematics(sim.robot.q0)
    terms = sim.rcm.evaluate(k, sim.rcm.initial_extra(k))
    np.testing.assert_allclose(terms.p_rcm, sim.p_tro, atol=1e-12)
    assert np.isclose(terms.lam, 0.66)
    assert pivot_distance(k, sim.p_tro) < 1e-12


@pytest.mark.parametrize("label", sorted(RCM_VARIANTS))
def test_closed_loop_velocity_points_at_the_trocar(label):
    cfg = RCM_VARIANTS[label]
    sim = make_sim(rcm=cfg)
    k = sim.robot.kinematics(sim.robot.q0 + 0.05)
    terms = sim.rcm.evaluate(k, sim.rcm.initial_extra(k))
    if sim.rcm.inequality:  # its rows' bounds: tests/rcm/test_vfi.py
        return
    if not cfg.get("closed_loop"):
        np.testing.assert_array_equal(terms.v_des, 0.0)
        return
    e = sim.p_tro - terms.p_rcm
    if cfg["model"] == "rcm3" and cfg["n_rcm"] == 3:
        np.testing.assert_allclose(terms.v_des, 5.0 * e, atol=1e-15)
    else:
        np.testing.assert_allclose(terms.v_des, (5.0 * k.R.T @ e)[: cfg["n_rcm"]], atol=1e-15)


def test_pivot_distance_is_distance_to_the_shaft_segment(sim):
    k = sim.robot.kinematics(sim.robot.q0)
    off = np.cross(k.z_b, [1.0, 0.0, 0.0])
    off /= np.linalg.norm(off)
    assert np.isclose(pivot_distance(k, k.p_b + 0.2 * k.z_b + 0.003 * off), 0.003)
    assert np.isclose(pivot_distance(k, k.p_b + 0.4 * k.z_b), 0.0)  # anywhere on the shaft
    # beyond the ends: the distance to the nearer end, not to the infinite line
    assert np.isclose(pivot_distance(k, k.p_b - 0.1 * k.z_b + 0.003 * off), np.hypot(0.1, 0.003))
    assert np.isclose(pivot_distance(k, k.p_e + 0.02 * k.z_b), 0.02)


def test_shaft_lambda_is_where_the_point_projects_on_the_shaft(sim):
    k = sim.robot.kinematics(sim.robot.q0)
    for lam in (-1.05, 0.0, 0.37, 1.0, 1.3):
        p = k.p_b + lam * (k.p_e - k.p_b) + 0.01 * np.cross(k.z_b, [0.0, 0.0, 1.0])
        assert np.isclose(shaft_lambda(p, k.p_b, k.p_e), lam)


@pytest.mark.parametrize(
    "cfg, field",
    [
        ({"model": "rcm1"}, "plane"),
        ({"model": "rcm1", "plane": "s", "closed_loop": True}, "closed_loop"),
        ({"model": "rcm1", "plane": "s", "n_rcm": 3}, "n_rcm"),
        ({"model": "rcm2", "plane": "s"}, "plane"),
        ({"model": "rcm2", "const_lambda": True}, "const_lambda"),
        ({"model": "rcm3", "plane": "rcm"}, "plane"),
        ({"model": "none", "closed_loop": True}, "closed_loop"),
    ],
)
def test_invalid_variants_are_refused_naming_the_option(cfg, field):
    with pytest.raises(ValueError, match=field):
        RcmConfig.model_validate(cfg)
