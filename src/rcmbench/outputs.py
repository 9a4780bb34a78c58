"""Output folders and files: checked before a command runs, written so that no reader sees a mix.

Every folder a command writes carries a marker, ``.rcmbench.json`` (``{"command": ..., "version":
...}``), so a later command knows whether a folder is an earlier output of its own (replaced
only when asked, or when refreshing it is the command's job) or somebody else's (refused).

A folder is written whole into a hidden temporary sibling (``.NAME.tmp-PID-…``) and renamed
into place; an earlier folder of that name is first renamed aside and removed after. A reader
therefore sees the old complete folder or the new complete one (or, for the instant between the
two renames, none), never a mix; a crash leaves the old folder as it was and a temporary sibling
that the next check of that path removes once its process is gone. Single files are written to
a temporary file in the same folder and ``os.replace``-d.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Callable

MARKER = ".rcmbench.json"


class OutputError(ValueError):
    """An output path that cannot take a command's output; ``str()`` names the path and why."""

    def __init__(self, path: Path, message: str):
        self.path, self.message = Path(path), message
        super().__init__(f"{path}: {message}")


def marker_command(folder: Path) -> str | None:
    """The command that wrote ``folder`` (its marker), or None."""
    try:
        return json.loads((Path(folder) / MARKER).read_text()).get("command")
    except (OSError, ValueError, AttributeError):
        return None


def _writable_ancestor(path: Path) -> Path:
    """The nearest existing ancestor of ``path``; OutputError unless it is a folder we may write in."""
    p = path.absolute().parent
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise OutputError(path, f"cannot be created: {p} is a file, not a folder")
    probe = p / f".rcmbench-probe-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError as e:
        raise OutputError(path, f"cannot write in {p} ({e.strerror or e})") from None
    return p


def check_output_folder(out: Path, command: str, force: bool = False, refresh: bool = False,
                        also_ours: Callable[[Path], bool] | None = None) -> None:
    """Refuse ``out`` for ``command`` before anything runs.

    Allowed: a path that does not exist (in a folder we can write), an empty folder, or an earlier
    output of the same command, which is replaced only with ``force`` or when ``refresh`` (the
    command's job is to refresh it: ``reproduce``). ``also_ours(out)`` recognises outputs written
    before markers existed. Anything else is an OutputError saying why."""
    out = Path(out)
    remove_stale_siblings(out)
    if out.exists() and not out.is_dir():
        raise OutputError(out, "is a file, not a folder; choose another --out")
    _writable_ancestor(out / "x" if out.is_dir() else out)
    if not out.exists() or not any(out.iterdir()):
        return
    ours = marker_command(out) == command or (also_ours is not None and also_ours(out))
    if not ours:
        raise OutputError(out, f"is not empty and was not written by `rcmbench {command}`; choose another --out "
                               "(nothing is deleted that rcmbench did not write)")
    if not (force or refresh):
        raise OutputError(out, f"holds an earlier `rcmbench {command}` output; pass --force to replace it")


def check_output_file(path: Path) -> None:
    """Refuse a file output that cannot be written (a folder in its place, no writable parent)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(path, "is a folder; give a file name")
    _writable_ancestor(path)


def _sibling(out: Path, kind: str) -> Path:
    return out.parent / f".{out.name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def remove_stale_siblings(out: Path) -> None:
    """Remove temporary siblings of ``out`` left by processes that no longer run."""
    out = Path(out)
    if not out.parent.is_dir():
        return
    prefix = f".{out.name}."
    for p in out.parent.iterdir():
        if not p.name.startswith(prefix):
            continue
        kind, _, rest = p.name[len(prefix) :].partition("-")
        pid = rest.split("-", 1)[0]
        if kind in ("tmp", "old") and pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)


def write_folder(out: Path, fill: Callable[[Path], object], command: str | None = None):
    """Write a whole folder atomically: ``fill(tmp)`` writes into a temporary sibling, which then
    replaces ``out`` (an earlier ``out`` is removed after). Returns what ``fill`` returned.

    On any exception the temporary folder is removed and ``out`` is left as it was."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _sibling(out, "tmp")
    tmp.mkdir()
    try:
        value = fill(tmp)
        if command is not None:
            write_marker(tmp, command)
        old = None
        if out.exists() or out.is_symlink():
            old = _sibling(out, "old")
            os.replace(out, old)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return value


def write_marker(folder: Path, command: str) -> None:
    from rcmbench import __version__

    write_file(Path(folder) / MARKER, json.dumps({"command": command, "version": __version__}) + "\n")


def write_file(path: Path, data: bytes | str) -> Path:
    """Write one file atomically (a temporary file in the same folder, then ``os.replace``)."""
    return write_with(path, lambda tmp: tmp.write_text(data) if isinstance(data, str) else tmp.write_bytes(data))


def write_with(path: Path, writer: Callable[[Path], object]) -> Path:
    """Write one file atomically through ``writer(tmp_path)`` (for libraries that write to a path):
    a hidden temporary file in the same folder, then ``os.replace``; removed if ``writer`` fails.

    The temporary name keeps the suffix, so writers that choose a format by it still do."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}-{path.name}")
    try:
        writer(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path
