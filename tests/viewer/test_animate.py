"""The exported animations: the replay's scene drawn off screen by VTK (no browser), the camera image
beside it, written as GIF and MP4."""

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from rcmbench.cli import app
from rcmbench.viewer import offscreen
from rcmbench.viewer.animate import GifWriter, write_animations
from rcmbench.viewer.offscreen import OffscreenScene
from rcmbench.viewer.replay import RecordedRun, run_placement
from rcmbench.viewer.scene import FRUSTUM_SCALE, PALETTE, TARGET, frustum_lines


def project(p: np.ndarray, position: np.ndarray, look: np.ndarray, fov_deg: float, size: tuple[int, int]) -> np.ndarray:
    """(u, v) [px] of a point [m] in a pinhole view from ``position`` towards ``look`` (z up, v down)."""
    z = (look - position) / np.linalg.norm(look - position)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c = np.array([x, y, z]) @ (p - position)
    f = 0.5 * size[1] / np.tan(np.radians(fov_deg) / 2.0)
    return np.array([0.5 * size[0] + f * c[0] / c[2], 0.5 * size[1] + f * c[1] / c[2]])


def share(img: np.ndarray, uv: np.ndarray, rgb, r: int = 2, tol: float = 60.0) -> float:
    """Share of the pixels within ``r`` px of ``uv`` of the colour ``rgb`` in any shade (shading scales
    a colour, so the colours' directions are compared, within ``tol`` of 255 levels)."""
    u, v = np.round(uv).astype(int)
    patch = img[v - r:v + r + 1, u - r:u + r + 1].reshape(-1, 3).astype(float)
    hue = patch / np.maximum(patch.max(axis=1, keepdims=True), 1.0)
    want = np.asarray(rgb, dtype=float) / max(rgb)
    return float((np.abs(hue - want).max(axis=1) * 255.0 < tol).mean())


def reddish(img: np.ndarray, uv: np.ndarray, r: int = 2) -> float:
    """Share of the pixels within ``r`` px of ``uv`` redder than grey by 20 levels (the translucent
    trocar over whatever is behind it)."""
    u, v = np.round(uv).astype(int)
    patch = img[v - r:v + r + 1, u - r:u + r + 1].reshape(-1, 3).astype(float)
    return float((patch[:, 0] - patch[:, 1:].max(axis=1) > 20.0).mean())


def test_the_offscreen_scene_draws_each_object_where_the_run_has_it(runs):
    run = RecordedRun.load(runs[0])
    v = run.view(len(run.t) // 2)
    size = (320, 240)
    offset = np.array([0.15, -0.15, 0.14])  # [m] the camera from the point; it looks 3 cm beside it
    towards = -offset / np.linalg.norm(offset)
    beside_shaft = np.cross(v.pe - v.pb, towards)
    beside_shaft *= 0.008 / np.linalg.norm(beside_shaft)  # inside the trocar's 12 mm, clear of the 5 mm shaft
    with OffscreenScene(run.robot, run.info["camera"], size=size) as scene:
        scene.show(v)
        looks = ((v.ptro + beside_shaft, reddish), (v.corners.mean(axis=0), lambda img, uv: share(img, uv, TARGET)))
        for point, drawn_there in looks:
            position, look = point + offset, point + np.array([0.03, 0.0, 0.0])
            img = scene.render(position, look, 40.0)
            assert img.shape == (size[1], size[0], 3) and img.dtype == np.uint8
            uv = project(point, position, look, 40.0, size)
            assert 20 < uv[0] < size[0] - 20 and abs(uv[0] - size[0] / 2) > 10  # off centre: tests the image's axes
            assert drawn_there(img, uv) > 0.5, uv
            assert drawn_there(img, np.array(size) - uv) < 0.5  # not mirrored
        scene.show(run.view(0))  # the arm moves with the trace
        before = scene.render(*run_placement(run), 45.0)
        scene.show(run.view(len(run.t) - 1))
        after = scene.render(*run_placement(run), 45.0)
    assert (np.abs(before.astype(int) - after.astype(int)).max(axis=2) > 40).mean() > 0.001


def matrix(actor) -> np.ndarray:
    """(4, 4) an actor's placement (its user matrix, or its position)."""
    m = actor.GetMatrix()
    return np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])


def test_every_object_is_placed_as_the_trace_and_the_viser_scene_have_it(runs):
    run = RecordedRun.load(runs[0])
    with OffscreenScene(run.robot, run.info["camera"], size=(64, 64)) as scene:
        for k in (0, len(run.t) // 2, len(run.t) - 1):
            v = run.view(k)
            scene.show(v)
            for actor, M in zip(scene.links, scene.meshes.poses(v.q), strict=True):
                np.testing.assert_allclose(matrix(actor), M, atol=1e-12)
            h = 0.5 * run.robot.L_rod  # VTK's cylinder runs along its y axis, centred
            ends = (matrix(scene.shaft) @ np.array([[0.0, -h, 0.0, 1.0], [0.0, h, 0.0, 1.0]]).T).T[:, :3]
            np.testing.assert_allclose(ends, [v.pb, v.pe], atol=1e-9)  # from pb to pe
            np.testing.assert_allclose(matrix(scene.frustum)[:3], np.c_[v.Rc, v.pc], atol=1e-12)
            np.testing.assert_allclose(scene.trocar.GetCenter(), v.ptro, atol=1e-9)
            np.testing.assert_allclose(scene.rcm.GetCenter(), v.prcm, atol=1e-9)
            corners = scene.target.GetMapper().GetInput().GetPoints()
            np.testing.assert_allclose([corners.GetPoint(i) for i in range(4)], v.corners, atol=1e-12)


def test_the_shaft_is_drawn_along_the_scope(runs):
    run = RecordedRun.load(runs[0])
    v = run.view(0)
    size = (200, 200)
    axis = (v.pe - v.pb) / np.linalg.norm(v.pe - v.pb)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    with OffscreenScene(run.robot, run.info["camera"], size=size) as scene:
        scene.show(v)
        for f in (0.2, 0.35):  # points on the shaft's outer part, seen square-on from 25 cm
            p = v.pb + f * (v.pe - v.pb)
            img = scene.render(p + 0.25 * side, p + 0.02 * axis, 30.0)
            uv = project(p, p + 0.25 * side, p + 0.02 * axis, 30.0, size)
            assert share(img, uv, PALETTE[0], r=1, tol=70.0) > 0.5, (f, uv)


def test_the_frustum_is_sized_as_viser_sizes_it():
    fov, aspect = np.radians(50.0), 4.0 / 3.0
    seg = frustum_lines(fov, aspect)
    corners = seg[:4, 0]  # the image rectangle, at the far end
    z = corners[0, 2]
    half_w, half_h = np.abs(corners[:, 0]).max(), np.abs(corners[:, 1]).max()
    assert half_h / z == pytest.approx(np.tan(fov / 2.0)) and half_w / half_h == pytest.approx(aspect)
    assert half_w * half_h * z / 3.0 == pytest.approx(FRUSTUM_SCALE ** 3)  # viser's volume rule
    assert np.allclose(seg[4:8, 1], 0.0)  # the four edges meet at the camera


def test_gif_and_mp4_are_rendered_from_the_scene_with_the_meshes(runs, tmp_path):
    import imageio.v3 as iio

    n = write_animations(runs[0], [tmp_path / "run.gif", tmp_path / "run.mp4"], fps=10, stride=3)
    assert n == 11  # 31 steps, every third
    gif = iio.imread(tmp_path / "run.gif", index=None)
    assert gif.shape[0] == 11 and gif.shape[1:3] == (422, 800)
    with Image.open(tmp_path / "run.gif") as im:
        assert im.info["duration"] == 100 and im.info["loop"] == 0  # 10 frames per second, looping
    frames = list(iio.imiter(tmp_path / "run.mp4", plugin="FFMPEG"))
    assert len(frames) == 11 and frames[0].shape[:2] == (422, 800)
    view = gif[5][22:, :400, :3].astype(int)
    grey = (np.abs(view - view.mean(axis=2, keepdims=True)).max(axis=2) < 12) & (view.mean(axis=2) < 225) & (view.mean(axis=2) > 60)
    assert grey.mean() > 0.01  # the arm's shaded grey meshes, not a stick figure
    cam = gif[5][22:, 400:, :3].astype(int)
    assert (np.abs(cam - [46, 160, 67]).max(axis=2) < 40).mean() > 0.002  # the target in the camera image


def test_a_gif_keeps_the_colours_it_is_told_a_later_frame_brings(tmp_path):
    grey = np.full((40, 60, 3), 128, dtype=np.uint8)
    ramp = grey.copy()
    ramp[:, :, 0] = np.arange(60, dtype=np.uint8)[None, :] * 4  # 60 reds in the first frame
    later = ramp.copy()
    later[10:20, 10:20] = (255, 221, 0)  # a yellow the first frame lacks
    with GifWriter(tmp_path / "a.gif", fps=2, colours=[(255, 221, 0)]) as w:
        w.append_data(ramp)
        w.append_data(later)
    with Image.open(tmp_path / "a.gif") as im:
        im.seek(1)
        np.testing.assert_array_equal(np.asarray(im.convert("RGB"))[15, 15], (255, 221, 0))


def test_the_gif_writer_keeps_every_frame_and_its_rate(tmp_path):
    rng = np.random.default_rng(0)
    colours = rng.integers(0, 256, size=(4, 3), dtype=np.uint8)
    frames = [colours[rng.integers(0, 4, size=(30, 40))] for _ in range(5)]
    with GifWriter(tmp_path / "a.gif", fps=4) as w:
        for f in frames:
            w.append_data(f)
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 5 and im.info["duration"] == 250 and im.info["loop"] == 0
        for k, f in enumerate(frames):  # four colours fit any palette: every pixel comes back exactly
            im.seek(k)
            np.testing.assert_array_equal(np.asarray(im.convert("RGB")), f)
    with pytest.raises(RuntimeError), GifWriter(tmp_path / "b.gif", fps=4) as w:
        w.append_data(frames[0])
        raise RuntimeError("rendering failed")
    assert not (tmp_path / "b.gif").exists()


def test_export_cli_shows_progress_and_refuses_bad_folders(runs, tmp_path):
    res = CliRunner().invoke(app, ["export", str(runs[0]), "--html", str(tmp_path / "r.html"), "--gif", str(tmp_path / "r.gif"),
                                   "--stride", "10"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r.html").exists() and (tmp_path / "r.gif").exists()
    assert "frames" in res.output and "wrote" in res.output
    bad = CliRunner().invoke(app, ["export", str(tmp_path), "--html", str(tmp_path / "x.html")])
    assert bad.exit_code == 2 and "not a run folder" in bad.output


def test_export_without_an_off_screen_renderer_says_so_before_rendering(runs, tmp_path, monkeypatch):
    def missing():
        raise offscreen.RendererMissing("GIF/MP4 export renders the scene with VTK: pip install 'rcmbench[video]'")

    monkeypatch.setattr(offscreen, "check_renderer", missing)
    res = CliRunner().invoke(app, ["export", str(runs[0]), "--gif", str(tmp_path / "r.gif")])
    assert res.exit_code == 2 and "rcmbench[video]" in res.output
    assert not (tmp_path / "r.gif").exists()
