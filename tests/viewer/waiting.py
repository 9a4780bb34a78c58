"""Waiting in the viewer tests for what a server thread does next."""

import time


def until(check, timeout: float = 10.0, poll: float = 0.02) -> bool:
    """Whether ``check()`` becomes true within ``timeout`` [s], asked every ``poll`` [s]."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if check():
            return True
        time.sleep(poll)
    return False
