"""A run's scene drawn off screen by VTK, for the exported animations: the objects of
:mod:`rcmbench.viewer.scene` (the arm's meshes, the shaft, the bent section, the trocar, the RCM
point, the target, the camera frustum, the table), their sizes and colours and their placement at a
:class:`~rcmbench.viewer.scene.View`, rendered by OpenGL with no window and no browser.

The render window is VTK's EGL window where there is one (headless Linux; Mesa's llvmpipe when
there is no GPU), else OSMesa's, else VTK's default (a hidden window). No multisampling and no
order-independent translucency (the one translucent object, the trocar, is blended over the opaque
ones): software OpenGL pays for both per pixel (docs/performance.md). Two directional lights, as
viser's defaults: a key light from above, a weak fill from below. Lines have widths in pixels
(viser's frustum has one in metres).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from rcmbench.viewer.meshes import RobotMeshes
from rcmbench.viewer.scene import (
    ARM, BEND_SEGMENTS, BEND_THICKNESS, PALETTE, QUAD, RCM_POINT, RCM_RADIUS, SHAFT_RADIUS, TABLE, TARGET, TROCAR,
    TROCAR_OPACITY, TROCAR_RADIUS, View, bend_segments, frustum_fov_aspect, frustum_lines, shaft_placement, table_corners,
    z_rotation,
)

BACKGROUND = (1.0, 1.0, 1.0)
FRUSTUM_WIDTH = 1.0  # [px] the frustum's lines (viser's 1.5 mm is under a pixel at the export's distance)
NEAR_FAR = (0.01, 20.0)  # [m] clipping range of the view's camera
AMBIENT, DIFFUSE, SPECULAR = 0.25, 0.6, 0.1  # surface response: the table comes out light grey, as in viser


class RendererMissing(RuntimeError):
    """VTK is not installed; the message says how to get it."""


def _vtk() -> SimpleNamespace:
    """The VTK modules the scene uses (:class:`RendererMissing` without VTK)."""
    try:
        from vtkmodules import vtkRenderingOpenGL2  # registers the OpenGL back end
        from vtkmodules import vtkCommonCore, vtkCommonDataModel, vtkCommonMath, vtkFiltersCore, vtkFiltersSources, vtkRenderingCore
        from vtkmodules.util import numpy_support
    except ImportError:
        raise RendererMissing("GIF/MP4 export renders the scene with VTK: pip install 'rcmbench[video]'") from None
    return SimpleNamespace(gl=vtkRenderingOpenGL2, core=vtkCommonCore, data=vtkCommonDataModel, math=vtkCommonMath,
                           filters=vtkFiltersCore, sources=vtkFiltersSources, rendering=vtkRenderingCore, np=numpy_support)


def check_renderer() -> None:
    """:class:`RendererMissing` unless VTK is installed and can draw off screen here."""
    _window(_vtk()).Finalize()


def _window(vtk: SimpleNamespace):
    """An off-screen render window: EGL, else OSMesa, else VTK's default; :class:`RendererMissing`
    if none of them has OpenGL here."""
    candidates = [getattr(vtk.gl, name) for name in ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow") if hasattr(vtk.gl, name)]
    for cls in [*candidates, vtk.rendering.vtkRenderWindow]:
        w = cls()
        w.SetOffScreenRendering(1)
        if w.SupportsOpenGL():
            return w
    raise RendererMissing("GIF/MP4 export renders with OpenGL off screen and found none: on a headless Linux, "
                          "install Mesa's EGL (Debian: apt-get install libegl1 libgl1-mesa-dri)")


class OffscreenScene:
    """One run's scene in a VTK render window of ``size`` (width, height) px; :meth:`show` places its
    objects at a :class:`View`, :meth:`render` returns the picture from a camera (RGB uint8).

    ``robot``: the run's :class:`~rcmbench.scene.robot.LaparoscopeRobot`; ``camera``: run.json's
    camera (width, height, fy [px]: the frustum's shape); ``color``: the run's colour (shaft, bent
    section, frustum), as :class:`~rcmbench.viewer.scene.RunScene` takes it."""

    def __init__(self, robot, camera: dict, size: tuple[int, int] = (400, 400), color=PALETTE[0]):
        self._vtk = _vtk()
        self.size = (int(size[0]), int(size[1]))
        self.window = _window(self._vtk)
        try:
            self._build(robot, camera, color)
        except BaseException:
            self.window.Finalize()
            raise

    def _build(self, robot, camera: dict, color) -> None:
        rc = self._vtk.rendering
        self.window.SetSize(*self.size)
        self.window.SetMultiSamples(0)
        self.renderer = rc.vtkRenderer()
        self.renderer.SetBackground(*BACKGROUND)
        self.renderer.SetUseOIT(False)  # one translucent object (the trocar): blending over the opaque ones suffices
        self.renderer.AutomaticLightCreationOff()
        for position, intensity in (((-0.2, -0.2, 1.0), 1.0), ((0.0, 0.0, -1.0), 0.15)):
            light = rc.vtkLight()
            light.SetLightTypeToSceneLight()
            light.SetPositional(False)
            light.SetPosition(*position)
            light.SetFocalPoint(0.0, 0.0, 0.0)
            light.SetIntensity(intensity)
            self.renderer.AddLight(light)
        self.window.AddRenderer(self.renderer)

        self.meshes = RobotMeshes(robot)
        self.links = [self._actor(self._smooth(self._polydata(m.vertices, m.faces)), ARM) for m in self.meshes.meshes]
        cyl = self._vtk.sources.vtkCylinderSource()
        cyl.SetRadius(SHAFT_RADIUS)
        cyl.SetHeight(robot.L_rod)
        cyl.SetResolution(24)
        cyl.CappingOn()
        self.shaft = self._actor(cyl, color)
        self._y_to_z = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # VTK's cylinder is along y
        self.bend = None
        if robot.bending is not None:
            self._bend = self._segments(np.zeros((BEND_SEGMENTS, 2, 3)))
            self.bend = self._actor(self._bend, color)
            self.bend.GetProperty().SetLineWidth(BEND_THICKNESS)
            self.bend.GetProperty().LightingOff()
        self.trocar = self._actor(self._sphere(TROCAR_RADIUS), TROCAR)
        self.trocar.GetProperty().SetOpacity(TROCAR_OPACITY)
        self.trocar.GetProperty().BackfaceCullingOn()  # its front only, as viser draws it (no doubled blending)
        self.rcm = self._actor(self._sphere(RCM_RADIUS), RCM_POINT)
        self._target_points = self._points(np.zeros((4, 3)))
        self.target = self._actor(self._polydata_of(self._target_points, QUAD), TARGET)
        fov, aspect = frustum_fov_aspect(camera)
        self.frustum = self._actor(self._segments(frustum_lines(fov, aspect)), color)
        self.frustum.GetProperty().SetLineWidth(FRUSTUM_WIDTH)
        self.frustum.GetProperty().LightingOff()
        table = self._actor(self._polydata(table_corners(), QUAD), TABLE)
        table.GetProperty().SetSpecular(0.0)  # one flat shade (a highlight would band in a GIF's 256 colours)
        self._grab = None

    # -- building objects --------------------------------------------------------------------------
    def _points(self, xyz: np.ndarray):
        pts = self._vtk.core.vtkPoints()
        pts.SetData(self._vtk.np.numpy_to_vtk(np.ascontiguousarray(xyz, dtype=float), deep=True))
        return pts

    def _polydata_of(self, points, cells: np.ndarray, line: bool = False):
        cells = np.asarray(cells, dtype=np.int64)
        arr = self._vtk.data.vtkCellArray()
        offsets = np.arange(0, cells.size + 1, cells.shape[1], dtype=np.int64)
        arr.SetData(self._vtk.np.numpy_to_vtkIdTypeArray(offsets, deep=True),
                    self._vtk.np.numpy_to_vtkIdTypeArray(cells.ravel(), deep=True))
        poly = self._vtk.data.vtkPolyData()
        poly.SetPoints(points)
        if line:
            poly.SetLines(arr)
        else:
            poly.SetPolys(arr)
        return poly

    def _polydata(self, xyz: np.ndarray, cells: np.ndarray, line: bool = False):
        return self._polydata_of(self._points(xyz), cells, line)

    def _segments(self, segments: np.ndarray):
        """Line segments ((n, 2, 3) [m]) as polydata."""
        return self._polydata(segments.reshape(-1, 3), np.arange(2 * len(segments)).reshape(-1, 2), line=True)

    def _smooth(self, poly):
        """Vertex normals averaged over the faces around each vertex (as viser's meshes are shaded)."""
        f = self._vtk.filters.vtkPolyDataNormals()
        f.SetInputData(poly)
        f.SplittingOff()
        f.ConsistencyOff()
        f.AutoOrientNormalsOff()
        f.Update()
        return f.GetOutput()

    def _sphere(self, radius: float):
        s = self._vtk.sources.vtkSphereSource()
        s.SetRadius(radius)
        s.SetThetaResolution(24)
        s.SetPhiResolution(16)
        return s

    def _actor(self, source, rgb):
        mapper = self._vtk.rendering.vtkPolyDataMapper()
        if hasattr(source, "GetOutputPort"):
            mapper.SetInputConnection(source.GetOutputPort())
        else:
            mapper.SetInputData(source)
        actor = self._vtk.rendering.vtkActor()
        actor.SetMapper(mapper)
        p = actor.GetProperty()
        p.SetColor(*(c / 255.0 for c in rgb))
        p.SetAmbient(AMBIENT)
        p.SetDiffuse(DIFFUSE)
        p.SetSpecular(SPECULAR)
        self.renderer.AddActor(actor)
        return actor

    def _place(self, actor, M: np.ndarray) -> None:
        m = self._vtk.math.vtkMatrix4x4()
        m.DeepCopy(np.ascontiguousarray(M, dtype=float).ravel())
        actor.SetUserMatrix(m)

    # -- one instant -------------------------------------------------------------------------------
    def show(self, v: View, bend_points: np.ndarray | None = None) -> None:
        """Move every object to ``v`` (the same placement as :meth:`RunScene.show`)."""
        for actor, M in zip(self.links, self.meshes.poses(v.q)):
            self._place(actor, M)
        centre, axis = shaft_placement(v)
        M = np.eye(4)
        M[:3, :3] = z_rotation(axis).toRotationMatrix() @ self._y_to_z
        M[:3, 3] = centre
        self._place(self.shaft, M)
        if self.bend is not None and bend_points is not None:
            self._bend.DeepCopy(self._segments(bend_segments(bend_points)))  # any number of points
        self.trocar.SetPosition(*v.ptro)
        self.rcm.SetPosition(*v.prcm)
        self._target_points.SetData(self._vtk.np.numpy_to_vtk(np.ascontiguousarray(v.corners, dtype=float), deep=True))
        M = np.eye(4)
        M[:3, :3], M[:3, 3] = v.Rc, v.pc
        self._place(self.frustum, M)

    def render(self, position: np.ndarray, look_at: np.ndarray, fov_deg: float, up=(0.0, 0.0, 1.0)) -> np.ndarray:
        """(height, width, 3) uint8: the scene from a camera at ``position`` looking at ``look_at``
        [m], vertical field of view ``fov_deg`` [deg]."""
        cam = self.renderer.GetActiveCamera()
        cam.SetPosition(*np.asarray(position, dtype=float))
        cam.SetFocalPoint(*np.asarray(look_at, dtype=float))
        cam.SetViewUp(*up)
        cam.SetViewAngle(float(fov_deg))
        cam.SetClippingRange(*NEAR_FAR)
        self.window.Render()
        if self._grab is None:
            self._grab = self._vtk.rendering.vtkWindowToImageFilter()
            self._grab.SetInput(self.window)
            self._grab.SetInputBufferTypeToRGB()
            self._grab.ReadFrontBufferOff()
            self._grab.ShouldRerenderOff()  # read what render() just drew, not a second rendering
        self._grab.Modified()
        self._grab.Update()
        img = self._grab.GetOutput()
        w, h, _ = img.GetDimensions()
        rgb = self._vtk.np.vtk_to_numpy(img.GetPointData().GetScalars()).reshape(h, w, 3)
        return np.ascontiguousarray(rgb[::-1])  # VTK's rows start at the bottom

    def close(self) -> None:
        self.window.Finalize()

    def __enter__(self) -> "OffscreenScene":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
