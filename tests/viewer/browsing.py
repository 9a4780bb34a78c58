"""Helpers of the browser tests."""

import time

import numpy as np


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


def screenshot_when_drawn(driver, fraction: float, timeout: float = 30.0) -> np.ndarray:
    """The page's screenshot (RGB) once more than ``fraction`` of it is drawn (:func:`drawn`), or the
    last one taken when ``timeout`` [s] passes (the caller's assertion then says by how much)."""
    import io

    from PIL import Image

    end = time.monotonic() + timeout
    while True:
        img = np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))
        if drawn(img) > fraction or time.monotonic() > end:
            return img
        time.sleep(0.5)


def shown(markdown: str) -> str:
    """The text a page shows for viser Markdown content: tags dropped, backslash escapes and HTML
    entities undone (as ``rcmbench.markup.markdown_text`` made them)."""
    import html
    import re

    return html.unescape(re.sub(r"\\(.)", r"\1", re.sub(r"<[^>]*>", " ", markdown)))
