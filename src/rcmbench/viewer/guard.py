"""The front door of a viser server: Host, Origin and a per-session token, checked on every request.

viser answers any request on its port, from any page (WebSockets are not bound by the same-origin
rule) and offers no hook to check one. So :class:`LoopbackGuard` listens where the user asked and
relays to viser's internal port only requests that carry

- a ``Host`` that names the door (``127.0.0.1:PORT`` or ``localhost:PORT`` on a loopback address;
  any, on another address, where the names a machine is reached by cannot be listed in advance),
- an ``Origin``, when a browser sends one, equal to ``http://`` + that Host (the page's own),
- the session's token: the ``token`` query parameter of the URL rcmbench printed (the page request
  that carries it is answered with a cookie) or that cookie (named for the port: cookies are not
  port-scoped), as Jupyter does.

Anything else gets 403.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import http.cookies
import ipaddress
import secrets
import socket
import threading
import urllib.parse
import urllib.request


def _without_token(path: str) -> tuple[str, str | None]:
    """``path`` with its ``token`` query parameter taken out, and that parameter (None if absent)."""
    url = urllib.parse.urlsplit(path)
    query = urllib.parse.parse_qsl(url.query, keep_blank_values=True)
    token = next((v for k, v in query if k == "token"), None)
    rest = urllib.parse.urlencode([(k, v) for k, v in query if k != "token"])
    return urllib.parse.urlunsplit(("", "", url.path or "/", rest, "")), token


class LoopbackGuard:
    """The front door on the listening socket ``sock`` for the viser server on ``127.0.0.1:inner``."""

    def __init__(self, sock: socket.socket, inner: int, host: str = "127.0.0.1"):
        self.host, self.inner = host, inner
        self.port = sock.getsockname()[1]
        self.token = secrets.token_urlsafe(32)
        self.cookie = f"rcmbench-token-{self.port}"
        self.loopback = ipaddress.ip_address(host).is_loopback
        name = f"[{host}]" if ":" in host else host
        self.allowed = {f"{name}:{self.port}", f"localhost:{self.port}"}  # on a loopback address only
        self.refused: list[str] = []  # why each refused request was, for the record
        self._sock = sock
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._stop: asyncio.Future | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        if not self._ready.wait(10.0):
            raise RuntimeError(f"could not serve on {host}:{self.port}")

    def _has_token(self, headers, given: str | None) -> bool:
        offered = [given] if given is not None else []
        for line in headers.get_all("Cookie"):
            with contextlib.suppress(http.cookies.CookieError):
                jar = http.cookies.SimpleCookie(line)
                if self.cookie in jar:
                    offered.append(jar[self.cookie].value)
        want = self.token.encode()
        return any(hmac.compare_digest(t.encode("utf-8", "replace"), want) for t in offered)

    def refusal(self, headers, given: str | None) -> str | None:
        """Why a request with these headers and query token is refused (not echoing them), or None when it
        is let through; :attr:`refused` records each refusal with the Host and Origin sent."""
        host, origin = headers.get("Host", ""), headers.get("Origin")
        if (host not in self.allowed) if self.loopback else not host:
            why = "the Host is not this server's address"
        elif origin is not None and origin != f"http://{host}":
            why = "the Origin is not this server's page"
        elif not self._has_token(headers, given):
            why = "no valid token (open the URL rcmbench printed, with its ?token=)"
        else:
            return None
        self.refused.append(f"{why}: Host={host!r} Origin={origin!r}")
        return why

    def _process_request(self, connection, request):
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        path, given = _without_token(request.path)
        why = self.refusal(request.headers, given)
        if why is not None:
            return connection.respond(403, f"forbidden: {why}\n")
        if request.headers.get("Upgrade", "").lower() == "websocket":
            request.path = path
            return None  # go on to the handshake; _relay forwards the connection
        with urllib.request.urlopen(f"http://127.0.0.1:{self.inner}{path}", timeout=30) as r:  # noqa: S310
            body, status, kind = r.read(), r.status, r.headers.get("Content-Type", "application/octet-stream")
        headers = Headers({"Content-Type": kind, "Content-Length": str(len(body))})
        if given is not None:  # the page's URL had the token: its assets and WebSocket carry the cookie
            headers["Set-Cookie"] = f"{self.cookie}={self.token}; Path=/; HttpOnly; SameSite=Strict"
        return Response(status, "OK", headers, body)

    async def _relay(self, outside) -> None:
        import websockets

        sub = outside.subprotocol
        async with websockets.connect(f"ws://127.0.0.1:{self.inner}{outside.request.path}", max_size=None,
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
            async with websockets.serve(self._relay, sock=self._sock, process_request=self._process_request,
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
