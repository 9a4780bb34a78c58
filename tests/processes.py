"""Processes in the tests (the pool's workers, the isolated viewer): whether one is alive, its children and
descendants, and waiting until a set has gone (Linux /proc)."""

import time
from pathlib import Path


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def all_gone(pids, within_s: float, poll_s: float = 0.05) -> bool:
    """Whether every process of ``pids`` has gone within ``within_s`` [s]."""
    deadline = time.time() + within_s
    while time.time() < deadline and any(alive(p) for p in pids):
        time.sleep(poll_s)
    return not any(alive(p) for p in pids)


def children(pid: int) -> list[int]:
    """The live child processes of ``pid``."""
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                stat = (p / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(stat[1]) == pid and stat[0] != "Z":
                out.append(int(p.name))
    return out


def tree(pid: int) -> list[int]:
    """``pid`` and its live descendants, parents before their children."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop(0)
        out.append(p)
        todo += children(p)
    return out
