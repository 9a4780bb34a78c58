"""The command box and s_dot_des are numpy's expressions, bit for bit (signed zeros, inf, NaN included)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rcmbench.control.base import command_bounds, velocity_bounds


def _bits(a):
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 9), dt=st.sampled_from([0.01, 0.05, 0.1]),
       edge=st.sampled_from(["none", "inf", "at_bound", "negative_zero", "nan"]))
@settings(max_examples=300, deadline=None)
def test_the_box_and_the_desired_rate_are_numpys(seed, n, dt, edge):
    rng = np.random.default_rng(seed)
    u, u_min, u_max, udot_max = rng.normal(size=n), -2 * rng.random(n), 2 * rng.random(n), rng.random(n)
    if edge == "inf":
        u_min[0], u_max[-1], udot_max[0] = -np.inf, np.inf, np.inf
    elif edge == "at_bound":
        u[0] = u_min[0]
    elif edge == "negative_zero":
        u = -0.0 * np.abs(u)
    elif edge == "nan":
        u[0] = np.nan
    K_s, s, s_des = rng.random(4), rng.normal(size=4), rng.normal(size=4)
    with np.errstate(invalid="ignore"):
        ub = np.minimum(udot_max, (u_max - u) / dt)
        lb = np.minimum(np.maximum(-udot_max, (u_min - u) / dt), ub)
    got_lb, got_ub = velocity_bounds(u, u_min, u_max, udot_max, dt)
    np.testing.assert_array_equal(_bits(got_lb), _bits(lb))
    np.testing.assert_array_equal(_bits(got_ub), _bits(ub))
    *_, sdot = command_bounds(u, u_min, u_max, udot_max, dt, K_s, s, s_des)
    np.testing.assert_array_equal(_bits(sdot), _bits(-K_s * (s - s_des)))
