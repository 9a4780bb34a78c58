"""A run's 3-D scene: the arm drawn from its URDF meshes, the shaft, the trocar, the RCM point, the
target, and the camera frustum carrying the camera image. This module holds what the scene is (its
objects' sizes and colours, the table, the frustum's lines, where each object is at a :class:`View`)
and draws it in viser for the live playground and the replay (:class:`RunScene`);
:mod:`rcmbench.viewer.offscreen` draws the same objects off screen for the exported animations.

Positions arrive as trace rows (SPEC §9: mm, {s}); the scene is in metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pinocchio as pin

from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.viewer.camera_image import camera_image
from rcmbench.viewer.meshes import RobotMeshes
from rcmbench.vision.features import desired_image_polygon

PALETTE = [(76, 114, 176), (221, 132, 82), (85, 168, 104), (196, 78, 82), (129, 114, 179), (147, 120, 96)]
ARM = (215, 217, 222)
TABLE = (236, 232, 224)
TROCAR = (214, 39, 40)
RCM_POINT = (31, 70, 200)
TARGET = (46, 160, 67)
MM = 1e-3  # [m/mm]
SHAFT_RADIUS = 0.005  # [m]
TROCAR_RADIUS = 0.012  # [m]
TROCAR_OPACITY = 0.55
RCM_RADIUS = 0.005  # [m]
FRUSTUM_SCALE = 0.05  # [m], viser's frustum size (x y z / 3 = scale^3 for half-widths x, y at depth z)
FRUSTUM_THICKNESS = 0.0015  # [m], viser's line width (world units)
BEND_SEGMENTS = 8  # segments of a flexible scope's bent section
BEND_THICKNESS = 6.0  # [px]
TABLE_HALF = 1.0  # [m], half the table's side
TABLE_CENTRE = (0.0, 0.5, -0.001)  # [m] in {s}, just under z = 0
QUAD = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)  # two triangles of a quadrilateral's corners


def _xyz(row: Mapping, name: str) -> np.ndarray:
    return np.array([row[f"{name}_x"], row[f"{name}_y"], row[f"{name}_z"]], dtype=float) * MM


def _wxyz(q: pin.Quaternion) -> np.ndarray:
    x, y, z, w = q.normalized().coeffs()  # pinocchio stores (x, y, z, w); viser takes (w, x, y, z)
    return np.array([w, x, y, z])


def wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix."""
    return _wxyz(pin.Quaternion(np.asarray(R, dtype=float)))


def z_rotation(direction: np.ndarray) -> pin.Quaternion:
    """The shortest rotation taking the z axis to ``direction``."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), np.asarray(direction, dtype=float)).normalized()


def z_to(direction: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of the rotation taking the z axis to ``direction``."""
    return _wxyz(z_rotation(direction))


def look_at_pose(position: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(w, x, y, z) of a camera at ``position`` looking at ``target`` (OpenCV axes: z forward, x right, y down)."""
    z = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    x /= np.linalg.norm(x)
    return wxyz(np.column_stack((x, np.cross(z, x), z)))


def configure(server) -> None:
    """Lighting and floor shared by every rcmbench scene: viser's default lights without shadows and no
    environment map (software WebGL, as in headless Chromium, renders several times faster so), and
    the table as a plain square at z = 0."""
    server.scene.configure_environment_map(hdri=None)
    server.scene.configure_default_lights(True, cast_shadow=False)
    server.scene.set_up_direction("+z")
    server.scene.add_mesh_simple("/table", table_corners(), QUAD, color=TABLE, side="double", cast_shadow=False,
                                 receive_shadow=False)


def table_corners() -> np.ndarray:
    """(4, 3) [m]: the table, a square at z = 0 (just under it) around the arm and the patient."""
    h = TABLE_HALF
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]) + np.asarray(TABLE_CENTRE)


def frustum_lines(fov: float, aspect: float, scale: float = FRUSTUM_SCALE) -> np.ndarray:
    """(9, 2, 3) [m] segments of viser's camera frustum in the camera frame (z forward, y down): the
    image rectangle, its corners to the origin, and the up mark (as drawn without an image); sized as
    viser sizes it: half-widths x = y aspect, y = z tan(fov / 2) at depth z, scaled so that
    x y z / 3 = ``scale``^3 (``fov`` vertical [rad])."""
    y = np.tan(fov / 2.0)
    x, z = y * aspect, 1.0
    k = scale / np.cbrt(x * y * z / 3.0)
    c = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=float)
    o = np.zeros(3)
    segments = [(c[i], c[(i + 1) % 4]) for i in range(4)] + [(p, o) for p in c] + [(np.array([0, -1.2, 1.0]), np.array([0, -0.9, 1.0]))]
    return np.array(segments) * (np.array([x, y, z]) * k)


def frustum_fov_aspect(camera: dict) -> tuple[float, float]:
    """Vertical field of view [rad] and aspect (width / height) of run.json's camera."""
    w, h, fy = float(camera["width"]), float(camera["height"]), float(camera["fy"])
    return 2.0 * np.arctan(h / (2.0 * fy)), w / h


def shaft_placement(v: "View") -> tuple[np.ndarray, np.ndarray]:
    """The shaft cylinder's centre [m] and axis (from pb to pe, unnormalised) at ``v``."""
    axis = v.pe - v.pb
    return v.pb + 0.5 * axis, axis


def bend_segments(bend_points: np.ndarray) -> np.ndarray:
    """(n - 1, 2, 3) [m] segments of a flexible scope's bent section from its n points [mm]."""
    p = np.asarray(bend_points, dtype=float) * MM
    return np.stack((p[:-1], p[1:]), axis=1)


@dataclass
class View:
    """What the scene shows at one instant ({s}, metres; image in px)."""

    t: float  # [s]
    q: np.ndarray  # arm joint angles [rad]
    pb: np.ndarray
    pe: np.ndarray
    pc: np.ndarray
    Rc: np.ndarray  # (3, 3) camera orientation in {s}
    ptro: np.ndarray
    prcm: np.ndarray
    corners: np.ndarray  # (4, 3) target corners
    image: np.ndarray  # (H, W, 3) the camera image


def view_of(row: Mapping, robot: LaparoscopeRobot, camera: dict, desired_poly: np.ndarray | None) -> View:
    """The view at one trace row (a mapping of the columns SPEC §9 names to their values)."""
    uv = np.array([[row[f"img{n}_u"], row[f"img{n}_v"]] for n in range(1, 5)], dtype=float)
    img = camera_image(int(camera["width"]), int(camera["height"]), uv, np.array([row["sd1"], row["sd2"]], dtype=float),
                       desired_poly, visible=bool(row["visible"]))
    return View(
        t=float(row["t"]), q=np.array([row[f"q{i}"] for i in range(1, robot.nq + 1)], dtype=float),
        pb=_xyz(row, "pb"), pe=_xyz(row, "pe"), pc=_xyz(row, "pc"),
        Rc=np.array([[row[f"Rc_{i}{j}"] for j in range(1, 4)] for i in range(1, 4)], dtype=float),
        ptro=_xyz(row, "ptro"), prcm=_xyz(row, "prcm"),
        corners=np.array([[row[f"v{n}_{a}"] for a in "xyz"] for n in range(1, 5)], dtype=float) * MM, image=img)


def desired_polygon_of(info: dict, trace: pd.DataFrame) -> np.ndarray | None:
    """(4, 2) px of the target at the desired 4-DoF features (None for other feature sets)."""
    if (info.get("feature_options") or {}).get("set", "4dof") != "4dof" or "sd4" not in trace:
        return None
    t = info["scene"]["target"]
    desired = trace[[f"sd{i}" for i in range(1, 5)]].iloc[0].to_numpy(dtype=float)
    return desired_image_polygon(desired, t["width"], t["height"], info["camera"]["fx"])


class RunScene:
    """One run's objects under ``prefix`` in a viser scene; :meth:`show` moves them to a :class:`View`."""

    def __init__(self, scene, robot: LaparoscopeRobot, camera: dict, prefix: str = "/run0", color=PALETTE[0],
                 tint_arm: bool = False):
        self.robot = robot
        self.meshes = RobotMeshes(robot)
        arm = tuple(int(0.55 * a + 0.45 * c) for a, c in zip(ARM, color)) if tint_arm else ARM
        self.links = [scene.add_mesh_simple(f"{prefix}/arm/{m.name}", m.vertices, m.faces, color=arm)
                      for m in self.meshes.meshes]
        self.L_rod = robot.L_rod
        self.shaft = scene.add_cylinder(f"{prefix}/shaft", radius=SHAFT_RADIUS, height=self.L_rod, color=color)
        self.bend = None
        if robot.bending is not None:
            self.bend = scene.add_line_segments(f"{prefix}/bending", points=np.zeros((BEND_SEGMENTS, 2, 3)), colors=color,
                                                thickness=BEND_THICKNESS, thickness_units="screen")
        self.trocar = scene.add_icosphere(f"{prefix}/trocar", radius=TROCAR_RADIUS, color=TROCAR, opacity=TROCAR_OPACITY)
        self.rcm = scene.add_icosphere(f"{prefix}/rcm_point", radius=RCM_RADIUS, color=RCM_POINT)
        self.target = scene.add_mesh_simple(f"{prefix}/target", np.zeros((4, 3)), QUAD, color=TARGET, side="double")
        fov, aspect = frustum_fov_aspect(camera)
        self.frustum = scene.add_camera_frustum(f"{prefix}/camera", fov=fov, aspect=aspect, scale=FRUSTUM_SCALE, color=color,
                                                format="jpeg", thickness=FRUSTUM_THICKNESS)

    def set_visible(self, on: bool) -> None:
        for h in [*self.links, self.shaft, self.trocar, self.rcm, self.target, self.frustum] + ([self.bend] if self.bend else []):
            h.visible = on

    def show(self, v: View, bend_points: np.ndarray | None = None, image: bool = True) -> None:
        """Move every object to ``v`` (call inside ``server.atomic()`` to update them as one)."""
        for handle, M in zip(self.links, self.meshes.poses(v.q)):
            handle.position = M[:3, 3]
            handle.wxyz = wxyz(M[:3, :3])
        self.shaft.position, axis = shaft_placement(v)
        self.shaft.wxyz = z_to(axis)
        if self.bend is not None and bend_points is not None:
            self.bend.points = bend_segments(bend_points)
        self.trocar.position = v.ptro
        self.rcm.position = v.prcm
        self.target.vertices = v.corners
        self.frustum.position = v.pc
        self.frustum.wxyz = wxyz(v.Rc)
        if image:
            self.frustum.image = v.image
