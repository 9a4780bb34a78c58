"""daqp from the engine (its C API, cpp/src/qp.cpp) and from the laws' Python forms: the same results as
daqp's Python API (``daqp.solve``, the independent reference), bit for bit, on random QPs."""

import daqp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcmbench import _engine
from rcmbench.control.qp_solver import daqp_arrays, daqp_rows, doubled_plus_diagonal, solve_qp


def kkt_condition(arrays, m_eq: int, x: np.ndarray) -> float:
    """The condition number of [[H, A_act'], [A_act, 0]]: H and the rows active at x (daqp's arrays: the
    bounds first, then the rows, the first m_eq of them equalities); cond(H) when no row is active or
    x is not finite."""
    H, _, A, upper, lower = arrays
    n = H.shape[0]
    if not np.isfinite(x).all():
        return float(np.linalg.cond(H))
    rows = np.vstack((np.eye(n), A))
    values = rows @ x
    active = (np.abs(values - upper) <= 1e-9) | (np.abs(values - lower) <= 1e-9)
    active[n:n + m_eq] = True
    act = rows[active]
    kkt = np.block([[H, act.T], [act, np.zeros((len(act), len(act)))]])
    return float(np.linalg.cond(kkt))


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), m_eq=st.integers(0, 4), m_in=st.integers(0, 4),
       tight=st.booleans())
@settings(max_examples=300, deadline=None)
def test_the_engines_qp_and_the_python_forms_are_daqp_solve(seed, n, m_eq, m_in, tight):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M @ M.T + 1e-3 * np.eye(n)
    lb, ub = -rng.random(n) * (0.05 if tight else 5.0), rng.random(n) * 5.0
    arrays = daqp_arrays(H, rng.normal(size=n), lb, ub, rng.normal(size=(m_eq, n)), rng.normal(size=m_eq),
                         rng.normal(size=(m_in, n)), -rng.random(m_in), rng.random(m_in))
    sense = np.concatenate((np.zeros(n, dtype=np.intc), np.full(m_eq, 5, dtype=np.intc), np.zeros(m_in, dtype=np.intc)))
    x_ref, _, flag_ref, _ = daqp.solve(*arrays, sense)
    # the Python forms call daqp.solve itself: bit for bit; the engine compiles daqp's C sources with
    # its own (portable) flags, not the wheel's: the same iterations within round-off, which the
    # problem's conditioning at the solution amplifies: the KKT system of H and the rows active there
    # (the equalities and the bounds and rows met within 1e-9), whose condition bounds how far round-off
    # moves x (measured: 1 ulp on well-conditioned ones, 1e-11 at cond ~ 1e5; H's own condition was not
    # enough: 4e-12 where it allowed 2.7e-12, seed 829, n 7, four equalities, tight bounds)
    tol = 1e-14 * kkt_condition(arrays, m_eq, x_ref) * max(1.0, np.abs(x_ref).max())
    for x, flag, exact in ((*solve_qp(*arrays, m_eq), True), (*_engine.solve_qp(*arrays, m_eq), False)):
        assert flag == flag_ref
        if flag != 1:
            assert np.isnan(x).all()
        elif exact:
            np.testing.assert_array_equal(x, x_ref)
        else:
            np.testing.assert_allclose(x, x_ref, rtol=0.0, atol=max(tol, 1e-15))


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), m_eq=st.integers(0, 4), m_in=st.integers(0, 4))
@settings(max_examples=100, deadline=None)
def test_daqp_arrays_are_the_stacked_problem(seed, n, m_eq, m_in):
    rng = np.random.default_rng(seed)
    H, f, lb, ub = rng.normal(size=(n, n)), rng.normal(size=n), -rng.random(n), rng.random(n)
    A_eq, b_eq, A_in, l_in, u_in = (rng.normal(size=(m_eq, n)), rng.normal(size=m_eq), rng.normal(size=(m_in, n)),
                                    -rng.random(m_in), rng.random(m_in))
    H2, f2, A, upper, lower = daqp_arrays(H, f, lb, ub, A_eq, b_eq, A_in, l_in, u_in)
    np.testing.assert_array_equal(H2, 2.0 * H)
    np.testing.assert_array_equal(f2, f)
    np.testing.assert_array_equal(A, np.concatenate((A_eq, A_in)))
    np.testing.assert_array_equal(upper, np.concatenate((ub, b_eq, u_in)))
    np.testing.assert_array_equal(lower, np.concatenate((lb, b_eq, l_in)))
    assert A.shape == (m_eq + m_in, n) and f2 is not f


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), m1=st.integers(0, 4), m2=st.integers(0, 4))
@settings(max_examples=100, deadline=None)
def test_the_direct_builders_give_daqp_arrays_problem(seed, n, m1, m2):
    rng = np.random.default_rng(seed)
    H, d, lb, ub = rng.normal(size=(n, n)), rng.random(n), -rng.random(n), rng.random(n)
    A1, b1, A2, b2 = rng.normal(size=(m1, n)), rng.normal(size=m1), rng.normal(size=(m2, n)), rng.normal(size=m2)
    ref = daqp_arrays(H + np.diag(d), np.zeros(n), lb, ub, np.concatenate((A1, A2)), np.concatenate((b1, b2)),
                      np.zeros((0, n)), np.zeros(0), np.zeros(0))
    np.testing.assert_array_equal(doubled_plus_diagonal(H.copy(), d), ref[0])
    for got, want in zip(daqp_rows(lb, ub, A1, b1, b1, A2, b2, b2), ref[2:]):
        np.testing.assert_array_equal(got, want)


def _box_qp(H, f, lb, ub, A_eq, b_eq):
    n = H.shape[0]
    return solve_qp(*daqp_arrays(H, f, lb, ub, A_eq, b_eq, np.zeros((0, n)), np.zeros(0), np.zeros(0)), A_eq.shape[0])


def test_an_infeasible_problem_returns_nan_with_daqps_flag():
    H = np.eye(2)
    A = np.array([[1.0, 0.0], [1.0, 0.0]])
    x, flag = _box_qp(H, np.zeros(2), -np.ones(2), np.ones(2), A, np.array([0.5, -0.5]))
    assert np.isnan(x).all() and flag < 0


def test_equalities_and_bounds_hold_at_the_solution():
    H, f = np.diag([1.0, 2.0, 3.0]), np.array([-1.0, 0.0, 5.0])
    A, b = np.array([[1.0, 1.0, 1.0]]), np.array([0.3])
    x, flag = _box_qp(H, f, -0.5 * np.ones(3), 0.5 * np.ones(3), A, b)
    assert flag == 1
    assert abs(A @ x - b).max() <= 1e-12 and np.all(np.abs(x) <= 0.5 + 1e-12)
