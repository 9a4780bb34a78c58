"""Helpers of the browser tests."""

import time

import numpy as np


def client_of(server, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if server.get_clients():
            return next(iter(server.get_clients().values()))
        time.sleep(0.05)
    raise AssertionError("the browser did not connect")


def drawn(img: np.ndarray) -> float:
    """Fraction of pixels that are not the white background."""
    return float(np.any(np.abs(img[:, :, :3].astype(int) - 255) > 40, axis=2).mean())


def wait_for(driver, script: str, timeout: float = 30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for: {script}")
