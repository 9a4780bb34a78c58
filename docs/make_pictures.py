"""Regenerate the README's picture, docs/images/readme.png: a frame of the Case 4 helix replay (the
replay's own scene, rendered in headless Chromium) beside the reproduction report's Case 4 figure.

Run by `make pictures` (a fresh `rcmbench reproduce` into a temporary folder, then the composition).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from rcmbench.reproduce import reproduce
from rcmbench.viewer.animate import render_frames

OUT = Path(__file__).parent / "images" / "readme.png"
AT_S = 30.0  # [s] the replay frame's time on the helix
HEIGHT = 420  # [px] of the composed picture


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results"
        reproduce(out, replays=False)
        run = out / "case4b" / "pi1"
        frame = None
        for frame in render_frames(run, fps=1.0 / AT_S, size=(800, 400)):  # frames at 0 s and 30 s
            pass
        figure = Image.open(out / "figures" / "case4b_rcm_error.png").convert("RGB")
        figure = figure.resize((int(figure.width * HEIGHT / figure.height), HEIGHT), Image.LANCZOS)
        replay = Image.fromarray(frame).resize((int(frame.shape[1] * HEIGHT / frame.shape[0]), HEIGHT), Image.LANCZOS)
        canvas = Image.new("RGB", (replay.width + figure.width + 10, HEIGHT), (255, 255, 255))
        canvas.paste(replay, (0, 0))
        canvas.paste(figure, (replay.width + 10, 0))
        OUT.parent.mkdir(parents=True, exist_ok=True)
        canvas.save(OUT, optimize=True)
    print(f"wrote {OUT} ({np.asarray(canvas).shape[1]} x {HEIGHT} px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
