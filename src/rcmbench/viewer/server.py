"""A viser server on the loopback address, started and stopped without viser's banner (rcmbench
prints its own line through its console)."""

from __future__ import annotations

import contextlib
import io
import socket


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def start_server(port: int = 0, host: str = "127.0.0.1", label: str = "rcmbench"):
    """A :class:`viser.ViserServer` bound to ``host`` (loopback only by default); ``port`` 0 picks a free one."""
    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=port or free_port(host), label=label, verbose=False)
    server.gui.configure_theme(control_width="large", show_share_button=False)
    return server


def stop_server(server) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def url_of(server) -> str:
    return f"http://{server.get_host()}:{server.get_port()}/"
