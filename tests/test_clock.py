"""The kernels' clock: the cycle counter, converted to perf_counter's nanoseconds."""

import math
import time

import numpy as np

from rcmbench.clock import ns_per_tick, ticks


def test_a_kernel_interval_matches_the_perf_counter_interval_around_it():
    rate = ns_per_tick()
    assert math.isfinite(rate) and rate > 0.0
    stamps = np.zeros(2, dtype=np.int64)
    stamps[0] = ticks()  # compiled or loaded
    for _ in range(20):  # the two stamps lie between b and d (at least) and between a and c (at most)
        a = time.perf_counter_ns()
        stamps[0] = ticks()
        b = time.perf_counter_ns()
        while time.perf_counter_ns() - b < 1_000_000:  # 1 ms
            pass
        d = time.perf_counter_ns()
        stamps[1] = ticks()
        c = time.perf_counter_ns()
        inside = (stamps[1] - stamps[0]) * rate
        assert (d - b) * 0.99 <= inside <= (c - a) * 1.01, (a, b, d, c, inside)


def test_stamps_increase():
    stamps = np.zeros(50, dtype=np.int64)
    for k in range(50):
        stamps[k] = ticks()
    assert np.all(np.diff(stamps) >= 0) and stamps[-1] > stamps[0]
