"""`rcmbench view`: the replay served live on localhost; every page load re-reads the run folders.

The server binds 127.0.0.1 only and answers only requests whose ``Host`` header names that
address (``127.0.0.1:PORT`` or ``localhost:PORT``): a page from elsewhere that rebinds its DNS name
to 127.0.0.1 (DNS rebinding) gets 403, not the runs. Run folders are checked when the server starts
(:func:`rcmbench.results.read_run`); one that breaks later is answered with 500 and the reason.
"""

from __future__ import annotations

import html
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from rcmbench.results import RunFolderError, read_run
from rcmbench.viewer.replay import replay_html


class ReplayServer:
    """A small HTTP server on 127.0.0.1 serving the player for the given run folders."""

    def __init__(self, run_dirs: list[Path], port: int = 0, host: str = "127.0.0.1"):
        self.run_dirs = [Path(d) for d in run_dirs]
        for d in self.run_dirs:  # refuse broken folders before serving anything
            read_run(d)
        self.requests: list[str] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 - http.server's name
                server.requests.append(self.path)
                if self.headers.get("Host", "") not in server.allowed_hosts:
                    self._reply(403, "text/plain", b"forbidden: this server answers only to its loopback address\n")
                    return
                if self.path.split("#")[0].split("?")[0] not in ("/", "/index.html"):
                    self.send_error(404)
                    return
                try:
                    body = replay_html(server.run_dirs).encode()
                except RunFolderError as e:
                    self._reply(500, "text/html; charset=utf-8", f"<p>cannot replay: {html.escape(str(e))}</p>\n".encode())
                    return
                self._reply(200, "text/html; charset=utf-8", body)

            def _reply(self, code: int, kind: str, body: bytes) -> None:
                self.send_response(code)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer((host, port), Handler)
        bound = self.httpd.server_address[1]
        self.allowed_hosts = {f"{host}:{bound}", f"localhost:{bound}"}
        self.url = f"http://{host}:{bound}/"
        self.thread: threading.Thread | None = None

    def start(self) -> "ReplayServer":
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
