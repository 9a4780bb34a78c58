"""GIF / MP4 of a run, rendered from the replay's own scene: viser's WebGL renderer in headless
Chromium draws the 3-D view (meshes, shaft, trocar, RCM point, target, camera frustum), and the
camera image beside it is the same drawing the replay shows (:mod:`rcmbench.viewer.camera_image`).

The browser's window is small (:data:`WINDOW`): a capture renders at its own size, but the page
also redraws its own canvas, at the window's size, several times while a capture settles; and
WebGL draws without multisampling (:data:`EXPORT_FLAGS`), which Mesa's llvmpipe pays for per pixel
(docs/performance.md has the figures).

Frames go to every file as they are rendered. A GIF's frames are converted to their own
256-colour palettes on a worker thread while the browser renders the next ones (the conversion
Pillow's GIF writer would otherwise do for all of them at the end) and Pillow writes them on close;
MP4 goes through imageio with the ffmpeg binary of the imageio-ffmpeg wheel (the video extra).
"""

from __future__ import annotations

import contextlib
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from rcmbench.outputs import write_with
from rcmbench.viewer.browser import Chromium
from rcmbench.viewer.replay import RecordedRun, run_placement
from rcmbench.viewer.scene import RunScene, configure, look_at_pose
from rcmbench.viewer.server import start_server, stop_server, url_of

ANIMATION_SUFFIXES = (".gif", ".mp4")
TITLE_PX = 22  # title strip height [px]
FOV_DEG = 45.0  # vertical field of view of the 3-D view [deg]
WINDOW = (240, 240)  # the headless browser's window [px]: small redraws cheaply (100 x 100 stalled captures here)
EXPORT_FLAGS = ("--webgl-antialiasing-mode=none",)  # no multisampling: the edges llvmpipe would average


def frame_times(run: RecordedRun, fps: float, stride: int) -> np.ndarray:
    """Times [s] of the frames: every ``stride``-th step, or ``fps`` frames per simulated second if
    that is coarser (a 60 s run at 10 fps is 600 frames, whatever its dt)."""
    t = run.t[::stride]
    if len(t) > 1 and fps > 0:
        every = max(int(round(1.0 / (fps * float(np.median(np.diff(t)))))), 1)
        t = t[::every]
    return t


def compose(view: np.ndarray, image: np.ndarray, title: str) -> np.ndarray:
    """The 3-D view and the camera image side by side under a title line (RGB uint8)."""
    h = view.shape[0]
    cam = np.asarray(Image.fromarray(image).resize((h, h), Image.NEAREST))
    canvas = Image.new("RGB", (view.shape[1] + h, h + TITLE_PX), (255, 255, 255))
    canvas.paste(Image.fromarray(view[:, :, :3]), (0, TITLE_PX))
    canvas.paste(Image.fromarray(cam), (view.shape[1], TITLE_PX))
    ImageDraw.Draw(canvas).text((6, 5), title, fill=(20, 20, 20))
    return np.asarray(canvas)


def render_frames(run_dir: Path, fps: float = 10.0, stride: int = 1, size: tuple[int, int] = (800, 400), progress=None):
    """Yield RGB frames (size[1] + TITLE_PX, size[0], 3): the 3-D view (width size[0] - size[1])
    beside the camera image (size[1] square)."""
    run = RecordedRun.load(Path(run_dir))
    times = frame_times(run, fps, stride)
    vw, vh = size[0] - size[1], size[1]
    server = start_server()
    try:
        configure(server)
        scene = RunScene(server.scene, run.robot, run.info["camera"])
        scene.show(run.view(0), None if run.bend is None else run.bend[0], image=False)
        with Chromium(WINDOW, EXPORT_FLAGS) as browser:
            browser.driver.get(url_of(server))
            client = _first_client(server)
            position, look = run_placement(run)
            pose = dict(position=position, wxyz=look_at_pose(position, look), fov=np.radians(FOV_DEG))
            for n, t in enumerate(times):
                k = run.index_at(t)
                v = run.view(k)
                with server.atomic():
                    scene.show(v, None if run.bend is None else run.bend[k], image=False)
                img = client.get_render(vh, vw, transport_format="jpeg", timeout=30.0, **pose)
                r = run.trace.iloc[k]
                title = f"{run.name}  t = {r['t']:.1f} s  d_pivot = {r['d_pivot']:.2f} mm"
                yield compose(img, v.image, title)
                if progress:
                    progress(n + 1, len(times))
    finally:
        stop_server(server)


def _first_client(server, timeout: float = 30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        clients = server.get_clients()
        if clients:
            return next(iter(clients.values()))
        time.sleep(0.05)
    raise RuntimeError(f"the headless browser did not connect to {url_of(server)} within {timeout:g} s")


def write_animations(run_dir: Path, outs: list[Path], fps: float = 10.0, stride: int = 1, size=(800, 400), progress=None) -> int:
    """Write one or more .gif/.mp4 files (by suffix) from one rendering; returns the number of frames."""
    outs = [Path(o) for o in outs]
    for out in outs:
        if out.suffix.lower() not in ANIMATION_SUFFIXES:
            raise ValueError(f"unknown animation format '{out.suffix}'; allowed: {', '.join(ANIMATION_SUFFIXES)}")
        if out.suffix.lower() == ".mp4":
            try:
                import imageio_ffmpeg  # noqa: F401 - the ffmpeg binary imageio writes MP4 with
            except ImportError:
                raise ValueError("MP4 needs the video extra: pip install 'rcmbench[video]'") from None
    n = 0

    def stream(paths: list[Path]) -> None:  # every frame into every file as it is rendered
        nonlocal n
        import imageio.v2 as imageio

        with contextlib.ExitStack() as stack:
            writers = [stack.enter_context(GifWriter(p, fps) if p.suffix.lower() == ".gif"
                                           else imageio.get_writer(p, fps=fps, codec="libx264", macro_block_size=2))
                       for p in paths]
            for frame in render_frames(run_dir, fps, stride, size, progress):
                for w in writers:
                    w.append_data(frame)
                n += 1

    def nest(i: int, paths: list[Path]) -> None:  # each file written atomically (a temporary, then renamed)
        if i == len(outs):
            stream(paths)
        else:
            write_with(outs[i], lambda p: nest(i + 1, [*paths, p]))

    nest(0, [])
    return n


class GifWriter:
    """A looping GIF at ``fps``: each appended RGB frame is converted to its own palette
    (:func:`_to_palette`) on a worker thread as it comes; :meth:`close` writes them all (frame
    duration 1000/fps ms)."""

    def __init__(self, path: Path, fps: float):
        self.path, self.fps = Path(path), fps
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="gif-palette")
        self._frames = []

    def append_data(self, frame: np.ndarray) -> None:
        self._frames.append(self._pool.submit(_to_palette, np.ascontiguousarray(frame)))

    def close(self) -> None:
        try:
            frames = [f.result() for f in self._frames]
        finally:
            self._pool.shutdown(cancel_futures=True)
        if frames:
            frames[0].save(self.path, format="GIF", save_all=True, append_images=frames[1:],
                           duration=round(1000.0 / self.fps), loop=0)

    def __enter__(self) -> "GifWriter":
        return self

    def __exit__(self, kind, *_) -> None:
        if kind is None:
            self.close()
        else:  # rendering failed: nothing to write (the caller's temporary is removed)
            self._pool.shutdown(cancel_futures=True)


def _to_palette(frame: np.ndarray) -> Image.Image:
    """An RGB frame as a palette image of up to 256 colours (Pillow's fast octree: a tenth of the
    median cut's time, 8 against 86 ms for a 800 x 422 frame here, with no visible difference on
    these frames: mean error 1 of 255 levels)."""
    return Image.fromarray(frame[:, :, :3]).quantize(256, method=Image.Quantize.FASTOCTREE)


def write_animation(run_dir: Path, out: Path, fps: float = 10.0, stride: int = 1, size=(800, 400), progress=None) -> int:
    """One .gif or .mp4 (by suffix); returns the number of frames."""
    return write_animations(run_dir, [out], fps, stride, size, progress)
