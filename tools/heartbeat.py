"""Run a command, pass its output through, and say every few seconds that it is still working.

Usage: python tools/heartbeat.py LABEL -- COMMAND [ARGS...]

`make` uses it for the steps that print nothing for minutes (pip's install, the kernel compile): a
line ``  ... LABEL: 35 s`` whenever the command has been silent for HEARTBEAT_S seconds, so a new
user sees that it is working and for how long. The command's exit code is returned as it is.
Standard library only: it runs before the virtual environment exists.
"""

import os
import selectors
import subprocess
import sys
import time

HEARTBEAT_S = 5.0  # [s] silence before a "still working" line


def main(argv: list[str]) -> int:
    if len(argv) < 3 or argv[1] != "--":
        print("usage: heartbeat.py LABEL -- COMMAND [ARGS...]", file=sys.stderr)
        return 2
    label, command = argv[0], argv[2:]
    start = last = time.monotonic()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    out = sys.stdout.buffer
    while True:
        if sel.select(timeout=0.5):
            chunk = os.read(proc.stdout.fileno(), 65536)
            if not chunk:
                break
            out.write(chunk)
            out.flush()
            last = time.monotonic()
        elif time.monotonic() - last >= HEARTBEAT_S:
            out.write(f"  ... {label}: {time.monotonic() - start:.0f} s\n".encode())
            out.flush()
            last = time.monotonic()
    code = proc.wait()
    print(f"  {label}: done in {time.monotonic() - start:.0f} s" if code == 0 else f"  {label}: failed (exit {code})",
          flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
