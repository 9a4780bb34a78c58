"""A clock inside compiled kernels: the processor's cycle counter, in nanoseconds.

:func:`ticks` reads LLVM's ``llvm.readcyclecounter`` (``rdtsc`` on x86-64, the virtual counter
on AArch64) through numba's public ``@intrinsic`` extension API: no C library call, no ctypes, on
any operating system. :func:`ns_per_tick` converts ticks to nanoseconds, measured once per
process against ``time.perf_counter_ns`` (over :data:`CALIBRATION_NS`, each end read as the
least-interrupted of a few paired readings, so a busy machine does not skew it). The counters of current
x86-64 and AArch64 processors tick at a constant rate whatever the core's frequency; where the
target has no counter LLVM returns 0, :func:`ns_per_tick` is NaN and so is every phase timed
with it (``rcmbench bench``'s breakdown, the trace's ``solve_us``), never a wrong number. With
``NUMBA_DISABLE_JIT=1`` the ticks are ``perf_counter_ns`` itself.
"""

from __future__ import annotations

import math
import time
from functools import lru_cache

from rcmbench.jit import kernel, lazy_global

CALIBRATION_NS = 20_000_000  # [ns] span of perf_counter time over which the tick rate is measured


def _cycle_counter_intrinsic():
    from numba import types
    from numba.extending import intrinsic

    from llvmlite import ir

    @intrinsic
    def cycle_counter(typingctx):
        def codegen(context, builder, signature, args):
            fn = builder.module.declare_intrinsic("llvm.readcyclecounter", fnty=ir.FunctionType(ir.IntType(64), []))
            return builder.call(fn, [])

        return types.int64(), codegen

    return cycle_counter


_cycle_counter = lazy_global(_cycle_counter_intrinsic)


@kernel
def ticks():
    """The cycle counter now [ticks] (a kernel times its phases with ``stamps[k] = ticks()``: no
    allocation, and no copy compiled per constant ``k``)."""
    return _cycle_counter()


@ticks.interpreted
def _ticks_in_python():
    return time.perf_counter_ns()


def _paired_reading(tries: int = 7) -> tuple[float, int]:
    """(perf_counter_ns, ticks) read together: of ``tries`` readings of the counter, the one whose
    bracketing perf_counter reads are closest (a reading the scheduler interrupted is discarded),
    with the bracket's midpoint."""
    best = None
    for _ in range(tries):
        a = time.perf_counter_ns()
        c = ticks()
        b = time.perf_counter_ns()
        if best is None or b - a < best[0]:
            best = (b - a, 0.5 * (a + b), c)
    return best[1], best[2]


@lru_cache(maxsize=1)
def ns_per_tick() -> float:
    """Nanoseconds per tick of :func:`ticks`' counter (NaN when the target has none)."""
    ticks()  # compiled or loaded before timing
    t0, c0 = _paired_reading()
    while time.perf_counter_ns() - t0 < CALIBRATION_NS:
        pass
    t1, c1 = _paired_reading()
    return (t1 - t0) / (c1 - c0) if c1 > c0 else math.nan
