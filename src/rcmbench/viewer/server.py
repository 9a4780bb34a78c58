"""A viser server reachable only from this machine's own pages.

viser binds the address it is given but does not check who connects: a page from any web site may
open a WebSocket to 127.0.0.1 (WebSockets are not bound by the same-origin rule), and a site that
rebinds its DNS name to 127.0.0.1 may load the page itself. So :func:`start_server` puts viser on a
free internal loopback port and a front door (:class:`LoopbackGuard`) on the port the user asked
for: it forwards HTTP requests and WebSocket connections whose ``Host`` names the door
(``127.0.0.1:PORT`` or ``localhost:PORT``) and whose ``Origin``, when a browser sends one, is that
same address; anything else gets 403. viser's banner is kept off the terminal (rcmbench prints its
own line).
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import socket
import threading
import time
import urllib.request

_GUARDS: dict[int, "LoopbackGuard"] = {}


def port_problem(port: int, host: str = "127.0.0.1") -> str | None:
    """Why ``host:port`` cannot be served (out of range, in use, not permitted), or None when it can
    (0 always can: a free port is taken)."""
    if not 0 <= port <= 65535:
        return f"{port} is not a port; allowed: 0 (any free port) to 65535"
    if port == 0:
        return None
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds it: a closed port's TIME_WAIT is fine
        try:
            s.bind((host, port))
        except OSError as e:
            return f"{host}:{port} cannot be served ({e.strerror or e}); choose another --port, or 0 for any free one"
    return None


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class LoopbackGuard:
    """The front door on ``host:port`` for the viser server on ``host:inner``."""

    def __init__(self, host: str, port: int, inner: int):
        self.host, self.port, self.inner = host, port, inner
        self.allowed = {f"{host}:{port}", f"localhost:{port}"}
        self.refused: list[str] = []  # the Host or Origin of each refused request, for the record
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._stop: asyncio.Future | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        if not self._ready.wait(10.0):
            raise RuntimeError(f"could not serve on {host}:{port}")

    def _allowed(self, headers) -> bool:
        host, origin = headers.get("Host", ""), headers.get("Origin")
        ok = host in self.allowed and (origin is None or origin.split("://", 1)[-1] in self.allowed)
        if not ok:
            self.refused.append(f"Host={host!r} Origin={origin!r}")
        return ok

    def _process_request(self, connection, request):
        from websockets.http11 import Response

        if not self._allowed(request.headers):
            return connection.respond(403, "forbidden: this server answers only to its own loopback address\n")
        if request.headers.get("Upgrade", "").lower() == "websocket":
            return None  # go on to the handshake; _relay forwards the connection
        with urllib.request.urlopen(f"http://{self.host}:{self.inner}{request.path}", timeout=30) as r:  # noqa: S310
            body, status, kind = r.read(), r.status, r.headers.get("Content-Type", "application/octet-stream")
        from websockets.datastructures import Headers

        return Response(status, "OK", Headers({"Content-Type": kind, "Content-Length": str(len(body))}), body)

    async def _relay(self, outside) -> None:
        import websockets

        sub = outside.subprotocol
        async with websockets.connect(f"ws://{self.host}:{self.inner}{outside.request.path}", max_size=None,
                                      compression=None, subprotocols=[sub] if sub else None) as inside:
            async def pump(a, b):
                async for message in a:
                    await b.send(message)

            tasks = [asyncio.create_task(pump(outside, inside)), asyncio.create_task(pump(inside, outside))]
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in tasks:
                t.cancel()

    def _run(self) -> None:
        import websockets

        asyncio.set_event_loop(self._loop)

        async def main():
            self._stop = self._loop.create_future()
            async with websockets.serve(self._relay, self.host, self.port, process_request=self._process_request,
                                        max_size=None, compression=None,
                                        select_subprotocol=lambda _, offered: next(iter(offered), None)):
                self._ready.set()
                await self._stop

        with contextlib.suppress(Exception):
            self._loop.run_until_complete(main())

    def stop(self) -> None:
        if self._stop is not None and not self._stop.done():
            self._loop.call_soon_threadsafe(self._stop.set_result, None)
        self.thread.join(timeout=5.0)


def start_server(port: int = 0, host: str = "127.0.0.1", label: str = "rcmbench"):
    """A :class:`viser.ViserServer` behind a :class:`LoopbackGuard` on ``host:port`` (0: a free port)."""
    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=free_port(host), label=label, verbose=False)
    server.gui.configure_theme(control_width="large", show_share_button=False)
    _GUARDS[id(server)] = LoopbackGuard(host, port or free_port(host), server.get_port())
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
    """The address a browser opens: the guard's."""
    g = guard_of(server)
    return f"http://{g.host}:{g.port}/"


def first_client(server, timeout: float = 30.0):
    """The first browser connected to ``server`` (a :class:`viser.ClientHandle`), waiting up to
    ``timeout`` [s]; RuntimeError if none connects."""
    end = time.monotonic() + timeout
    while not server.get_clients():
        if time.monotonic() > end:
            raise RuntimeError(f"no browser connected to {url_of(server)} within {timeout:g} s")
        time.sleep(0.05)
    return next(iter(server.get_clients().values()))
