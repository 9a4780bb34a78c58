"""``time.perf_counter_ns`` inside compiled kernels: the C library's ``clock_gettime``.

On Linux ``perf_counter_ns`` is ``clock_gettime(CLOCK_MONOTONIC)`` (``time.get_clock_info``), so a
stamp taken in a kernel by :func:`stamp` and one taken in Python are on the same clock:
``rcmbench bench`` times the phases of the compiled step from inside it. The function is
registered with LLVM under a fixed symbol name, as :mod:`rcmbench.numpy_loops` does. (Elsewhere
than Linux ``perf_counter`` may use another clock: then the bench's per-phase split, not its
totals, would be off; ``tests/test_clock.py`` would say so.)
"""

from __future__ import annotations

import ctypes
import time

import numpy as np

from rcmbench.jit import kernel, lazy_global

CLOCK = time.CLOCK_MONOTONIC  # perf_counter's clock on Linux


def _clock_function():
    import llvmlite.binding as llvm
    from numba import types

    llvm.add_symbol("rcmbench_clock_gettime", ctypes.cast(ctypes.CDLL(None).clock_gettime, ctypes.c_void_p).value)
    # int clock_gettime(clockid_t, struct timespec *)  (timespec: two 64-bit integers on x86-64 Linux)
    return types.ExternalFunction("rcmbench_clock_gettime", types.int32(types.int32, types.voidptr))


_clock_gettime = lazy_global(_clock_function)


@kernel
def stamp(stamps, k):
    """``stamps[k]`` = nanoseconds of the monotonic clock (what ``time.perf_counter_ns()`` would
    return), with ``stamps[-2:]`` as the scratch ``timespec`` (no allocation: for timing a kernel's
    phases)."""
    ts = stamps[stamps.size - 2 :]
    _clock_gettime(np.int32(CLOCK), ts.ctypes)
    stamps[k] = ts[0] * 1_000_000_000 + ts[1]
