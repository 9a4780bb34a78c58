"""Kernels calling numpy's own ufunc loops give numpy's results bit for bit."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rcmbench.numpy_loops import arctan2, cos, float64_loop, sin

finite = st.floats(allow_nan=False, allow_infinity=False)
special = (0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1e308, -1e308, 1.0, -1.0)


def _same_bits(a, b) -> bool:
    return np.float64(a).view(np.int64) == np.float64(b).view(np.int64) or (np.isnan(a) and np.isnan(b))


@given(y=finite, x=finite)
@settings(max_examples=2000, deadline=None)
def test_arctan2_is_numpys(y, x):
    assert _same_bits(arctan2(y, x), np.arctan2(y, x))


@given(x=st.floats(-1e4, 1e4))
@settings(max_examples=2000, deadline=None)
def test_sin_and_cos_are_numpys(x):
    assert _same_bits(sin(x), np.sin(x)) and _same_bits(cos(x), np.cos(x))


def test_special_values_and_a_dense_grid_are_numpys():
    with np.errstate(invalid="ignore"):  # sin(inf), cos(inf)
        for y in special:
            for x in special:
                assert _same_bits(arctan2(y, x), np.arctan2(y, x)), (y, x)
            assert _same_bits(sin(y), np.sin(y)) and _same_bits(cos(y), np.cos(y)), y
    rng = np.random.default_rng(7)
    ys, xs = rng.normal(size=(2, 5000)) * 10.0 ** rng.integers(-8, 8, size=(2, 5000))
    assert all(_same_bits(arctan2(y, x), np.arctan2(y, x)) for y, x in zip(ys, xs))


def test_the_loop_is_found_for_float64_only():
    assert float64_loop(np.arctan2) != 0
    try:
        float64_loop(np.isnat)  # no float64 loop at all
    except RuntimeError as e:
        assert "float64" in str(e)
    else:
        raise AssertionError("expected a RuntimeError")
