"""A page without a browser: a WebSocket client of viser's protocol that sends what a page sends.

A real page sends a control's new value as a ``GuiUpdateMessage`` (msgpack); viser casts it to the
control's type and calls its callbacks as for a page. Any value can be sent so (NaN, an option the
control does not offer), which is what a crafted page, or a script speaking the protocol, does.
"""

from __future__ import annotations

import threading
import time

import msgspec.msgpack
import viser
from websockets.sync.client import connect

from rcmbench.viewer.server import guard_of


class Page:
    """Connected to ``server`` (through its loopback guard, as a browser is) until :meth:`close`."""

    def __init__(self, server, timeout: float = 10.0):
        before = set(server.get_clients())
        g = guard_of(server)
        self.ws = connect(f"ws://{g.host}:{g.port}/?token={g.token}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                          compression=None, open_timeout=timeout)
        self._drain = threading.Thread(target=self._read, daemon=True)  # the scene it is sent is not kept
        self._drain.start()
        self._send({"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 1.0],
                    "fov": 1.0, "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
                    "look_at": [0.0, 0.0, 0.0], "up_direction": [0.0, 0.0, 1.0]})  # a page is a client from its first camera
        end = time.monotonic() + timeout
        while not set(server.get_clients()) - before:
            if time.monotonic() > end:
                raise RuntimeError("viser did not register the page")
            time.sleep(0.02)

    def _read(self) -> None:
        try:
            while True:
                self.ws.recv()
        except Exception:  # noqa: BLE001 - closed
            return

    def set(self, handle, value) -> None:
        """Send ``value`` as the new value of the control ``handle`` (a button: a click)."""
        self._send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}})

    def move(self, controls, position, wxyz=(1.0, 0.0, 0.0, 0.0)) -> None:
        """Send a transform control's new pose (``position`` [m])."""
        self._send({"type": "TransformControlsUpdateMessage", "name": controls.name, "wxyz": list(wxyz),
                    "position": list(position)})

    def _send(self, message: dict) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def close(self) -> None:
        self.ws.close()
        self._drain.join(timeout=5.0)

    def __enter__(self) -> "Page":
        return self

    def __exit__(self, *_) -> None:
        self.close()
