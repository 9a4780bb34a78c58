"""A run's 3-D scene in viser: the arm drawn from its URDF meshes, the shaft, the trocar, the RCM point,
the target, and the camera frustum carrying the camera image. One scene for the live playground,
the replay and the exported animations (viser's WebGL renderer does depth, so the arm, shaft and
trocar occlude each other as they should).

Positions arrive as trace rows (SPEC §9: mm, {s}); the scene is in metres.
"""

from __future__ import annotations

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


def _xyz(row: pd.Series, name: str) -> np.ndarray:
    return np.array([row[f"{name}_x"], row[f"{name}_y"], row[f"{name}_z"]], dtype=float) * MM


def _wxyz(q: pin.Quaternion) -> np.ndarray:
    x, y, z, w = q.normalized().coeffs()  # pinocchio stores (x, y, z, w); viser takes (w, x, y, z)
    return np.array([w, x, y, z])


def wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix."""
    return _wxyz(pin.Quaternion(np.asarray(R, dtype=float)))


def z_to(direction: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of the rotation taking the z axis to ``direction``."""
    return _wxyz(pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), np.asarray(direction, dtype=float)))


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
    half = 1.0  # [m]
    table = np.array([[-half, -half, 0.0], [half, -half, 0.0], [half, half, 0.0], [-half, half, 0.0]]) + [0.0, 0.5, -0.001]
    server.scene.add_mesh_simple("/table", table, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32), color=TABLE,
                                 side="double", cast_shadow=False, receive_shadow=False)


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


def view_of(row: pd.Series, robot: LaparoscopeRobot, camera: dict, desired_poly: np.ndarray | None) -> View:
    """The view at one trace row (the row's columns as SPEC §9 names them)."""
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
        self.shaft = scene.add_cylinder(f"{prefix}/shaft", radius=0.005, height=self.L_rod, color=color)
        self.bend = None
        if robot.bending is not None:
            n = 8
            self.bend = scene.add_line_segments(f"{prefix}/bending", points=np.zeros((n, 2, 3)), colors=color, thickness=6.0, thickness_units="screen")
        self.trocar = scene.add_icosphere(f"{prefix}/trocar", radius=0.012, color=TROCAR, opacity=0.55)
        self.rcm = scene.add_icosphere(f"{prefix}/rcm_point", radius=0.005, color=RCM_POINT)
        self.target = scene.add_mesh_simple(f"{prefix}/target", np.zeros((4, 3)), np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32),
                                            color=TARGET, side="double")
        w, h, fy = float(camera["width"]), float(camera["height"]), float(camera["fy"])
        self.frustum = scene.add_camera_frustum(f"{prefix}/camera", fov=2.0 * np.arctan(h / (2.0 * fy)), aspect=w / h,
                                                scale=0.05, color=color, format="jpeg", thickness=0.0015)

    def set_visible(self, on: bool) -> None:
        for h in [*self.links, self.shaft, self.trocar, self.rcm, self.target, self.frustum] + ([self.bend] if self.bend else []):
            h.visible = on

    def show(self, v: View, bend_points: np.ndarray | None = None, image: bool = True) -> None:
        """Move every object to ``v`` (call inside ``server.atomic()`` to update them as one)."""
        for handle, M in zip(self.links, self.meshes.poses(v.q)):
            handle.position = M[:3, 3]
            handle.wxyz = wxyz(M[:3, :3])
        axis = v.pe - v.pb
        self.shaft.position = v.pb + 0.5 * axis
        self.shaft.wxyz = z_to(axis)
        if self.bend is not None and bend_points is not None:
            p = np.asarray(bend_points, dtype=float) * MM
            self.bend.points = np.stack((p[:-1], p[1:]), axis=1)
        self.trocar.position = v.ptro
        self.rcm.position = v.prcm
        self.target.vertices = v.corners
        self.frustum.position = v.pc
        self.frustum.wxyz = wxyz(v.Rc)
        if image:
            self.frustum.image = v.image
