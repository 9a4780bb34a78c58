"""Compiled-kernel caches are dropped whenever any source file changes (numba keys a kernel on its own file only)."""

import os

from rcmbench.jit import drop_stale_caches


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    cache = [pkg / "sub" / "__pycache__" / "b.f-1.py311.nbi", pkg / "sub" / "__pycache__" / "b.f-1.py311.1.nbc"]
    for c in cache:
        c.write_bytes(b"compiled")
    return pkg, pkg / "__pycache__" / "stamp", cache


def test_caches_survive_while_the_sources_are_unchanged(tmp_path):
    pkg, stamp, cache = _package(tmp_path)
    assert drop_stale_caches(pkg, stamp)  # no stamp yet: unknown provenance, dropped
    for c in cache:
        c.write_bytes(b"compiled")
    assert not drop_stale_caches(pkg, stamp)
    assert all(c.exists() for c in cache)


def test_changing_another_module_drops_every_cache(tmp_path):
    pkg, stamp, cache = _package(tmp_path)
    drop_stale_caches(pkg, stamp)
    for c in cache:
        c.write_bytes(b"compiled")
    a = pkg / "a.py"
    a.write_text("x = 3\n")
    os.utime(a, ns=(a.stat().st_atime_ns, a.stat().st_mtime_ns + 10**9))
    assert drop_stale_caches(pkg, stamp)
    assert not any(c.exists() for c in cache)
    assert (pkg / "sub" / "b.py").exists()  # sources untouched
