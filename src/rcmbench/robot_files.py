"""The arms: bundled URDFs (from the example-robot-data wheel) or a user's, read without pinocchio.

An arm is a URDF, the flange frame that carries the laparoscope's connector {b}, and the joints
held fixed at zero (a gripper's fingers). :func:`arm_spec` reads the URDF's XML (the standard
library's parser: the config layer checks q0 against the limits before anything runs) and lists
the actuated (revolute) joints in URDF order with their limits, the ones pinocchio reads into
``lowerPositionLimit`` / ``upperPositionLimit`` (``tests/scene/test_robot.py`` compares them).

Bundled: ``ur5`` and ``ur10`` (6 DoF, flange ``tool0``), ``panda`` (Franka Emika Panda, 7 DoF,
flange ``panda_link8``, its two finger joints locked) and ``xarm7`` (UFACTORY xArm 7, 7 DoF,
flange ``link_eef``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from importlib.metadata import distribution
from pathlib import Path

from rcmbench.urdf_check import UrdfError, check_urdf

URDF_RELPATH = "robots/ur_description/urdf/ur5_robot.urdf"


@dataclass(frozen=True)
class BundledArm:
    urdf: str  # relative to example-robot-data's share folder
    flange: str
    locked: tuple[str, ...] = ()
    label: str = ""


BUNDLED_ARMS = {
    "ur5": BundledArm(URDF_RELPATH, "tool0", label="Universal Robots UR5"),
    "ur10": BundledArm("robots/ur_description/urdf/ur10_robot.urdf", "tool0", label="Universal Robots UR10"),
    "panda": BundledArm("robots/panda_description/urdf/panda.urdf", "panda_link8",
                        ("panda_finger_joint1", "panda_finger_joint2"), label="Franka Emika Panda"),
    "xarm7": BundledArm("robots/xarm_description/urdf/xarm7.urdf", "link_eef", label="UFACTORY xArm 7"),
}
URDF_MODEL = "urdf"  # robot.model for a user's URDF (robot.urdf, robot.flange)


@dataclass(frozen=True)
class Joint:
    name: str
    lower_deg: float
    upper_deg: float


@dataclass(frozen=True)
class ArmSpec:
    """What a scene's ``[robot]`` resolves to: the URDF, the flange, the locked and the actuated joints."""

    name: str
    urdf: Path
    flange: str
    locked: tuple[str, ...]
    joints: tuple[Joint, ...]  # actuated, in URDF order (the decision vector's order)

    @property
    def n_joints(self) -> int:
        return len(self.joints)


class ArmError(ValueError):
    """A URDF, flange or locked joint that cannot be an rcmbench arm (the message says why)."""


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
    """The URDF of a bundled arm."""
    return example_robot_data_share() / BUNDLED_ARMS[model].urdf


def arm_spec(model: str = "ur5", urdf: str | None = None, flange: str | None = None,
             locked: tuple[str, ...] = ()) -> ArmSpec:
    """The arm a scene names: a bundled ``model``, or ``model = "urdf"`` with a URDF path and flange."""
    if model == URDF_MODEL:
        if urdf is None or flange is None:
            raise ArmError("model = 'urdf' needs urdf (the file's path) and flange (the frame {b} is mounted on)")
        path = Path(urdf).expanduser()
    elif model in BUNDLED_ARMS:
        if urdf is not None:
            raise ArmError(f"urdf is for model = 'urdf'; '{model}' is bundled")
        arm = BUNDLED_ARMS[model]
        path, flange, locked = urdf_path(model), flange or arm.flange, tuple(locked) or arm.locked
    else:
        raise ArmError(f"unknown arm '{model}'; allowed: {', '.join(BUNDLED_ARMS)} or 'urdf' (with a urdf path)")
    return _read_arm(model, str(path), flange, tuple(locked))


MAX_URDF_BYTES = 16 << 20


@lru_cache(maxsize=32)
def _read_arm(name: str, path: str, flange: str, locked: tuple[str, ...]) -> ArmSpec:
    p = Path(path)
    if not p.is_file():
        raise ArmError(f"urdf: {'no such file' if not p.exists() else 'not a regular file'}: {path}")
    if p.stat().st_size > MAX_URDF_BYTES:
        raise ArmError(f"urdf: {path} is larger than {MAX_URDF_BYTES} bytes")
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError, UnicodeDecodeError) as e:
        raise ArmError(f"urdf: {path} is not a readable URDF ({e})") from None
    if root.tag != "robot":
        raise ArmError(f"urdf: {path} is not a URDF (its root element is <{root.tag}>, not <robot>)")
    try:
        check_urdf(root)
    except UrdfError as e:
        raise ArmError(f"urdf: {Path(path).name}: {e}") from None
    frames = {e.get("name") for e in root.findall("link")} | {e.get("name") for e in root.findall("joint")}
    if flange not in frames:
        raise ArmError(f"flange '{flange}' is neither a link nor a joint of {Path(path).name}")
    unknown = [j for j in locked if j not in {e.get("name") for e in root.findall("joint")}]
    if unknown:
        raise ArmError(f"locked joint(s) {unknown} not in {Path(path).name}")
    joints = []
    for joint in root.findall("joint"):
        kind, jname = joint.get("type"), joint.get("name")
        if kind in ("fixed", None) or jname in locked:
            continue
        if kind != "revolute":
            raise ArmError(f"joint '{jname}' of {Path(path).name} is {kind}: rcmbench arms have revolute joints "
                           "(lock it: robot.locked_joints)")
        lim = joint.find("limit")  # its numbers are finite when given (check_urdf)
        lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
        hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ArmError(f"joint '{jname}' of {Path(path).name} has no finite limits")
        if lo > hi:
            raise ArmError(f"joint '{jname}' of {Path(path).name}: limit lower {lo:g} > upper {hi:g}")
        joints.append(Joint(jname, math.degrees(lo), math.degrees(hi)))
    if not joints:
        raise ArmError(f"{Path(path).name} has no actuated joint")
    return ArmSpec(name, Path(path), flange, locked, tuple(joints))
