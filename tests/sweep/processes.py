"""Processes in the pool tests: whether one is alive, and waiting until a set has gone (Linux /proc)."""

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
