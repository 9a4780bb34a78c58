"""Build the step engine (``rcmbench._engine``, CMakeLists.txt) a second time, with other flags, for tests
that compare it with the installed build; and load such a build in a child process.

:func:`build_engine` configures and builds the ``_engine`` target into a folder of its own (kept between
runs: an up-to-date build takes seconds) with the venv's cmake and ninja, the interpreter running the
tests, its nanobind, and daqp's sdist from the main build's folder when it has one (else
cmake/daqp.cmake fetches it). Only stdlib at module level: a child imports this module before rcmbench.
"""

from __future__ import annotations

import fcntl
import glob
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOG_TAIL = 60  # lines of the build log a failure shows


class CannotBuildHere(RuntimeError):
    """The engine cannot be built in this environment (a reason to skip, with why)."""


class NoCompiler(CannotBuildHere):
    """No C or C++ compiler on this machine."""


class NoBuildTools(CannotBuildHere):
    """The environment lacks the engine's build requirements (an install from the wheel has none, by
    design: ``make test-wheel``)."""


def _build_tools() -> None:
    """NoBuildTools unless this interpreter's environment has what the engine's build needs: nanobind,
    cmeel's headers (Eigen, pinocchio, Boost), cmake and ninja."""
    missing = [m for m in ("nanobind", "cmeel") if importlib.util.find_spec(m) is None]
    missing += [t for t in ("cmake", "ninja") if not Path(_tool(t)).exists()]
    if missing:
        raise NoBuildTools(f"this environment has no {', '.join(missing)} (the engine's build requirements): an "
                           "install from the wheel cannot build the engine again, by design")


class BuildFailed(AssertionError):
    """cmake's configure or build failed; the message ends with the build log's tail."""


def _compilers() -> dict[str, str]:
    """The C and C++ compilers cmake would find first (CC / CXX, else cc / c++, gcc / g++, clang / clang++)."""
    found = {}
    for lang, env, names in (("C", "CC", ("cc", "gcc", "clang")), ("CXX", "CXX", ("c++", "g++", "clang++"))):
        for name in ([os.environ[env]] if os.environ.get(env) else []) + list(names):
            path = shutil.which(name.split()[0])
            if path:
                found[lang] = path
                break
        else:
            raise NoCompiler(f"no {lang} compiler found (${env}, {', '.join(names)}): the engine cannot be built here")
    return found


def _daqp_sdist() -> Path | None:
    """daqp's sdist as an earlier build of this repository fetched it (build/*/daqp/daqp-<version>.tar.gz,
    the version cmake/daqp.cmake pins), or None."""
    version = re.search(r"set\(DAQP_VERSION\s+([^\s)]+)\)", (ROOT / "cmake" / "daqp.cmake").read_text()).group(1)
    found = sorted(glob.glob(str(ROOT / "build" / "*" / "daqp" / f"daqp-{version}.tar.gz")))
    return Path(found[0]) if found else None


def _tool(name: str) -> str:
    """The venv's ``name`` (cmake, ninja), there once :func:`_build_tools` has passed."""
    return str(Path(sys.executable).parent / name)


def _run_logged(cmd: list[str], log: Path, what: str) -> None:
    with open(log, "a") as f:
        f.write(f"\n$ {' '.join(cmd)}\n")
        f.flush()
        r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=ROOT)
    if r.returncode != 0:
        tail = "\n".join(log.read_text(errors="replace").splitlines()[-LOG_TAIL:])
        raise BuildFailed(f"{what} failed (exit {r.returncode}; log {log}):\n{tail}")


def build_engine(flags: dict[str, str], folder: Path) -> Path:
    """Configure and build the ``_engine`` target into ``folder`` with the cmake definitions ``flags``
    (e.g. ``{"CMAKE_BUILD_TYPE": "None", "CMAKE_CXX_FLAGS": "-O0", "CMAKE_C_FLAGS": "-O0"}``); return the
    module's path. Kept between calls: cmake and ninja redo what changed only (the flags included). One
    build at a time per folder (a lock file). Raises :class:`NoBuildTools` without the build
    requirements, :class:`NoCompiler` without a compiler, and :class:`BuildFailed`, with the log's
    tail, when cmake fails."""
    _build_tools()
    compilers = _compilers()
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / "build.log"
    nanobind = subprocess.run([sys.executable, "-m", "nanobind", "--cmake_dir"], capture_output=True, text=True)
    if nanobind.returncode != 0:
        raise BuildFailed(f"{sys.executable} -m nanobind --cmake_dir failed: {nanobind.stderr.strip()}")
    defs = {"CMAKE_MAKE_PROGRAM": _tool("ninja"), "CMAKE_C_COMPILER": compilers["C"],
            "CMAKE_CXX_COMPILER": compilers["CXX"], "Python_EXECUTABLE": sys.executable,
            "nanobind_DIR": nanobind.stdout.strip()}
    sdist = _daqp_sdist()
    if sdist is not None:
        defs["DAQP_SDIST"] = str(sdist)
    defs.update(flags)
    cmake = _tool("cmake")
    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        log.write_text("")
        _run_logged([cmake, "-S", str(ROOT), "-B", str(folder), "-G", "Ninja"]
                    + [f"-D{k}={v}" for k, v in defs.items()], log, "cmake's configure")
        _run_logged([cmake, "--build", str(folder), "--target", "_engine", "--parallel", str(os.cpu_count() or 1)], log,
                    "cmake's build")
    so = folder / f"_engine{sysconfig.get_config_var('EXT_SUFFIX')}"
    if not so.exists():
        raise BuildFailed(f"the build left no {so.name} in {folder}")
    return so


def load_engine(so: str | os.PathLike) -> object:
    """Make the module at ``so`` ``rcmbench._engine`` in this process, before anything imports the
    installed one (call it first; a child process's job): rcmbench then steps with that build."""
    import importlib.util

    if "rcmbench._engine" in sys.modules:
        raise RuntimeError("rcmbench._engine is already imported: load_engine must come first")
    spec = importlib.util.spec_from_file_location("rcmbench._engine", so)
    module = importlib.util.module_from_spec(spec)
    sys.modules["rcmbench._engine"] = module
    spec.loader.exec_module(module)
    import rcmbench

    rcmbench._engine = module
    return module
