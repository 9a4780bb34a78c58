"""The one place compiled kernels are configured: numba ``njit`` with rcmbench's settings.

``cache=True`` keeps compiled machine code next to the sources (``__pycache__``; numba falls back
to a user cache folder when that is read-only), so only the first process after an install pays
the compile time. IEEE semantics are kept (no ``fastmath``, so no fused multiply-adds) and
floating-point errors follow numpy (``error_model="numpy"``: 1/0 is inf, not an exception).
``NUMBA_DISABLE_JIT=1`` runs every kernel as plain Python, for debugging.

Kernels compile at LLVM ``-O1`` unless ``NUMBA_OPT`` is set (and numba was not imported before
rcmbench): they spend their time in BLAS, LAPACK and daqp, so ``-O1`` runs as fast as numba's
default ``-O3`` here (``rcmbench bench``) and the one-time compile takes about 35 s instead of
60 s. Floating-point results do not depend on the level (no fast-math at any level). The
setting is process-wide: other numba code in a process that imports rcmbench first gets it too.

:func:`inline_kernel` marks small helpers on the hot path (the QP builders, the diagonal helpers):
numba inlines them into their callers before optimising, so the reference-count increments and
decrements of the arrays crossing the call are pruned (atomic operations, a quarter of a QP law's
time). Larger functions stay calls: inlining them too tripled the first compile for ~3 %.

numba keys a cached kernel on its own file only: a kernel that calls a kernel from another
module would keep the old callee after that module changed. So the cache is dropped whenever any
source file of the package changes (:func:`drop_stale_caches`, run once at import).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

if "numba" not in sys.modules:
    os.environ.setdefault("NUMBA_OPT", "1")

from numba import njit

PACKAGE = Path(__file__).resolve().parent
STAMP = PACKAGE / "__pycache__" / "numba-sources.sha1"


def sources_fingerprint(package: Path = PACKAGE) -> str:
    """A digest of every source file's path, size and modification time."""
    h = hashlib.sha1()
    for f in sorted(package.rglob("*.py")):
        st = f.stat()
        h.update(f"{f.relative_to(package)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def drop_stale_caches(package: Path = PACKAGE, stamp: Path = STAMP) -> bool:
    """Delete the package's numba cache files (``__pycache__/*.nbi``, ``*.nbc``) when the sources
    changed since they were written; returns whether it did."""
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


def kernel(fn):
    """Compile ``fn`` in nopython mode, cached, without the GIL, with numpy's error model."""
    return njit(cache=True, nogil=True, error_model="numpy")(fn)


def inline_kernel(fn):
    """:func:`kernel`, inlined into its callers at numba's IR level: for small helpers on the hot
    path, whose callers' reference counting is then pruned across the call."""
    return njit(cache=True, nogil=True, error_model="numpy", inline="always")(fn)
