"""The bundled robot files: where the example-robot-data wheel put them, and their joint limits.

Light on purpose (importlib.metadata and the standard XML parser, no pinocchio): the config layer
checks q0 against the URDF's joint limits before anything runs.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from functools import lru_cache
from importlib.metadata import distribution
from pathlib import Path

URDF_RELPATH = "robots/ur_description/urdf/ur5_robot.urdf"
BUNDLED_URDFS = {"ur5": URDF_RELPATH}


@lru_cache(maxsize=1)
def example_robot_data_share() -> Path:
    """The ``share/example-robot-data`` folder installed by the example-robot-data wheel."""
    dist = distribution("example-robot-data")
    for f in dist.files or ():
        s = str(f).replace("\\", "/")
        if s.endswith(URDF_RELPATH):
            root = Path(str(dist.locate_file(f)))
            for _ in URDF_RELPATH.split("/"):
                root = root.parent
            return root
    raise FileNotFoundError(f"{URDF_RELPATH} not found in the example-robot-data wheel")


def urdf_path(model: str) -> Path:
    """The URDF of a bundled arm (``ur5``)."""
    return example_robot_data_share() / BUNDLED_URDFS[model]


def ur5_urdf_path() -> Path:
    return urdf_path("ur5")


@lru_cache(maxsize=8)
def joint_limits_deg(model: str) -> tuple[tuple[float, float], ...]:
    """``(lower, upper)`` [deg] of each actuated joint of a bundled arm, in URDF order.

    Revolute joints carry their ``<limit lower upper>``; continuous joints are unbounded (±inf).
    These are the values pinocchio reads into ``lowerPositionLimit`` / ``upperPositionLimit``.
    """
    root = ET.parse(urdf_path(model)).getroot()
    limits = []
    for joint in root.iter("joint"):
        kind = joint.get("type")
        if kind == "continuous":
            limits.append((-math.inf, math.inf))
        elif kind in ("revolute", "prismatic"):
            lim = joint.find("limit")
            lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
            hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
            limits.append((math.degrees(lo), math.degrees(hi)))
    return tuple(limits)
