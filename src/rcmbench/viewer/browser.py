"""Debian's headless Chromium driven by selenium: the browser of the browser tests (the replay, the
offline page, the playground) and of ``make pictures``. The browser is Debian's ``chromium`` with
its ``chromium-driver`` (``.ci/install-browser`` installs both); nothing is downloaded. The flags keep it off the network and in a fresh profile."""

from __future__ import annotations

import shutil
import tempfile

FLAGS = ("--headless=new", "--no-sandbox", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
         "--disable-backgrounding-occluded-windows", "--hide-scrollbars",
         # WebGL on Mesa's llvmpipe through ANGLE's EGL back end (2.5x faster than SwiftShader here);
         # SwiftShader where Mesa's EGL is missing
         "--use-gl=angle", "--use-angle=gl-egl", "--ignore-gpu-blocklist", "--enable-unsafe-swiftshader")


class BrowserMissing(RuntimeError):
    """No Chromium, chromedriver or selenium on this machine; the message says how to get them."""


def find_browser() -> tuple[str, str]:
    """Paths of chromium and chromedriver, or :class:`BrowserMissing`."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        raise BrowserMissing("the browser tests drive a headless browser through selenium: pip install 'rcmbench[test]'") from None
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if not exe or not driver:
        raise BrowserMissing("the browser tests open the replay in Debian's headless Chromium: "
                             "apt-get install chromium chromium-driver (or run .ci/install-browser as root)")
    return exe, driver


class Chromium:
    """A headless Chromium window of ``size`` (width, height) px, with ``flags`` added to :data:`FLAGS`;
    use as a context manager."""

    def __init__(self, size: tuple[int, int] = (1280, 800), flags: tuple[str, ...] = ()):
        from selenium import webdriver
        from selenium.webdriver.chrome.options import Options
        from selenium.webdriver.chrome.service import Service

        exe, driver = find_browser()
        self._profile = tempfile.TemporaryDirectory(prefix="rcmbench-chromium-")
        opts = Options()
        opts.binary_location = exe
        for flag in (*FLAGS, *flags, f"--window-size={size[0]},{size[1]}", f"--user-data-dir={self._profile.name}"):
            opts.add_argument(flag)
        self.driver = webdriver.Chrome(options=opts, service=Service(driver))

    def __enter__(self) -> "Chromium":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        try:
            self.driver.quit()
        finally:
            self._profile.cleanup()
