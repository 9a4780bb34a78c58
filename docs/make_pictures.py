"""Regenerate the README's picture, docs/images/readme.png: the Case 4 helix replay at 30 s (the 3-D
view of `rcmbench view`'s scene, rendered by viser in headless Chromium, and the replay's camera
image) beside the reproduction report's Case 4 figure.

Run by `make pictures` (a fresh `rcmbench reproduce` into a temporary folder, then the composition).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from rcmbench.reproduce import reproduce
from rcmbench.viewer.animate import FOV_DEG, compose, frame_title
from rcmbench.viewer.browser import Chromium
from rcmbench.viewer.replay import Replay, run_placement
from rcmbench.viewer.scene import look_at_pose
from rcmbench.viewer.server import first_client, start_server, stop_server, url_of

OUT = Path(__file__).parent / "images" / "readme.png"
AT_S = 30.0  # [s] the replay frame's time on the helix
HEIGHT = 420  # [px] of the composed picture


def replay_frame(run_dir: Path, size: int = 400) -> np.ndarray:
    """The replay of ``run_dir`` at AT_S: viser's render of its 3-D view from the replay's opening
    camera beside its camera image, under the run's name and time (RGB)."""
    server = start_server(0)
    try:
        replay = Replay(server, [run_dir], at=AT_S)
        try:
            with Chromium((1280, 800)) as browser:
                browser.driver.get(url_of(server))
                client = first_client(server, timeout=60.0)
                position, look = run_placement(replay.runs[0])
                view = client.get_render(size, size, position=position, wxyz=look_at_pose(position, look),
                                         fov=np.radians(FOV_DEG), transport_format="jpeg", timeout=60.0)
        finally:
            replay.close()
        run, k = replay.runs[0], replay.k[0]
        return compose(view, run.view(k).image, frame_title(run, k))
    finally:
        stop_server(server)


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results"
        reproduce(out, replays=False)
        run = out / "case4b" / "pi1"
        frame = replay_frame(run)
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
