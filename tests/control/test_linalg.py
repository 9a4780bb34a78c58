"""The compiled linear algebra agrees with numpy's to round-off (same LAPACK routines, other call paths)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rcmbench.control.linalg import (
    PINV_RCOND,
    add_diagonal,
    add_identity,
    all_finite,
    identity_minus,
    least_squares_terms,
    pinv,
    singular_values,
)

shapes = st.tuples(st.integers(1, 9), st.integers(1, 9))


def _matrix(seed, shape, rank_deficient):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=shape)
    if rank_deficient and shape[1] > 1:
        A[:, 0] = A[:, 1] * 1e-3 + A[:, 0] * 1e-9
    return A


@given(seed=st.integers(0, 2**32 - 1), shape=shapes, rank_deficient=st.booleans())
@settings(max_examples=200, deadline=None)
def test_pinv_is_numpys(seed, shape, rank_deficient):
    A = _matrix(seed, shape, rank_deficient)
    want = np.linalg.pinv(A, rcond=PINV_RCOND)
    np.testing.assert_allclose(pinv(A), want, rtol=0, atol=1e-9 * max(1.0, np.abs(want).max()))


def test_pinv_of_an_empty_matrix_is_empty():
    assert pinv(np.zeros((0, 3))).shape == (3, 0)


@given(seed=st.integers(0, 2**32 - 1), shape=shapes, rank_deficient=st.booleans())
@settings(max_examples=200, deadline=None)
def test_singular_values_are_numpys(seed, shape, rank_deficient):
    A = _matrix(seed, shape, rank_deficient)
    want = np.linalg.svd(A, compute_uv=False)
    np.testing.assert_allclose(singular_values(A), want, rtol=0, atol=1e-12 * want.max())


def test_singular_values_of_a_non_finite_matrix_are_nan():
    assert np.isnan(singular_values(np.array([[1.0, np.nan], [0.0, 1.0]]))).all()


@given(seed=st.integers(0, 2**32 - 1), m=st.integers(2, 8), n=st.integers(2, 8))
@settings(max_examples=100, deadline=None)
def test_least_squares_terms_are_numpys(seed, m, n):
    """(A single row or column is both C- and F-ordered in numpy, which then takes the other BLAS
    kernel; the controllers' Jacobians always have at least two of each.)"""
    rng = np.random.default_rng(seed)
    J, b, w = rng.normal(size=(m, n)), rng.normal(size=m), rng.random(m)
    H, f = least_squares_terms(J, b, w)
    JW = J.T * w
    np.testing.assert_array_equal(H, JW @ J)
    np.testing.assert_array_equal(f, -2.0 * (JW @ b))


def test_all_finite():
    assert all_finite(np.ones((2, 3))) and all_finite(np.zeros(0))
    assert not all_finite(np.array([1.0, np.nan])) and not all_finite(np.array([[np.inf]]))


def _bits(a):
    return np.ascontiguousarray(a).view(np.int64)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), zeros=st.booleans())
@settings(max_examples=200, deadline=None)
def test_diagonal_helpers_are_numpys_to_the_sign_of_zero(seed, n, zeros):
    rng = np.random.default_rng(seed)
    H, d = rng.normal(size=(n, n)), rng.random(n)
    if zeros:  # -0.0 + 0.0 is +0.0: the helpers must add the zeros numpy adds
        H[rng.random((n, n)) < 0.5] = -0.0
    c = float(rng.random()) + 1e-12
    np.testing.assert_array_equal(_bits(add_diagonal(H.copy(), d)), _bits(H + np.diag(d)))
    np.testing.assert_array_equal(_bits(add_identity(H.copy(), c)), _bits(H + c * np.eye(n)))
    np.testing.assert_array_equal(_bits(identity_minus(H.copy())), _bits(np.eye(n) - H))


@given(seed=st.integers(0, 2**32 - 1), r=st.integers(1, 9), n=st.integers(1, 9), deficient=st.booleans())
@settings(max_examples=300, deadline=None)
def test_the_engines_singular_values_are_lapacks(seed, r, n, deficient):
    """The engine's one-sided Jacobi (the trace's sigma_min, sigma_max) against LAPACK's SVD, on
    matrices with rows scaled over six decades (J_t's px rows beside J_rcm's m rows) and rank-deficient
    ones: within round-off of sigma_max."""
    from rcmbench import _engine

    rng = np.random.default_rng(seed)
    A = rng.normal(size=(r, n)) * np.exp(rng.normal(size=(r, 1)) * 3.0)
    if deficient and min(r, n) > 1:
        A[-1] = 2.0 * A[0]
    s, ref = _engine.singular_values(A), np.linalg.svd(A, compute_uv=False)
    np.testing.assert_allclose(s, ref, rtol=0.0, atol=1e-13 * ref.max())
    assert np.all(np.diff(s) <= 0.0)
    assert np.isnan(_engine.singular_values(np.full((2, 3), np.nan))).all() and _engine.singular_values(np.zeros((0, 3))).size == 0
