"""numpy's own float64 ufunc loops, callable from compiled kernels: bitwise numpy's transcendentals.

numba compiles ``math.atan2``, ``np.sin`` and friends to the C library's functions; numpy calls its
own SIMD implementations (on this machine SVML's ``atan2``, which differs from glibc's by an ulp on
about 1 % of inputs). rcmbench's results are bitwise numpy's, so kernels call numpy's loop instead:
the ``dd->d`` / ``d->d`` inner loop of the ufunc, read from the ufunc object
(``PyUFuncObject.functions``, numpy's public C struct), registered with LLVM under a fixed symbol
name so cached kernels refer to it by name (as :mod:`rcmbench.control.linalg` does for LAPACK).
The loop is called on one element with the strides numpy uses for a scalar call
(``tests/test_numpy_loops.py`` compares with numpy bit for bit).
"""

from __future__ import annotations

import ctypes

import llvmlite.binding as llvm
import numpy as np
from numba import types

from rcmbench.jit import kernel

# PyUFuncObject (numpy/ufuncobject.h, 64-bit): PyObject_HEAD (16 bytes); int nin, nout, nargs,
# identity; PyUFuncGenericFunction *functions; void **data; int ntypes, reserved1; char *name, *types
_NIN, _NOUT, _NARGS, _FUNCTIONS, _DATA, _NTYPES, _NAME, _TYPES = 16, 20, 24, 32, 40, 48, 56, 64


def float64_loop(ufunc: np.ufunc) -> int:
    """Address of ``ufunc``'s inner loop for all-float64 operands (a legacy loop taking no data).

    The struct is read only after its counts and name agree with the ufunc's Python attributes, so
    a numpy with another layout fails here, loudly, instead of handing kernels a wrong pointer."""
    base = id(ufunc)
    nin, nout = ctypes.c_int.from_address(base + _NIN).value, ctypes.c_int.from_address(base + _NOUT).value
    nargs = ctypes.c_int.from_address(base + _NARGS).value
    name = ctypes.string_at(ctypes.c_void_p.from_address(base + _NAME).value)
    if (nin, nout, nargs, name) != (ufunc.nin, ufunc.nout, ufunc.nargs, ufunc.__name__.encode()):
        raise RuntimeError(f"numpy {np.__version__}: PyUFuncObject layout not the one rcmbench reads")
    ntypes = ctypes.c_int.from_address(base + _NTYPES).value
    functions = ctypes.c_void_p.from_address(base + _FUNCTIONS).value
    data = ctypes.c_void_p.from_address(base + _DATA).value
    codes = ctypes.string_at(ctypes.c_void_p.from_address(base + _TYPES).value, ntypes * nargs)
    f8 = np.dtype(np.float64).num
    for k in range(ntypes):
        if all(c == f8 for c in codes[k * nargs : (k + 1) * nargs]):
            if data and ctypes.c_void_p.from_address(data + 8 * k).value:
                raise RuntimeError(f"numpy's {ufunc.__name__} float64 loop expects data; not supported")
            return ctypes.c_void_p.from_address(functions + 8 * k).value
    raise RuntimeError(f"numpy's {ufunc.__name__} has no float64 loop")


def _loop_function(ufunc: np.ufunc) -> types.ExternalFunction:
    symbol = f"rcmbench_numpy_{ufunc.__name__}_f8"
    llvm.add_symbol(symbol, float64_loop(ufunc))
    # void loop(char **args, npy_intp const *dimensions, npy_intp const *steps, void *data)
    return types.ExternalFunction(symbol, types.void(types.voidptr, types.voidptr, types.voidptr, types.voidptr))


_arctan2 = _loop_function(np.arctan2)
_sin = _loop_function(np.sin)
_cos = _loop_function(np.cos)


@kernel
def _operands(a, b, n_args):
    """numpy's loop arguments for one element, in one int64 buffer: ``[args[3], dimensions[1],
    steps[3], a, b, result]`` (the last three as float64 bits; steps zero, as for a scalar call)."""
    buf = np.zeros(10, dtype=np.int64)
    vals = buf[7:].view(np.float64)
    vals[0], vals[1] = a, b
    base = buf.ctypes.data + 56
    buf[0] = base
    buf[1] = base + 8
    buf[n_args] = base + 16
    buf[3] = 1
    return buf


@kernel
def arctan2(y, x):
    """``np.arctan2(y, x)`` for floats [rad], numpy's loop."""
    buf = _operands(y, x, 2)
    _arctan2(buf.ctypes, buf[3:].ctypes, buf[4:].ctypes, 0)
    return buf[7:].view(np.float64)[2]


@kernel
def sin(x):
    """``np.sin(x)`` for a float, numpy's loop."""
    buf = _operands(x, 0.0, 1)
    _sin(buf.ctypes, buf[3:].ctypes, buf[4:].ctypes, 0)
    return buf[7:].view(np.float64)[2]


@kernel
def cos(x):
    """``np.cos(x)`` for a float, numpy's loop."""
    buf = _operands(x, 0.0, 1)
    _cos(buf.ctypes, buf[3:].ctypes, buf[4:].ctypes, 0)
    return buf[7:].view(np.float64)[2]
