"""Compiled kernels: numba ``njit`` with rcmbench's settings, compiled on first use.

``@kernel`` makes a :class:`Kernel`: importing a module that defines kernels imports neither numba
nor llvmlite (validating a scenario loads the model modules, which stay light). The first call
imports numba, binds the kernels and :func:`lazy_global` objects the function refers to (its
module's globals, and attributes of modules it names) to their compiled forms, and compiles it:
so a run compiles only the kernels it calls. ``NUMBA_DISABLE_JIT=1`` runs every kernel as plain
Python, for debugging (kernels that call C functions give an interpreted form,
:meth:`Kernel.interpreted`); ``tests/test_jit.py`` checks it gives the compiled traces to round-off.

``cache=True`` keeps the package's compiled machine code next to its sources (``__pycache__``;
numba falls back to a user cache folder when that is read-only). IEEE semantics are kept (no
``fastmath``) and floating-point errors follow numpy (``error_model="numpy"``: 1/0 is inf, not an
exception). Kernels compile at LLVM ``-O1`` unless ``NUMBA_OPT`` is set (and numba was not imported before
rcmbench): they spend their time in BLAS, LAPACK and daqp, so ``-O1`` runs as fast as ``-O3``.

numba keys a cached kernel on its own file only: a kernel that calls a kernel of another module
would keep the old callee after that module changed. So every cache is dropped when a module
*with compiled code* changes (:func:`drop_stale_caches`, at import); editing any other module
(the CLI, the report, ...) recompiles nothing. A kernel of another package (a plug-in's) is not
cached on its own: its cache would keep the rcmbench kernels it calls as they were when it was
written, which no change of rcmbench drops. The step composed with it is cached, among the
package's (named by the plug-in's source, :func:`parts_digest`), so a plug-in part compiles only
when that step does, or when it is called from Python.

:func:`inline_kernel` marks small helpers on the hot path: numba inlines them into their callers
before optimising, so the reference counting of the arrays crossing the call is pruned.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import types
from pathlib import Path

if "numba" not in sys.modules:
    os.environ.setdefault("NUMBA_OPT", "1")

PACKAGE = Path(__file__).resolve().parent
STAMP = PACKAGE / "__pycache__" / "numba-sources.sha1"
MARKERS = (b"@kernel", b"@inline_kernel", b"lazy_global(", b"specialize(")  # what defines compiled code in a module


def compiled_sources(package: Path = PACKAGE) -> list[Path]:
    """The package's modules that define compiled code (kernels, or objects kernels bind)."""
    out = []
    for f in sorted(package.rglob("*.py")):
        try:
            text = f.read_bytes()
        except OSError:
            continue
        if any(m in text for m in MARKERS) and f.name != "jit.py":
            out.append(f)
    return out


def sources_fingerprint(package: Path = PACKAGE) -> str:
    """A digest of the path, size and modification time of every module with compiled code."""
    h = hashlib.sha1()
    for f in compiled_sources(package):
        st = f.stat()
        h.update(f"{f.relative_to(package)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def drop_stale_caches(package: Path = PACKAGE, stamp: Path = STAMP) -> bool:
    """Delete the package's numba cache files (``__pycache__/*.nbi``, ``*.nbc``) when a module with
    compiled code changed since they were written; returns whether it did."""
    fp = sources_fingerprint(package)
    try:
        if stamp.is_file() and stamp.read_text() == fp:
            return False
        for f in package.rglob("__pycache__/*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(fp)
        tmp.replace(stamp)
        return True
    except OSError:  # a read-only install: numba's own per-file keys still apply
        return False


drop_stale_caches()

class Kernel:
    """A function compiled by numba on first use; calling it calls the compiled form."""

    def __init__(self, fn, inline: bool = False):
        functools.update_wrapper(self, fn)
        self.py_func = fn
        self.inline = inline
        self._dispatcher = None
        self._interpreted = None

    def interpreted(self, fn):
        """Decorator: ``fn`` is this kernel's form when numba is disabled (``NUMBA_DISABLE_JIT=1``),
        for kernels whose compiled body calls C functions that Python cannot (``daqp_quadprog``)."""
        self._interpreted = fn
        return fn

    @property
    def dispatcher(self):
        """numba's dispatcher for this function (created, with its callees bound, on first use)."""
        if self._dispatcher is None:
            from numba import config, njit

            if config.DISABLE_JIT and self._interpreted is not None:
                self._dispatcher = self._interpreted
                return self._dispatcher
            opts = dict(cache=is_ours(self.py_func.__module__), nogil=True, error_model="numpy")
            if self.inline:
                opts["inline"] = "always"
            # the dispatcher first (numba compiles at the first call, not here), then its callees:
            # a kernel that names itself, or two that name each other, find it already made
            self._dispatcher = njit(**opts)(self.py_func)
            _bind_globals(self.py_func)
        return self._dispatcher

    def __call__(self, *args):
        return self.dispatcher(*args)

    def __repr__(self) -> str:
        return f"<kernel {self.py_func.__module__}.{self.py_func.__qualname__}>"


class LazyGlobal:
    """A module-level object kernels use (an external C function, a numba type) made on first use."""

    def __init__(self, factory):
        self.factory = factory
        self._value = None

    @property
    def value(self):
        if self._value is None:
            self._value = self.factory()
        return self._value


def lazy_global(factory) -> LazyGlobal:
    """``factory()``'s result, made when the first kernel that names this global is compiled."""
    return LazyGlobal(factory)


def _compiled_form(obj):
    if isinstance(obj, Kernel):
        return obj.dispatcher
    if isinstance(obj, LazyGlobal):
        return obj.value
    return None


def _names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= _names(c)
    return names


def _bind_globals(fn) -> None:
    """Replace, in ``fn``'s module, every global kernel or lazy global ``fn`` names by its compiled
    form (and likewise attributes of modules it names): what numba sees when it types ``fn``."""
    g = fn.__globals__
    names = _names(fn.__code__)
    for name in names:
        value = g.get(name)
        compiled = _compiled_form(value)
        if compiled is not None:
            g[name] = compiled
        elif isinstance(value, types.ModuleType):
            for attr in names:
                compiled = _compiled_form(getattr(value, attr, None))
                if compiled is not None:
                    setattr(value, attr, compiled)


def is_ours(module_name: str) -> bool:
    """Whether a module is this package's (its compiled code's caches are :func:`drop_stale_caches`'s)."""
    return module_name == __package__ or module_name.startswith(f"{__package__}.")


def source_digest(module_name: str) -> str:
    """The first 10 hex digits of the sha1 of a module's source file (of no bytes when it has none)."""
    module = sys.modules.get(module_name)
    source = Path(getattr(module, "__file__", "") or "")
    return hashlib.sha1(source.read_bytes() if source.is_file() else b"").hexdigest()[:10]


def parts_digest(bound: dict) -> str:
    """A digest of the sources of the kernels among ``bound`` that live outside this package (a
    plug-in's), and of the parts those were specialised with, recursively; empty when every part is
    the package's own (:func:`drop_stale_caches` watches those)."""
    found: list[str] = []

    def visit(parts: dict) -> None:
        for value in parts.values():
            if isinstance(value, Kernel):
                module = value.py_func.__module__
                if not is_ours(module):
                    found.append(f"{module}:{source_digest(module)}")
                visit(getattr(value, "parts", {}))

    visit(bound)
    return hashlib.sha1(";".join(sorted(found)).encode()).hexdigest()[:10] if found else ""


def specialize(fn, suffix: str | None = None, compiled: bool = True, name: str | None = None, **bound):
    """``fn`` with the global names ``bound`` meaning the given parts: one orchestration, one set of
    parts. Compiled (a :class:`Kernel`, compiled for those parts only and cached under its own name,
    ``<fn>__<suffix>`` or ``name``, exactly one of them given, followed by ``__<digest>`` of the
    plug-in parts among ``bound`` (:func:`parts_digest`): numba keys a cache on the function's file
    and qualified name, so a changed plug-in part is a new name, never a stale cache), or, with
    ``compiled=False``, the plain Python function (parts in plain Python; the kernels it names are
    called compiled). ``fn`` is a plain function whose ``bound`` names are placeholders in its module;
    the kernel's ``parts`` are ``bound``."""
    if (suffix is None) == (name is None):
        raise TypeError(f"specialize({fn.__name__}, ...) needs a suffix or a name, exactly one of them")
    digest = parts_digest(bound)
    tail = f"__{digest}" if digest else ""
    g = dict(fn.__globals__)
    g.update(bound)
    copy = types.FunctionType(fn.__code__, g, (name or f"{fn.__name__}__{suffix}") + tail, fn.__defaults__,
                              fn.__closure__)
    copy.__qualname__ = (name or f"{fn.__qualname__}__{suffix}") + tail
    copy.__module__ = fn.__module__
    copy.__doc__ = fn.__doc__
    if not compiled:
        return copy
    k = Kernel(copy)
    k.parts = bound
    return k


def kernel(fn) -> Kernel:
    """Compile ``fn`` in nopython mode on first use, cached, without the GIL, with numpy's error model."""
    return Kernel(fn)


def inline_kernel(fn) -> Kernel:
    """:func:`kernel`, inlined into its callers at numba's IR level: for small helpers on the hot
    path, whose callers' reference counting is then pruned across the call."""
    return Kernel(fn, inline=True)
