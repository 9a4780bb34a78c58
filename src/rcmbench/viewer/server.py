"""A viser server behind a :class:`~rcmbench.viewer.guard.LoopbackGuard` (Host, Origin, token).

:func:`start_server` puts viser on a free internal port of 127.0.0.1 and the guard on the address the
user asked for; the page's URL (:func:`url_of`) carries the session's token. In this process viser's
internal port stays reachable by any local program or page: ``rcmbench view`` and ``rcmbench play``
therefore run the server in a private network namespace (:mod:`rcmbench.viewer.isolation`), where that
port is invisible from the machine. viser's banner is kept off the terminal (rcmbench prints its own line).
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import socket
import time

from rcmbench.viewer.guard import LoopbackGuard

_GUARDS: dict[int, LoopbackGuard] = {}


def listen_socket(host: str, port: int) -> socket.socket:
    """A TCP socket listening on ``host:port`` (0: a free port); OSError when it cannot be bound."""
    family = socket.AF_INET6 if ipaddress.ip_address(host).version == 6 else socket.AF_INET
    s = socket.socket(family, socket.SOCK_STREAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a closed port's TIME_WAIT is fine
        s.bind((host, port))
        s.listen(128)
    except OSError:
        s.close()
        raise
    return s


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def start_server(port: int = 0, host: str = "127.0.0.1", label: str = "rcmbench", sock: socket.socket | None = None):
    """A :class:`viser.ViserServer` behind a :class:`LoopbackGuard` on ``host:port`` (0: a free port), or on
    the listening socket ``sock`` when given (``host`` is then the address it is bound to).

    Not isolated: viser's internal port answers anything on this machine (see the module's docstring)."""
    import viser

    sock = sock if sock is not None else listen_socket(host, port)
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), label=label, verbose=False)
    server.gui.configure_theme(control_width="large", show_share_button=False)
    _GUARDS[id(server)] = LoopbackGuard(sock, server.get_port(), host)
    return server


def guard_of(server) -> LoopbackGuard:
    return _GUARDS[id(server)]


def stop_server(server) -> None:
    guard = _GUARDS.pop(id(server), None)
    if guard is not None:
        guard.stop()
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def url_of(server) -> str:
    """The address a browser opens: the guard's, with the session's token (a wildcard address is
    opened on the loopback one)."""
    g = guard_of(server)
    host = {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(g.host, g.host)
    return f"http://{f'[{host}]' if ':' in host else host}:{g.port}/?token={g.token}"


def first_client(server, timeout: float = 30.0):
    """The first browser connected to ``server`` (a :class:`viser.ClientHandle`), waiting up to
    ``timeout`` [s]; RuntimeError if none connects."""
    end = time.monotonic() + timeout
    while not server.get_clients():
        if time.monotonic() > end:
            raise RuntimeError(f"no browser connected to {url_of(server)} within {timeout:g} s")
        time.sleep(0.05)
    return next(iter(server.get_clients().values()))
