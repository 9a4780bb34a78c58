"""Whether a plug-in's ``"module:Class"`` imports, found out in a child process with a deadline.

A plug-in's module is someone else's code run at import: it may raise, fail to parse, sleep, spin,
call ``sys.exit`` or ``os._exit``, or crash the interpreter. :func:`probe` imports each path in one
child Python (the parent's interpreter and ``sys.path``) and gives each at most
:func:`import_seconds` of its own import time (counted after the child has imported rcmbench's base
classes, so a slow machine is not blamed on the plug-in); a path that overruns, or whose import ends
the child, is reported and the child is replaced for the paths after it. Only a path that imported
cleanly there is then imported in this process (:class:`rcmbench.registry.Registry`), so a hung
or process-ending import never reaches the command. The child's own output goes nowhere.
"""

from __future__ import annotations

import json
import math
import os
import queue
import subprocess
import sys
import threading
from importlib import import_module

ENV = "RCMBENCH_PLUGIN_IMPORT_SECONDS"
DEFAULT_SECONDS = 10.0
STARTUP_SECONDS = 120.0  # a bound on the child importing rcmbench itself (not the plug-in's time)
_BASES = ("rcmbench.rcm.base", "rcmbench.control.base", "rcmbench.vision.features")
_TAG = "rcmbench-probe "  # each protocol line starts with it


class ProbeSettingError(ValueError):
    """:data:`ENV` is set to something that is not a number of seconds > 0."""


def import_seconds() -> float:
    """Seconds a plug-in path may take to import: :data:`ENV` if set, else :data:`DEFAULT_SECONDS`."""
    raw = os.environ.get(ENV)
    if raw is None or not raw.strip():
        return DEFAULT_SECONDS
    try:
        value = float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ProbeSettingError(f"{ENV}={raw!r} is not a number of seconds > 0 (the time a plug-in may take to import)")
    return value


def resolve(path: str):
    """The object at ``"module:attr.attr"`` (imported here)."""
    module, _, attr = path.partition(":")
    obj = import_module(module)
    for part in attr.split(".") if attr else ():
        obj = getattr(obj, part)
    return obj


def probe(paths: list[str]) -> dict[str, str | None]:
    """For each path: None if it imported within the deadline in a child process, else why not
    (the exception it raised, or that it overran or ended the process)."""
    try:
        seconds = import_seconds()
    except ProbeSettingError as e:
        return {p: str(e) for p in paths}
    out: dict[str, str | None] = {}
    todo = list(dict.fromkeys(paths))
    while todo:
        out.update(_probe_in_one_child(todo, seconds))
        todo = [p for p in todo if p not in out]
    return out


def _child_env() -> dict[str, str]:
    path = [os.path.abspath(p) if p else os.getcwd() for p in sys.path]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(path), "PYTHONDONTWRITEBYTECODE": "1"}


def _probe_in_one_child(paths: list[str], seconds: float) -> dict[str, str | None]:
    """Probe ``paths`` in order in one child until one overruns or ends it (that one is reported
    and the rest left for another child)."""
    try:
        child = subprocess.Popen([sys.executable, "-m", "rcmbench.plugin_probe", *paths], stdin=subprocess.DEVNULL,
                                 stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=_child_env(), text=True)
    except OSError as e:
        return {p: f"could not be checked: cannot start a probe process ({e})" for p in paths}
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for line in child.stdout:
            if line.startswith(_TAG):
                try:
                    lines.put(json.loads(line[len(_TAG):]))
                except ValueError:
                    break
        lines.put(None)  # the child's output ended

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    out: dict[str, str | None] = {}
    try:
        if _next(lines, STARTUP_SECONDS) != {"ready": True}:
            return {p: f"could not be checked: a probe process did not start within {STARTUP_SECONDS:g} s"
                    for p in paths}
        for path in paths:
            if _next(lines, STARTUP_SECONDS) != {"start": path}:
                return {**out, path: _ended(child)}
            msg = _next(lines, seconds)
            if msg == "timeout":
                return {**out, path: f"its import did not finish within {seconds:g} s ({ENV} sets the limit)"}
            if not isinstance(msg, dict) or msg.get("path") != path:
                return {**out, path: _ended(child)}
            out[path] = msg.get("error")
        return out
    finally:
        if child.poll() is None:
            child.kill()
        child.wait()
        reader.join(timeout=1.0)
        if not reader.is_alive():  # else a process the import forked holds the pipe: left to the daemon thread
            child.stdout.close()


def _next(lines: queue.Queue, seconds: float):
    try:
        return lines.get(timeout=seconds)
    except queue.Empty:
        return "timeout"


def _ended(child: subprocess.Popen) -> str:
    try:
        code = child.wait(timeout=5)
    except subprocess.TimeoutExpired:
        code = None
    return f"its import ended the process (exit code {code})"


def _child(paths: list[str]) -> None:  # pragma: no cover - runs in the probe's child process
    """Import each path, reporting on a private copy of stdout (the plug-in's prints go to stderr)."""
    report = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr

    def say(**msg) -> None:
        report.write(_TAG + json.dumps(msg) + "\n")
        report.flush()

    for base in _BASES:
        import_module(base)
    say(ready=True)
    for path in paths:
        say(start=path)
        try:
            resolve(path)
            error = None
        except SystemExit as e:
            error = f"SystemExit: its import called sys.exit({e.code!r})"
        except BaseException as e:  # noqa: BLE001 - any failure of someone else's import is reported
            error = f"{type(e).__name__}: {e}"
        say(path=path, error=error)


if __name__ == "__main__":  # pragma: no cover
    _child(sys.argv[1:])
