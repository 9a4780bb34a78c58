"""The kernels' clock is perf_counter's."""

import time

import numpy as np

from rcmbench.clock import stamp


def test_a_kernel_stamp_lies_between_two_perf_counter_stamps():
    stamps = np.zeros(3, dtype=np.int64)  # one stamp, then the timespec scratch
    stamp(stamps, 0)  # compiled or loaded
    for _ in range(100):
        a = time.perf_counter_ns()
        stamp(stamps, 0)
        c = time.perf_counter_ns()
        assert a <= stamps[0] <= c
