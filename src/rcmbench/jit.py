"""The one place compiled kernels are configured: numba ``njit`` with rcmbench's settings.

``cache=True`` keeps compiled machine code next to the sources (``__pycache__``; numba falls back
to a user cache folder when that is read-only), so only the first process after an install pays
the compile time. IEEE semantics are kept (no ``fastmath``, so no fused multiply-adds) and
floating-point errors follow numpy (``error_model="numpy"``: 1/0 is inf, not an exception).
``NUMBA_DISABLE_JIT=1`` runs every kernel as plain Python, for debugging.

numba keys a cached kernel on its own file only: a kernel that calls a kernel from another
module would keep the old callee after that module changed. So the cache is dropped whenever any
source file of the package changes (:func:`drop_stale_caches`, run once at import).
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

from numba import njit
from numba.core.errors import NumbaPerformanceWarning

PACKAGE = Path(__file__).resolve().parent
STAMP = PACKAGE / "__pycache__" / "numba-sources.sha1"

# kernels call np.dot on transposed views on purpose: numpy's layouts, numpy's bits
warnings.filterwarnings("ignore", category=NumbaPerformanceWarning, module=r".*rcmbench")


def sources_fingerprint() -> str:
    """A digest of every source file's path, size and modification time."""
    h = hashlib.sha1()
    for f in sorted(PACKAGE.rglob("*.py")):
        st = f.stat()
        h.update(f"{f.relative_to(PACKAGE)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def drop_stale_caches() -> None:
    """Delete the package's numba cache files when the sources changed since they were written."""
    fp = sources_fingerprint()
    try:
        if STAMP.is_file() and STAMP.read_text() == fp:
            return
        for f in PACKAGE.rglob("__pycache__/*.nb[ic]"):
            f.unlink(missing_ok=True)
        STAMP.parent.mkdir(exist_ok=True)
        tmp = STAMP.with_suffix(f".{id(fp)}.tmp")
        tmp.write_text(fp)
        tmp.replace(STAMP)
    except OSError:  # a read-only install: numba's own per-file keys still apply
        pass


drop_stale_caches()


def kernel(fn):
    """Compile ``fn`` in nopython mode, cached, without the GIL, with numpy's error model."""
    return njit(cache=True, nogil=True, error_model="numpy")(fn)
