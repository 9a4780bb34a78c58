"""GIF / MP4 of a run: the 3-D view (links, shaft, trocar, RCM point, target) beside the camera image.

Frames are drawn with matplotlib (Agg) and written by imageio; MP4 uses the ffmpeg binary that
the imageio-ffmpeg wheel ships, so no system ffmpeg is needed.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rcmbench.config import validate_scene  # noqa: E402
from rcmbench.outputs import write_with  # noqa: E402
from rcmbench.report.figures import scene_axes  # noqa: E402
from rcmbench.scene.robot import LaparoscopeRobot  # noqa: E402
from rcmbench.viewer.replay import bent_section, load_run  # noqa: E402


def frames(run_dir: Path, stride: int = 1, size: tuple[int, int] = (800, 400)):
    """Yield RGB frames (H, W, 3) uint8, one per ``stride`` trace steps."""
    tr, info = load_run(run_dir)
    robot = LaparoscopeRobot(validate_scene(info["scene"]))
    cam = info["camera"]
    dpi = 100
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    im = fig.add_subplot(1, 2, 2)
    rows = tr.iloc[::stride]
    pts = []
    for _, r in rows.iterrows():
        q = np.array([r[f"q{i}"] for i in range(1, robot.nq + 1)])
        pts.append(robot.joint_positions(q) * 1e3)
    allp = np.vstack(pts + [tr[[f"v{n}_{a}" for a in "xyz"]].to_numpy() for n in range(1, 5)])
    (links,) = ax.plot([], [], [], color="0.35", lw=3, marker="o", ms=3)
    (shaft,) = ax.plot([], [], [], color="black", lw=2)
    (tro,) = ax.plot([], [], [], "o", color="red", ms=7)
    (rcm,) = ax.plot([], [], [], "o", color="blue", ms=3)
    (tgt,) = ax.plot([], [], [], color="green", lw=2)
    (bend_line,) = ax.plot([], [], [], color="#7a3db8", lw=3)
    bend = bent_section(robot, tr)
    bend = None if bend is None else bend[::stride]
    scene_axes(ax, allp, margin=30.0)
    im.set_xlim(0, cam["width"])
    im.set_ylim(cam["height"], 0)
    im.set_aspect("equal")
    im.set_facecolor("0.12")
    im.set_xlabel("u [px]")
    im.set_ylabel("v [px]")
    (poly,) = im.fill([0], [0], color="green")
    (cen,) = im.plot([], [], "+", color="yellow", ms=10)
    title = fig.suptitle("")
    for k, ((_, r), p) in enumerate(zip(rows.iterrows(), pts)):
        if bend is not None:
            bend_line.set_data_3d(*bend[k].T)
        pb = np.array([r[f"pb_{a}"] for a in "xyz"])
        pe = np.array([r[f"pe_{a}"] for a in "xyz"])
        links.set_data_3d(*np.vstack((p, pb)).T)
        shaft.set_data_3d(*np.vstack((pb, pe)).T)
        tro.set_data_3d([r["ptro_x"]], [r["ptro_y"]], [r["ptro_z"]])
        rcm.set_data_3d([r["prcm_x"]], [r["prcm_y"]], [r["prcm_z"]])
        v = np.array([[r[f"v{n}_{a}"] for a in "xyz"] for n in (1, 2, 3, 4, 1)])
        tgt.set_data_3d(*v.T)
        uv = np.array([[r[f"img{n}_u"], r[f"img{n}_v"]] for n in range(1, 5)])
        if np.all(np.isfinite(uv)):
            poly.set_xy(uv)
            cen.set_data([uv[:, 0].mean()], [uv[:, 1].mean()])
        title.set_text(f"{info['case']}/{info['run']}  t = {r['t']:.1f} s  d_pivot = {r['d_pivot']:.2f} mm")
        fig.canvas.draw()
        yield np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    plt.close(fig)


ANIMATION_SUFFIXES = (".gif", ".mp4")


def write_animation(run_dir: Path, out: Path, fps: float = 10.0, stride: int = 1, size=(800, 400)) -> int:
    """Write a .gif or .mp4 (by suffix); returns the number of frames."""
    out = Path(out)
    kind = out.suffix.lower()
    if kind not in ANIMATION_SUFFIXES:
        raise ValueError(f"unknown animation format '{out.suffix}'; allowed: {', '.join(ANIMATION_SUFFIXES)}")
    if kind == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401 - the ffmpeg binary imageio writes MP4 with
        except ImportError:
            raise ValueError("MP4 needs the video extra: pip install 'rcmbench[video]' (GIF works without it)") from None
    n = 0

    def write(path: Path) -> None:
        nonlocal n
        opts = dict(mode="I", duration=1.0 / fps, loop=0) if kind == ".gif" else dict(fps=fps, codec="libx264", macro_block_size=8)
        with imageio.get_writer(path, **opts) as w:
            for f in frames(run_dir, stride, size):
                w.append_data(f)
                n += 1

    write_with(out, write)  # atomically: a reader never sees half an animation
    return n
