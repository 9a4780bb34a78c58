"""The linear algebra every law in rcmbench uses, compiled (callable from Python and kernels).

Products go through BLAS (``np.dot``, with numpy's operand layouts: matrix-vector kernels sum in
a layout-dependent order) and the SVD through LAPACK ``gesdd``, as numpy's ``@`` and
``np.linalg.svd`` do, and sums follow numpy's pairwise order: results are bitwise numpy's.
"""

from __future__ import annotations

import llvmlite.binding as llvm
import numpy as np
from numba import types
from numba.extending import get_cython_function_address

from rcmbench.jit import inline_kernel, kernel

PINV_RCOND = 1e-10  # singular values below this fraction of the largest count as zero


@kernel
def pinv(A):
    """Moore-Penrose pseudoinverse with a numerical-rank cut-off ``PINV_RCOND`` (no damping).

    The steps of ``np.linalg.pinv(A, rcond=PINV_RCOND)`` for a real 2-D array: SVD, singular
    values below the cut-off set to zero, the others inverted, ``V diag(1/s) U'``.
    """
    m, n = A.shape
    if m == 0 or n == 0:
        return np.zeros((n, m))
    u, s, vt = thin_svd(A)
    cut = PINV_RCOND * s.max()
    for i in range(s.size):
        s[i] = 1.0 / s[i] if s[i] > cut else 0.0
    return np.dot(vt.T, s.reshape(-1, 1) * u.T)


@inline_kernel
def add_diagonal(H, d):
    """``H + np.diag(d)``, written into H (a temporary of the caller's) and returned: every entry
    gets ``H_ij + D_ij``, zeros added off the diagonal as numpy does (-0.0 becomes +0.0)."""
    n, m = H.shape
    for i in range(n):
        for j in range(m):
            H[i, j] = H[i, j] + (d[i] if i == j else 0.0)
    return H


@inline_kernel
def add_identity(H, c):
    """``H + c * np.eye(n)`` for a finite c > 0 (``c * 0.0`` is +0.0, added off the diagonal),
    written into H (a temporary of the caller's) and returned."""
    n, m = H.shape
    for i in range(n):
        for j in range(m):
            H[i, j] = H[i, j] + (c if i == j else 0.0)
    return H


@inline_kernel
def identity_minus(M):
    """``np.eye(n) - M`` for a square M, written into M (a temporary of the caller's) and returned."""
    n = M.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = (1.0 if i == j else 0.0) - M[i, j]
    return M


@kernel
def numpy_sum(a):
    """``np.sum`` of a contiguous 1-D array in numpy's own (pairwise) order, for up to 128 entries."""
    n = a.size
    if n > 128:
        return np.sum(a)
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r = a[:8].copy()
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[i]
        i += 1
    return res


@inline_kernel
def all_finite(x):
    """Every entry finite (no NaN, no inf)."""
    for v in x.ravel():
        if not np.isfinite(v):
            return False
    return True


@inline_kernel
def least_squares_terms(J, b, w):
    """``||J x - b||^2_W = x'(J'WJ)x - 2 (J'Wb)'x + const``: returns ``(J'WJ, -2 J'Wb)``."""
    JW = weighted_transpose(J, w)
    f = np.dot(JW, b)
    f *= -2.0
    return np.dot(JW, J), f


@inline_kernel
def weighted_transpose(J, w):
    """``J' diag(w)`` as a column-major (transposed) view, numpy's layout for ``J.T * w``: BLAS
    matrix-vector products depend on the layout, and rcmbench's results are bitwise numpy's
    (for J with at least two rows and two columns, as every controller's Jacobian)."""
    return (J * w.reshape(-1, 1)).T


def _lapack(name: str, n_args: int) -> types.ExternalFunction:
    """A LAPACK routine from scipy's ``cython_lapack``, callable from (cached) kernels: its address
    is registered with LLVM under a fixed symbol name, so compiled code refers to it by name."""
    symbol = f"rcmbench_{name}"
    llvm.add_symbol(symbol, get_cython_function_address("scipy.linalg.cython_lapack", name))
    return types.ExternalFunction(symbol, types.void(*([types.voidptr] * n_args)))


_dgesdd = _lapack("dgesdd", 14)
SVD_BLOCK = 64  # more than LAPACK's block size for dgesdd's steps here (ilaenv: 32)


@inline_kernel
def svd_work(m, n):
    """A ``dgesdd`` (jobz = 'S') workspace at least LAPACK's optimum, without a workspace query:
    more workspace than the optimum takes the same path with the same block sizes, so the results
    are those of the queried size (``tests/control/test_linalg.py`` checks both)."""
    k, mx = min(m, n), max(m, n)
    return 4 * k * k + 7 * k + 2 * SVD_BLOCK * (mx + k)


@inline_kernel
def _pad(size):
    """``size`` rounded up to whole 64-byte lines of float64."""
    return (size + 7) // 8 * 8


@kernel
def thin_svd(A):
    """``np.linalg.svd(A, full_matrices=False)`` for a real matrix with no empty dimension:
    ``(U, s, Vt)`` from LAPACK ``dgesdd`` with jobz = 'S', the routine, arguments and output
    layouts of numpy's (and numba's) svd, with the workspace of :func:`svd_work` instead of a
    workspace query (which costs a third of the call for small matrices)."""
    m, n = A.shape
    k = min(m, n)
    for v in A.flat:
        if not np.isfinite(v):
            raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    lwork = svd_work(m, n)
    # one float buffer: A's Fortran copy (dgesdd overwrites its input), s, U, Vt, the workspace;
    # each part starts on a 64-byte boundary of the buffer, as separate allocations would
    o_s = _pad(m * n)
    o_u = o_s + _pad(k)
    o_vt = o_u + _pad(k * m)
    o_w = o_vt + _pad(n * k)
    buf = np.empty(o_w + lwork)
    a = buf[: m * n].reshape(n, m).T
    for i in range(m):
        for j in range(n):
            a[i, j] = A[i, j]
    s = buf[o_s : o_s + k]
    u = buf[o_u : o_u + k * m].reshape(k, m)  # Fortran m x k, leading dimension m
    vt = buf[o_vt : o_vt + n * k].reshape(n, k)  # Fortran k x n, leading dimension k
    work = buf[o_w:]
    # one int32 buffer: m, n, lda, ldu, ldvt, lwork, info, jobz ('S' as its first byte), iwork
    ints = np.empty(8 + 8 * k, dtype=np.int32)
    ints[0], ints[1], ints[2], ints[3], ints[4], ints[5], ints[6], ints[7] = m, n, m, m, k, lwork, 0, 83
    _dgesdd(ints[7:].ctypes, ints[0:].ctypes, ints[1:].ctypes, a.ctypes, ints[2:].ctypes, s.ctypes, u.ctypes,
            ints[3:].ctypes, vt.ctypes, ints[4:].ctypes, work.ctypes, ints[5:].ctypes, ints[8:].ctypes,
            ints[6:].ctypes)
    if ints[6] > 0:
        raise np.linalg.LinAlgError("SVD did not converge.")
    return u.T, s, vt.T


@kernel
def singular_values(A):
    """Singular values of A, largest first: LAPACK ``dgesdd`` without vectors (``jobz = 'N'``), the
    routine ``np.linalg.svd(A, compute_uv=False)`` calls (numba's own svd always computes vectors,
    a different path with different round-off)."""
    m, n = A.shape
    k = min(m, n)
    s = np.empty(k)
    if k == 0:
        return s
    a = np.asfortranarray(A)
    lwork = 3 * k + max(max(m, n), 7 * k)  # LAPACK's minimum for jobz = 'N' (no workspace query)
    dims = np.array([m, n, m, 1, 1, lwork, 0], dtype=np.int32)  # m, n, lda, ldu, ldvt, lwork, info
    work = np.empty(lwork)
    iwork = np.empty(8 * k, dtype=np.int32)
    dummy = np.empty(1)
    jobz = np.array([78], dtype=np.uint8)  # 'N'
    _dgesdd(jobz.ctypes, dims[0:].ctypes, dims[1:].ctypes, a.ctypes, dims[2:].ctypes, s.ctypes, dummy.ctypes,
            dims[3:].ctypes, dummy.ctypes, dims[4:].ctypes, work.ctypes, dims[5:].ctypes, iwork.ctypes,
            dims[6:].ctypes)
    if dims[6] != 0:
        s[:] = np.nan
    return s
