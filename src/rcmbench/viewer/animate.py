"""GIF / MP4 of a run, drawn from the replay's scene: the objects of :mod:`rcmbench.viewer.scene`
(meshes, shaft, trocar, RCM point, target, camera frustum) rendered off screen by VTK
(:mod:`rcmbench.viewer.offscreen`), and beside them the camera image the replay shows
(:mod:`rcmbench.viewer.camera_image`). The 3-D view looks from where the replay's camera starts.

Frames go to every file as they are rendered. A GIF's frames are mapped to one 256-colour palette
(made from the first frame and the frames' flat colours) on a worker thread while the next ones
render, and Pillow writes them on close; MP4 goes through imageio with the ffmpeg binary of the
imageio-ffmpeg wheel (the video extra), at x264's ``veryfast`` preset (docs/performance.md).
"""

from __future__ import annotations

import contextlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from rcmbench.outputs import write_with
from rcmbench.viewer import camera_image
from rcmbench.viewer.offscreen import OffscreenScene
from rcmbench.viewer.replay import RecordedRun, run_placement

ANIMATION_SUFFIXES = (".gif", ".mp4")
TITLE_PX = 22  # title strip height [px]
PAPER, INK = (255, 255, 255), (20, 20, 20)  # the title strip's background and text
FLAT_COLOURS = (*camera_image.COLOURS, PAPER, INK)  # unshaded colours of every frame: kept in a GIF's palette
FOV_DEG = 45.0  # vertical field of view of the 3-D view [deg]
X264_PARAMS = ("-preset", "veryfast")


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
    canvas = Image.new("RGB", (view.shape[1] + h, h + TITLE_PX), PAPER)
    canvas.paste(Image.fromarray(view[:, :, :3]), (0, TITLE_PX))
    canvas.paste(Image.fromarray(cam), (view.shape[1], TITLE_PX))
    ImageDraw.Draw(canvas).text((6, 5), title, fill=INK)
    return np.asarray(canvas)


def frame_title(run: RecordedRun, k: int) -> str:
    """The title line of a frame at trace row ``k``: the run, t [s] and d_pivot [mm]."""
    r = run.rows[k]
    return f"{run.name}  t = {r['t']:.1f} s  d_pivot = {r['d_pivot']:.2f} mm"


def render_frames(run_dir: Path, fps: float = 10.0, stride: int = 1, size: tuple[int, int] = (800, 400), progress=None):
    """Yield RGB frames (size[1] + TITLE_PX, size[0], 3): the 3-D view (width size[0] - size[1])
    beside the camera image (size[1] square)."""
    run = RecordedRun.load(Path(run_dir))
    times = frame_times(run, fps, stride)
    position, look = run_placement(run)
    with OffscreenScene(run.robot, run.info["camera"], size=(size[0] - size[1], size[1])) as scene:
        for n, t in enumerate(times):
            k = run.index_at(t)
            v = run.view(k)
            scene.show(v, None if run.bend is None else run.bend[k])
            yield compose(scene.render(position, look, FOV_DEG), v.image, frame_title(run, k))
            if progress:
                progress(n + 1, len(times))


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
            writers = [stack.enter_context(GifWriter(p, fps, FLAT_COLOURS) if p.suffix.lower() == ".gif"
                                           else imageio.get_writer(p, fps=fps, codec="libx264", macro_block_size=2,
                                                                ffmpeg_params=list(X264_PARAMS)))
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
    """A looping GIF at ``fps`` (frame duration 1000/fps ms) with one 256-colour palette for all its
    frames (:func:`palette_of` the first frame and ``colours``, colours a later frame may show first;
    ffmpeg's palettegen also makes one palette per video). Each appended RGB frame is mapped to it on
    a worker thread as it comes (:func:`to_palette`); :meth:`close` writes them all."""

    def __init__(self, path: Path, fps: float, colours=()):
        self.path, self.fps, self.colours = Path(path), fps, tuple(colours)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="gif-palette")
        self._frames = []
        self._palette = None

    def append_data(self, frame: np.ndarray) -> None:
        frame = np.ascontiguousarray(frame[:, :, :3])
        if self._palette is None:
            self._palette = self._pool.submit(palette_of, frame, self.colours)
        self._frames.append(self._pool.submit(lambda f=frame: to_palette(f, self._palette.result())))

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


SWATCH = 0.02  # share of the palette's source image each extra colour fills (so the octree keeps it)


def palette_of(frame: np.ndarray, colours=()) -> Image.Image:
    """A palette image of 256 colours for an RGB frame and the extra ``colours`` ((r, g, b) each),
    by Pillow's fast octree (the median cut costs ten times as much)."""
    h, w = frame.shape[:2]
    rows = max(int(np.ceil(SWATCH * h)), 1)
    strips = [np.broadcast_to(np.asarray(c, dtype=np.uint8), (rows, w, 3)) for c in colours]
    return Image.fromarray(np.concatenate([frame, *strips])).quantize(256, method=Image.Quantize.FASTOCTREE)


def to_palette(frame: np.ndarray, palette: Image.Image) -> Image.Image:
    """An RGB frame mapped to ``palette``'s colours, each pixel to the nearest (no dithering: flat
    surfaces stay flat, and consecutive frames differ only where the scene moved)."""
    return Image.fromarray(frame).quantize(palette=palette, dither=Image.Dither.NONE)


def write_animation(run_dir: Path, out: Path, fps: float = 10.0, stride: int = 1, size=(800, 400), progress=None) -> int:
    """One .gif or .mp4 (by suffix); returns the number of frames."""
    return write_animations(run_dir, [out], fps, stride, size, progress)
