"""Only the page rcmbench served can drive its server: ``rcmbench view`` and ``play`` as processes, every
TCP port their process tree listens on (as this machine sees it), probed from a client on 127.0.0.1 that
forges Host and Origin and leaves out or forges the token."""

from __future__ import annotations

import http.client
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import viser
from websockets.sync.client import connect

from rcmbench.viewer.netns import isolation_problem
from tests.processes import all_gone, tree

ROOT = Path(__file__).parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
WS = {"Connection": "Upgrade", "Upgrade": "websocket", "Sec-WebSocket-Version": "13",
      "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Protocol": f"viser-v{viser.__version__}"}


@pytest.fixture(scope="module")
def isolated():
    why = isolation_problem()
    if why:
        pytest.skip(f"this machine refuses the viewer's isolation: {why}")


def start(*args: str, cwd=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rcmbench", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ENV, cwd=cwd)


def served_url(proc: subprocess.Popen, timeout: float = 120.0) -> str:
    """The page's URL the process prints when it serves."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            raise AssertionError(f"ended before serving: {proc.stderr.read()}")
        m = re.search(r"http://\S+", line)
        if m:
            return m.group(0)
    raise AssertionError("did not serve in time")


def stop(proc: subprocess.Popen, signum: int = signal.SIGINT) -> str:
    """Ctrl-C (or ``signum``) the process; its stderr, once it and its child ended with exit code 0."""
    pids = tree(proc.pid)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert all_gone(pids, within_s=15.0)
    return err


def sockets(pid: int) -> set[int]:
    """The inodes of the sockets ``pid`` holds."""
    found = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with_inode = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(fd)) if fd.exists() else None
        if with_inode:
            found.add(int(with_inode.group(1)))
    return found


def listening(inodes: set[int], net: str = "/proc/net") -> set[int]:
    """The TCP ports in LISTEN state, in the namespace of ``net``, whose socket is one of ``inodes``."""
    ports = set()
    for table in ("tcp", "tcp6"):
        for line in Path(net, table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and int(f[9]) in inodes:
                ports.add(int(f[1].rsplit(":", 1)[1], 16))
    return ports


@pytest.fixture(scope="module", params=["view", "play"])
def server(request, isolated, runs, tmp_path_factory):
    """A served process: (its Popen, its URL, its port, its token, the PIDs of its tree)."""
    args = ["view", str(runs[0])] if request.param == "view" else ["play", "--out", str(tmp_path_factory.mktemp("rec"))]
    proc = start(*args, "--no-browser", "--port", "0")
    try:
        url = served_url(proc)
        m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)", url)
        assert m, url
        yield proc, url, int(m.group(1)), m.group(2), tree(proc.pid)
    finally:
        if proc.poll() is None:
            stop(proc)


def test_the_tree_listens_on_the_guard_port_only_and_viser_cannot_be_reached(server):
    proc, _, port, _, pids = server
    assert len(pids) == 2  # the command and its isolated child (unshare execs it)
    inodes = {i for p in pids for i in sockets(p)}
    assert listening(inodes) == {port}
    inner = listening(inodes, f"/proc/{pids[-1]}/net")  # the child's namespace: viser's port
    assert inner and port not in inner
    for p in inner:
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.1", p), timeout=5).close()


def request(port: int, headers: dict, path: str = "/", upgrade: bool = False) -> int:
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
    for k, v in {**(WS if upgrade else {}), **headers}.items():
        c.putheader(k, v)
    c.endheaders()
    r = c.getresponse()
    if r.status != 101:
        r.read()
    c.close()
    return r.status


FORGED = {  # name: (Host, Origin, which token: "query", "cookie", "other port's cookie", "wrong", None)
    "foreign host": ("evil.example", None, "query"),
    "rebound name": ("127.0.0.1.evil.example:{port}", None, "query"),
    "foreign host with port": ("evil.example:{port}", "http://evil.example:{port}", "query"),
    "foreign origin": ("127.0.0.1:{port}", "http://evil.example", "query"),
    "null origin": ("127.0.0.1:{port}", "null", "query"),
    "another port's origin": ("127.0.0.1:{port}", "http://127.0.0.1:{other}", "query"),
    "https origin": ("127.0.0.1:{port}", "https://127.0.0.1:{port}", "cookie"),
    "no host": ("", None, "query"),
    "no token": ("127.0.0.1:{port}", "http://127.0.0.1:{port}", None),
    "wrong token": ("127.0.0.1:{port}", "http://127.0.0.1:{port}", "wrong"),
    "other port's cookie": ("127.0.0.1:{port}", "http://127.0.0.1:{port}", "other port's cookie"),
}
HONEST = {
    "token in the URL": ("127.0.0.1:{port}", "http://127.0.0.1:{port}", "query"),
    "cookie": ("127.0.0.1:{port}", "http://127.0.0.1:{port}", "cookie"),
    "localhost, no origin": ("localhost:{port}", None, "cookie"),
}


def _send(port: int, token: str, case: tuple, upgrade: bool) -> int:
    host, origin, how = (None if v is None else v.format(port=port, other=port + 1) for v in case)
    headers = {"Host": host} if host else {}
    if origin is not None:
        headers["Origin"] = origin
    path = "/"
    if how == "query":
        path = f"/?token={token}"
    elif how == "wrong":
        path = f"/?token={token[:-1]}{'A' if token[-1] != 'A' else 'B'}"
    elif how == "cookie":
        headers["Cookie"] = f"rcmbench-token-{port}={token}"
    elif how == "other port's cookie":
        headers["Cookie"] = f"rcmbench-token-{port + 1}={token}"
    return request(port, headers, path, upgrade)


@pytest.mark.parametrize("upgrade", [False, True], ids=["GET", "websocket"])
@pytest.mark.parametrize("case", FORGED, ids=list(FORGED))
def test_a_forged_host_origin_or_token_is_refused_on_every_port(server, case, upgrade):
    proc, _, port, token, pids = server
    ports = listening({i for p in pids for i in sockets(p)})
    assert ports == {port}
    for p in ports:
        assert _send(p, token, FORGED[case], upgrade) == 403


@pytest.mark.parametrize("upgrade", [False, True], ids=["GET", "websocket"])
@pytest.mark.parametrize("case", HONEST, ids=list(HONEST))
def test_the_page_with_the_token_is_answered(server, case, upgrade):
    _, _, port, token, _ = server
    assert _send(port, token, HONEST[case], upgrade) == (101 if upgrade else 200)


def test_a_client_with_the_token_speaks_to_viser_through_the_namespace(server):
    _, url, port, token, _ = server
    with connect(f"ws://127.0.0.1:{port}/?token={token}", subprotocols=[f"viser-v{viser.__version__}"],
                 origin=f"http://127.0.0.1:{port}", max_size=None, open_timeout=10) as ws:
        first = ws.recv(timeout=10)
    assert isinstance(first, bytes) and len(first) > 16  # viser's first frame (sizes, then zstd-compressed msgpack)


def test_the_child_stops_when_the_parent_dies(isolated, runs):
    proc = start("view", str(runs[0]), "--no-browser", "--port", "0")
    try:
        served_url(proc)
        child = tree(proc.pid)[-1]
        assert child != proc.pid
        proc.kill()
        proc.wait(timeout=10)
        assert all_gone([child], within_s=15.0)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_another_host_warns_and_asks_for_the_token_with_the_page_own_origin(isolated, runs):
    proc = start("view", str(runs[0]), "--no-browser", "--port", "0", "--host", "0.0.0.0")
    try:
        url = served_url(proc)
        port, token = int(re.search(r":(\d+)/", url).group(1)), url.rsplit("=", 1)[1]
        ws = {"Host": f"myhost.example:{port}", "Origin": f"http://myhost.example:{port}"}
        assert request(port, ws, f"/?token={token}", upgrade=True) == 101  # reached by a name of its own: fine
        assert request(port, ws, "/", upgrade=True) == 403  # a page of a rebound name has no token
        assert request(port, {**ws, "Origin": "http://evil.example"}, f"/?token={token}", upgrade=True) == 403
    finally:
        err = stop(proc, signal.SIGTERM)
    assert f"warning: --host 0.0.0.0: anyone who can reach 0.0.0.0:{port} and has the URL's token" in err


def test_no_isolation_serves_with_a_warning(runs):
    proc = start("view", str(runs[0]), "--no-browser", "--port", "0", "--no-isolation")
    try:
        url = served_url(proc)
        assert tree(proc.pid) == [proc.pid]
        assert request(int(re.search(r":(\d+)/", url).group(1)), {"Host": "evil.example"}) == 403
    finally:
        err = stop(proc)
    assert "warning: --no-isolation: viser's internal port" in err
