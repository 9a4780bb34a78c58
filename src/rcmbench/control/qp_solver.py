"""daqp, called from compiled kernels: the QP solver every bounded controller uses.

daqp solves ``min 1/2 x'Hx + f'x  s.t.  l <= x <= u (simple bounds),  bl <= A x <= bu``; rows
flagged 5 in ``sense`` are equalities. Costs in the paper are written ``x'Wx`` (no 1/2): the
factor 2 is applied here so weights mean what the paper says.

The kernels call daqp's C entry point ``daqp_quadprog`` (exported by the ``daqp`` wheel's
extension module) with daqp's default settings (``daqp_default_settings``, the defaults
``daqp.solve`` passes too), so the results are bitwise ``daqp.solve``'s without the Python call.
The structs follow daqp 0.11's ``types.h`` / ``api.h`` (x86-64 / LP64 layout):

- ``DAQPProblem`` (80 bytes): ``int n, m, ms; double *H, *f, *A, *bupper, *blower; int *sense;
  int *break_points; int nh, problem_type``;
- ``DAQPResult`` (64 bytes): ``double *x, *lam; double fval, soft_slack; int exitflag, iter,
  nodes; double solve_time, setup_time``.

``tests/control/test_qp_solver.py`` checks them against ``daqp.solve`` on random problems.
"""

from __future__ import annotations

import ctypes
from importlib.metadata import version

import numpy as np

from rcmbench.control.linalg import all_finite, any_nonzero, least_squares_terms, minus_weighted
from rcmbench.jit import inline_kernel, kernel, lazy_global

EQUALITY = 5
DAQP_LAYOUTS = ("0.11.",)  # daqp releases whose C structs have the layout below (checked at import)
SETTINGS_BYTES = 256  # more than sizeof(DAQPSettings) (160 in 0.11); filled by daqp itself


class DaqpVersionError(ImportError):
    """The installed daqp is not a release whose C struct layout rcmbench's kernels know."""


def check_daqp_version() -> str:
    """The installed daqp's version, if its C structs have the layout the kernels write; else DaqpVersionError."""
    v = version("daqp")
    if not v.startswith(DAQP_LAYOUTS):
        raise DaqpVersionError(
            f"daqp {v} is installed; rcmbench's compiled QP calls know the C structs of daqp "
            f"{', '.join(x + 'x' for x in DAQP_LAYOUTS)} only (pip install 'daqp>=0.11,<0.12')")
    return v


DAQP_VERSION = check_daqp_version()  # at import (metadata only, daqp itself is not loaded): another layout is refused here


def _daqp_function(name: str, n_args: int):
    """A C function of the daqp extension module, callable from cached kernels by symbol name
    (after :func:`check_daqp_version`: a daqp with another struct layout is refused, not called)."""
    import daqp
    import llvmlite.binding as llvm
    from numba import types

    check_daqp_version()
    address = ctypes.cast(getattr(ctypes.CDLL(daqp.__file__), name), ctypes.c_void_p).value
    symbol = f"rcmbench_{name}"
    llvm.add_symbol(symbol, address)
    return types.ExternalFunction(symbol, types.void(*([types.voidptr] * n_args)))


_quadprog = lazy_global(lambda: _daqp_function("daqp_quadprog", 3))
_default_settings = lazy_global(lambda: _daqp_function("daqp_default_settings", 1))


@kernel
def solve_qp(H2, f, A, upper, lower, m_eq):
    """daqp on ``min 1/2 x'H2 x + f'x`` s.t. the first ``n`` rows of upper/lower as simple bounds
    and ``lower[n:] <= A x <= upper[n:]``, the first ``m_eq`` of those rows equalities.

    Returns ``(x, exitflag)``; x is NaN unless daqp reports an optimal solution (flag 1) with
    finite entries."""
    H2, f, A = np.ascontiguousarray(H2), np.ascontiguousarray(f), np.ascontiguousarray(A)
    upper, lower = np.ascontiguousarray(upper), np.ascontiguousarray(lower)
    n = H2.shape[0]
    m = upper.size
    mA = A.shape[0]
    # one 8-byte buffer: DAQPProblem (80 bytes), DAQPResult (64), settings, sense (int32 x m), then
    # x and the multipliers (float64)
    n_sense = (max(m, 1) + 1) // 2
    o_x = 10 + 8 + SETTINGS_BYTES // 8 + n_sense
    buf = np.zeros(o_x + n + max(m, 1), dtype=np.int64)
    problem, result, settings = buf[0:10], buf[10:18], buf[18 : 18 + SETTINGS_BYTES // 8]
    sense = buf[18 + SETTINGS_BYTES // 8 : o_x].view(np.int32)
    for i in range(m_eq):
        sense[m - mA + i] = EQUALITY
    xl = buf[o_x:].view(np.float64)
    x, lam = xl[:n], xl[n:]
    p32 = problem.view(np.int32)
    p32[0], p32[1], p32[2] = n, m, m - mA
    problem[2] = H2.ctypes.data
    problem[3] = f.ctypes.data
    problem[4] = A.ctypes.data if mA else 0
    problem[5] = upper.ctypes.data if m else 0
    problem[6] = lower.ctypes.data if m else 0
    problem[7] = sense.ctypes.data if m else 0
    result[0] = x.ctypes.data
    result[1] = lam.ctypes.data if m else 0
    _default_settings(settings.ctypes)
    _quadprog(result.ctypes, problem.ctypes, settings.ctypes)
    flag = result.view(np.int32)[8]
    # every buffer daqp saw through a raw pointer is used after the call, so none is freed before
    if _sizes(H2, f, A, upper, lower, buf) < 0 or flag != 1 or not all_finite(x):
        x[:] = np.nan
    return x, flag


@solve_qp.interpreted
def _solve_qp_with_daqp_solve(H2, f, A, upper, lower, m_eq):
    """:func:`solve_qp` through daqp's Python API (``daqp.solve``, the same C solver and settings)."""
    import daqp

    n, m = H2.shape[0], upper.size
    sense = np.zeros(m, dtype=np.intc)
    sense[m - A.shape[0] : m - A.shape[0] + m_eq] = EQUALITY
    x, _, flag, _ = daqp.solve(np.ascontiguousarray(H2, dtype=float), np.ascontiguousarray(f, dtype=float),
                               np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(upper, dtype=float),
                               np.ascontiguousarray(lower, dtype=float), sense)
    x = np.array(x, dtype=float).reshape(n)
    if flag != 1 or not np.isfinite(x).all():
        x[:] = np.nan
    return x, int(flag)


@inline_kernel
def _sizes(H2, f, A, upper, lower, buf):
    return H2.size + f.size + A.size + upper.size + lower.size + buf.size


@kernel
def daqp_arrays(H, f, lb, ub, A_eq, b_eq, A_in, l_in, u_in):
    """``(2H, f, [A_eq; A_in], [ub; b_eq; u_in], [lb; b_eq; l_in])``: daqp's problem for
    ``min x'Hx + f'x`` (paper scaling) s.t. the box, ``A_eq x = b_eq``, ``l_in <= A_in x <= u_in``."""
    n = H.shape[0]
    H2 = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            H2[i, j] = 2.0 * H[i, j]
    A, upper, lower = daqp_rows(lb, ub, A_eq, b_eq, b_eq, A_in, l_in, u_in)
    return H2, f.copy(), A, upper, lower


@inline_kernel
def daqp_rows(lb, ub, A1, l1, u1, A2, l2, u2):
    """daqp's constraint arrays for the box ``lb <= x <= ub`` and the rows ``l1 <= A1 x <= u1``,
    ``l2 <= A2 x <= u2`` (equalities: the same vector as both bounds; either block may have no
    rows): ``(A, upper, lower) = ([A1; A2], [ub; u1; u2], [lb; l1; l2])``. (Element loops: numba's
    ``concatenate`` of small arrays costs more than the QP's set-up.)"""
    n, m1, m2 = lb.size, A1.shape[0], A2.shape[0]
    A = np.empty((m1 + m2, n))
    upper = np.empty(n + m1 + m2)
    lower = np.empty(n + m1 + m2)
    for i in range(n):
        upper[i], lower[i] = ub[i], lb[i]
    for i in range(m1):
        for j in range(n):
            A[i, j] = A1[i, j]
        upper[n + i], lower[n + i] = u1[i], l1[i]
    for i in range(m2):
        for j in range(n):
            A[m1 + i, j] = A2[i, j]
        upper[n + m1 + i], lower[n + m1 + i] = u2[i], l2[i]
    return A, upper, lower


@inline_kernel
def doubled_plus_diagonal(H, d):
    """``2 (H + diag(d))`` written into H (a temporary of the caller's): the paper's ``x'(H + W)x``
    in daqp's ``1/2 x'H2 x`` scaling, with numpy's operations (``H + np.diag(d)``, then ``2.0 *``)."""
    n = H.shape[0]
    for i in range(n):
        for j in range(n):
            H[i, j] = 2.0 * (H[i, j] + (d[i] if i == j else 0.0))
    return H


@inline_kernel
def effort_cost(W_u, u_pref):
    """daqp's ``(H2, f)`` of the cost ``(x - u_pref)' W_u (x - u_pref)``: ``(2 diag(W_u), -2 W_u u_pref)``."""
    n = W_u.size
    H2 = np.zeros((n, n))
    for i in range(n):
        H2[i, i] = 2.0 * W_u[i]
    return H2, minus_weighted(np.zeros(n), W_u, u_pref)


@inline_kernel
def tracking_cost(J, b, w, W_u, u_pref):
    """daqp's ``(H2, f)`` of the cost ``||J x - b||^2_w + (x - u_pref)' W_u (x - u_pref)``:
    ``(2 (J'WJ + W_u), -2 J'Wb - 2 W_u u_pref)``."""
    H, f = least_squares_terms(J, b, w)
    if any_nonzero(u_pref):
        f = minus_weighted(f, W_u, u_pref)
    return doubled_plus_diagonal(H, W_u), f
