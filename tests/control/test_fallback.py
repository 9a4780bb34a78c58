"""A QP's fallback, compiled into a run's step once the run needs it (rcmbench.control.fallback)."""

import numpy as np
import pandas as pd
import pytest

import rcmbench.sim.step as step
from rcmbench.config import validate_scenario
from rcmbench.control.fallback import DEFERRED, QP_SOLVED, deferred_form
from rcmbench.control.laws import LAWS
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import LINE, make_sim, scenario_dict
from tests.control.test_controllers import build_problem

DEFERRING = sorted(name for name, law in LAWS.items() if deferred_form(law) is not law)


def _law_args(p, inequality):
    c = np.ascontiguousarray
    return (c(p.J_t), c(p.J_rcm), c(p.sdot_des), c(p.v_rcm_des), c(p.lb), c(p.ub), c(p.W_u), c(p.W_s), c(p.W_rcm),
            c(p.J_s), c(p.bJ_b), float(p.L_rod), float(p.lam), np.zeros(p.n_u), inequality)


def test_the_qp_laws_defer_their_fallback():
    assert {"qp1_equality_law", "qp2_equality_law", "qp1_inequality_law", "qp2_inequality_law"} <= set(DEFERRING)
    assert all(f"{name}__deferred" in LAWS for name in DEFERRING)


@pytest.mark.parametrize("name", DEFERRING)
def test_a_deferred_form_is_its_law_until_the_qp_fails_then_it_defers(name):
    law, deferred = LAWS[name], deferred_form(LAWS[name])
    inequality = "inequality" in name
    sim = make_sim(rcm=RCM_VARIANTS["RCM 4 (VFI, 1 mm)" if inequality else "RCM 2"])
    p = build_problem(sim, sim.robot.q0 + 0.05)
    a, b = law(*_law_args(p, inequality)), deferred(*_law_args(p, inequality))
    assert a[2] == b[2] == QP_SOLVED  # solved: the same command, bit for bit
    np.testing.assert_array_equal(a[0], b[0])
    p.lb, p.ub = np.full(p.n_u, -1e-4), np.full(p.n_u, 1e-4)  # the equalities cannot hold in this box
    if inequality:
        p.v_rcm_des = np.full_like(p.v_rcm_des, -1.0)  # nor can the rows J_rcm u_dot <= -1
    a, b = law(*_law_args(p, inequality)), deferred(*_law_args(p, inequality))
    assert a[2] >= 0 and np.all(np.isfinite(a[0]))  # the law fell back
    assert b[2] == DEFERRED and a[1] == b[1]  # the deferred form says so, with the QP's own exitflag


@pytest.mark.parametrize("latency", [0, 2])
def test_a_run_that_falls_back_mid_run_gives_the_trace_of_the_law_from_the_start(monkeypatch, latency):
    d = scenario_dict(trajectory=LINE, T=3.0, limits={"joint_velocity": 20.0}, perturbation={"latency_steps": latency})
    d["features"] = dict(d["features"], step={"time": 1.5, "desired": [128.0, 128.0, 100.0, 20.0]})  # the box binds then
    a = Simulation(validate_scenario(d))
    deferred = a.plan.kernel
    assert a.plan.defers
    ta, xa, ra = a.run()
    monkeypatch.setattr(step, "deferred_form", lambda law: law)  # compose the law with its fallback from the start
    b = Simulation(validate_scenario(d))
    tb, xb, rb = b.run()
    fa, fb = ta.frame().drop(columns="solve_us"), tb.frame().drop(columns="solve_us")
    first = int(np.flatnonzero(~fa["solver_ok"].to_numpy())[0])
    assert first > 0 and ra.fallback_steps == rb.fallback_steps > 0  # a switched after solving steps itself
    assert a.plan.kernel is b.plan.kernel is not deferred and not a.plan.defers and not b.plan.defers
    pd.testing.assert_frame_equal(fa, fb, check_exact=True)
    assert (xa.reason, xa.t) == (xb.reason, xb.t)


def test_a_run_that_never_falls_back_keeps_the_deferred_step():
    sim = Simulation(validate_scenario(scenario_dict(trajectory=LINE, T=1.0)))
    deferred = sim.plan.kernel
    _, _, stats = sim.run()
    assert stats.fallback_steps == 0
    assert sim.plan.kernel is deferred and sim.plan.defers
    assert deferred.py_func.__name__.endswith("qp1_equality_law__deferred")


def test_a_code_of_another_law_equal_to_deferred_is_that_laws_own(monkeypatch):
    from rcmbench.control.base import ControlResult
    from rcmbench.control.pseudoinverse import StackedPseudoinverse
    from rcmbench.registry import CONTROLLERS

    calls, codes = [], []

    def still(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
        calls.append(1)
        return np.zeros(W_u.size), 0, DEFERRED, 0

    class Still(StackedPseudoinverse):
        law = staticmethod(still)

        def result(self, u, flag, code, fb_flag):
            codes.append(code)
            return ControlResult(u)

    monkeypatch.setitem(CONTROLLERS, "pi1", Still)
    sim = Simulation(validate_scenario(scenario_dict(controller="pi1", T=0.5)))
    buf, term, _ = sim.run()
    assert not sim.plan.defers and term.reason == "completed" and len(buf.frame()) == sim.n_steps
    assert len(calls) == len(codes) and set(codes) == {DEFERRED}  # no step taken twice
    assert np.all(buf.frame()["dq1"] == 0.0)
