"""The arm's meshes (from its URDF), and where each one is at every step of a trace.

The collision meshes (binary STL; about 5 400 triangles for the UR5) are the real link shapes at a
size a browser replay can carry; their placements come from pinocchio's geometry model of the
same robot the simulator uses (locked joints removed the same way). Meshes that are not binary
STL files are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from rcmbench.robot_files import example_robot_data_share
from rcmbench.scene.robot import LaparoscopeRobot


@dataclass
class Mesh:
    name: str
    vertices: np.ndarray  # (n, 3) [m] in the link frame
    faces: np.ndarray  # (m, 3) vertex indices


def read_binary_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (deduplicated) and faces of a binary STL file."""
    data = path.read_bytes()
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    tri = np.frombuffer(data, dtype=rec, count=n, offset=84)["v"].reshape(-1, 3)
    verts, inverse = np.unique(tri, axis=0, return_inverse=True)
    return verts.astype(np.float64), inverse.reshape(-1, 3).astype(np.uint32)


class RobotMeshes:
    """Meshes of the arm's links and their poses in {s} for given joint angles."""

    def __init__(self, robot: LaparoscopeRobot):
        share = example_robot_data_share()
        self.robot = robot
        spec = robot.spec
        full = pin.buildModelFromUrdf(str(spec.urdf))
        dirs = [str(share.parent), str(share / "robots"), str(spec.urdf.parent), str(spec.urdf.parent.parent)]
        geom = pin.buildGeomFromUrdf(full, str(spec.urdf), pin.GeometryType.COLLISION, package_dirs=dirs)
        if spec.locked:
            _, geom = pin.buildReducedModel(full, geom, [full.getJointId(j) for j in spec.locked], pin.neutral(full))
        self.geom = geom
        self.meshes: list[Mesh] = []
        self.ids: list[int] = []
        for i, g in enumerate(self.geom.geometryObjects):
            path = Path(g.meshPath)
            if path.suffix.lower() != ".stl" or not path.exists():
                continue
            v, f = read_binary_stl(path)
            self.meshes.append(Mesh(g.name, v * np.asarray(g.meshScale), f))
            self.ids.append(i)
        self.gdata = self.geom.createData()
        self.data = robot.model.createData()

    def poses(self, q: np.ndarray) -> np.ndarray:
        """(n_meshes, 4, 4) world poses [m]; meshes on the fixed base get the base pose too."""
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geom, self.gdata, q)
        out = np.empty((len(self.ids), 4, 4))
        for k, i in enumerate(self.ids):
            M = self.gdata.oMg[i]
            if self.geom.geometryObjects[i].parentJoint == 0:
                M = self.robot.base * M
            out[k] = M.homogeneous
        return out
