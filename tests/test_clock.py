"""The kernels' clock is perf_counter's."""

import time

from rcmbench.clock import monotonic_ns


def test_a_kernel_stamp_lies_between_two_perf_counter_stamps():
    monotonic_ns()  # compiled or loaded
    for _ in range(100):
        a = time.perf_counter_ns()
        b = monotonic_ns()
        c = time.perf_counter_ns()
        assert a <= b <= c
