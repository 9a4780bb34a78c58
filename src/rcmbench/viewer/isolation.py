"""``rcmbench view`` and ``play`` with viser's port in a private network namespace.

The command binds the guard's listening socket on the machine and runs itself again under
``unshare --user --map-root-user --net`` with that socket inherited: a socket keeps the namespace
it was made in, so the guard still answers on the machine's address, while viser's internal port,
on the new namespace's own 127.0.0.1, cannot be reached from outside it. A socket pair links the
two processes: the child sends the page's URL when it serves (the parent, on the machine's network,
opens the browser), and stops when the parent's end closes (the parent died). The parent passes
Ctrl-C and SIGTERM on and exits with the child's code.
"""

from __future__ import annotations

import contextlib
import signal
import socket
import subprocess
import sys
import threading

from rcmbench.viewer.netns import UNSHARE, interfaces, loopback_up


def run_isolated(argv: list[str], sock: socket.socket, browser: bool) -> int:
    """Run ``rcmbench ARGV`` (its command first) in a private network namespace, serving on ``sock``;
    open its page in the browser when asked; the child's exit code (128 + N if signal N ended it, as a shell says)."""
    import webbrowser

    parent_end, child_end = socket.socketpair()
    fds = [sock.fileno(), child_end.fileno()]
    cmd = UNSHARE + [sys.executable, "-m", "rcmbench", argv[0], "--inner-fds", f"{fds[0]},{fds[1]}", *argv[1:]]
    proc = subprocess.Popen(cmd, pass_fds=fds)
    sock.close()
    child_end.close()

    def forward(signum, frame):
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)

    before = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        url = _line(parent_end)
        if url and browser:
            webbrowser.open(url)
        code = proc.wait()
        return code if code >= 0 else 128 - code
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
        parent_end.close()


def _line(link: socket.socket) -> str:
    """The first line the child sends ('' if it ended first)."""
    data = b""
    while not data.endswith(b"\n"):
        chunk = link.recv(4096)
        if not chunk:
            return ""
        data += chunk
    return data.decode().strip()


def inherited(spec: str) -> tuple[socket.socket, socket.socket]:
    """In the child: the listening socket and the link to the parent named by ``spec`` ('LISTEN,LINK'),
    with this namespace's loopback brought up; ValueError (why) outside a private network namespace."""
    try:
        listen_fd, link_fd = (int(x) for x in spec.split(","))
        sock, link = socket.socket(fileno=listen_fd), socket.socket(fileno=link_fd)
    except (ValueError, OSError) as e:
        raise ValueError(f"{spec!r} names no inherited sockets ({e})") from None
    if sock.type != socket.SOCK_STREAM or not sock.getsockopt(socket.SOL_SOCKET, socket.SO_ACCEPTCONN):
        raise ValueError(f"{spec!r}: the first is not a listening socket")
    if interfaces() != ["lo"]:
        raise ValueError("this is not a private network namespace (rcmbench starts its own)")
    loopback_up()
    return sock, link


def serve_until_stopped(link: socket.socket | None, stop) -> None:
    """Wait for Ctrl-C, SIGTERM or (``link`` given) the parent's end closing, then call ``stop()`` with
    those signals ignored (a second Ctrl-C does not break the shutdown)."""
    done = threading.Event()
    before = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    if link is not None:
        def watch():
            with contextlib.suppress(OSError):
                while link.recv(4096):
                    pass
            done.set()

        threading.Thread(target=watch, daemon=True).start()
    while not done.wait(0.5):
        pass
    for s in before:
        signal.signal(s, signal.SIG_IGN)
    try:
        stop()
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
