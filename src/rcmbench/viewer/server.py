"""`rcmbench view`: the replay served live on localhost; every page load re-reads the run folders."""

from __future__ import annotations

import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from rcmbench.viewer.replay import replay_html


class ReplayServer:
    """A small HTTP server on 127.0.0.1 serving the player for the given run folders."""

    def __init__(self, run_dirs: list[Path], port: int = 0, host: str = "127.0.0.1"):
        self.run_dirs = [Path(d) for d in run_dirs]
        self.requests: list[str] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 - http.server's name
                server.requests.append(self.path)
                if self.path.split("#")[0].split("?")[0] not in ("/", "/index.html"):
                    self.send_error(404)
                    return
                body = replay_html(server.run_dirs).encode()
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer((host, port), Handler)
        self.url = f"http://{host}:{self.httpd.server_address[1]}/"
        self.thread: threading.Thread | None = None

    def start(self) -> "ReplayServer":
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()
        return self

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
