"""The compiled linear algebra gives numpy's results bit for bit (the traces' reproducibility rests on it)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from rcmbench.control.linalg import (
    PINV_RCOND,
    add_diagonal,
    add_identity,
    all_finite,
    identity_minus,
    least_squares_terms,
    _dgesdd,
    numpy_sum,
    pinv,
    singular_values,
    svd_work,
    thin_svd,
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
    np.testing.assert_array_equal(pinv(A), np.linalg.pinv(A, rcond=PINV_RCOND))


@given(seed=st.integers(0, 2**32 - 1), shape=shapes, rank_deficient=st.booleans(), fortran=st.booleans())
@settings(max_examples=200, deadline=None)
def test_thin_svd_is_numpys(seed, shape, rank_deficient, fortran):
    A = _matrix(seed, shape, rank_deficient)
    A = np.asfortranarray(A) if fortran else A
    before = A.copy()
    for got, want in zip(thin_svd(A), np.linalg.svd(A, full_matrices=False)):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(A, before)  # dgesdd works on a copy


@njit
def _queried_work(m, n):
    k = min(m, n)
    a, s, u, vt = np.ones((n, m)).T.copy(), np.empty(k), np.empty((k, m)), np.empty((n, k))
    q, iwork = np.empty(1), np.empty(8 * k, dtype=np.int32)
    dims, jobz = np.array([m, n, m, m, k, -1, 0], dtype=np.int32), np.array([83], dtype=np.uint8)
    _dgesdd(jobz.ctypes, dims[0:].ctypes, dims[1:].ctypes, a.ctypes, dims[2:].ctypes, s.ctypes, u.ctypes,
            dims[3:].ctypes, vt.ctypes, dims[4:].ctypes, q.ctypes, dims[5:].ctypes, iwork.ctypes, dims[6:].ctypes)
    return q[0]


def test_the_svd_workspace_covers_lapacks_optimum():
    """thin_svd skips dgesdd's workspace query: its fixed workspace must be at least the optimum."""
    for m in range(1, 17):
        for n in range(1, 17):
            assert svd_work(m, n) >= _queried_work(m, n), (m, n)


def test_thin_svd_refuses_non_finite_input():
    with pytest.raises(np.linalg.LinAlgError):
        thin_svd(np.array([[1.0, np.nan], [0.0, 1.0]]))


@given(seed=st.integers(0, 2**32 - 1), shape=shapes, rank_deficient=st.booleans())
@settings(max_examples=200, deadline=None)
def test_singular_values_are_numpys(seed, shape, rank_deficient):
    A = _matrix(seed, shape, rank_deficient)
    np.testing.assert_array_equal(singular_values(A), np.linalg.svd(A, compute_uv=False))


@given(a=st.lists(st.floats(-1e6, 1e6), min_size=0, max_size=200))
@settings(max_examples=200, deadline=None)
def test_numpy_sum_is_numpys_pairwise_sum(a):
    x = np.array(a, dtype=float)
    assert numpy_sum(x) == np.sum(x)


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
