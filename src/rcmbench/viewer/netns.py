"""A private network namespace (Linux): whether one can be made here, and its loopback brought up.

Standard library only: ``python -I netns.py``, run inside ``unshare --user --map-root-user --net``,
is the probe :func:`isolation_problem` runs.
"""

from __future__ import annotations

import fcntl
import shutil
import socket
import struct
import subprocess
import sys

UNSHARE = ["unshare", "--user", "--map-root-user", "--net", "--"]
_SIOCGIFFLAGS, _SIOCSIFFLAGS, _IFF_UP = 0x8913, 0x8914, 0x1


def interfaces() -> list[str]:
    """The network interfaces of this process's namespace."""
    with open("/proc/self/net/dev") as f:
        return [line.split(":", 1)[0].strip() for line in f.readlines()[2:]]


def loopback_up() -> None:
    """Bring ``lo`` up (a new namespace has it down); needs CAP_NET_ADMIN in the namespace."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        flags = struct.unpack("16sH", fcntl.ioctl(s, _SIOCGIFFLAGS, struct.pack("16sH", b"lo", 0))[:18])[1]
        fcntl.ioctl(s, _SIOCSIFFLAGS, struct.pack("16sH", b"lo", flags | _IFF_UP))


def isolation_problem() -> str | None:
    """Why a private network namespace with a working loopback cannot be made here, or None when it can."""
    if shutil.which("unshare") is None:
        return "util-linux's unshare is not on PATH"
    try:
        r = subprocess.run(UNSHARE + [sys.executable, "-I", __file__], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"unshare did not run ({e})"
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or [f"exit code {r.returncode}"])[-1]
        return f"no private network namespace can be made here ({last.strip()})"
    return None


def _probe() -> None:
    """In the new namespace: only ``lo``, which comes up and takes a listening socket."""
    if interfaces() != ["lo"]:
        sys.exit(f"not a private network namespace: interfaces {interfaces()}")
    loopback_up()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()


if __name__ == "__main__":
    _probe()
