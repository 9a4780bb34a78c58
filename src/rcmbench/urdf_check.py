"""What a user's URDF must be before pinocchio reads it: finite numbers, real axes, one tree.

pinocchio takes a URDF's numbers as they are (a NaN origin, an infinite or zero axis gives a
model whose kinematics are NaN) and stops with a C++ exception or an assertion on a broken tree.
:func:`check_urdf` refuses each of those first, naming the element: every ``origin`` (``xyz``,
``rpy``: 3 finite numbers), every joint's ``axis`` (3 finite numbers, not all zero), ``limit``
and ``mass`` / ``inertia`` values (finite), and the tree (each joint's parent and child are
links of the file, no link is the child of two joints, no cycle, one root).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET


class UrdfError(ValueError):
    """A URDF element that cannot be read into a model (the message names it)."""


def _numbers(raw: str | None, count: int, where: str) -> list[float] | None:
    """``raw`` as ``count`` finite numbers (None when absent); UrdfError naming ``where`` otherwise."""
    if raw is None:
        return None
    try:
        values = [float(x) for x in raw.split()]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        what = "a finite number" if count == 1 else f"{count} finite numbers"
        raise UrdfError(f"{where} is '{raw}'; it must be {what}")
    return values


def _origin(elem: ET.Element, where: str) -> None:
    origin = elem.find("origin")
    if origin is not None:
        _numbers(origin.get("xyz"), 3, f"{where} origin xyz")
        _numbers(origin.get("rpy"), 3, f"{where} origin rpy")


def _check_joint(joint: ET.Element, links: set[str]) -> tuple[str, str]:
    """A joint's numbers; its (parent, child) links."""
    where = f"joint '{joint.get('name')}'"
    _origin(joint, where)
    axis = joint.find("axis")
    if axis is not None:
        xyz = _numbers(axis.get("xyz"), 3, f"{where} axis xyz")
        if xyz is not None and not any(xyz):
            raise UrdfError(f"{where} axis xyz is '{axis.get('xyz')}'; it must be a direction (not all zero)")
    limit = joint.find("limit")
    if limit is not None:
        for attr in ("lower", "upper", "velocity", "effort"):
            _numbers(limit.get(attr), 1, f"{where} limit {attr}")
    ends = []
    for end in ("parent", "child"):
        e = joint.find(end)
        link = None if e is None else e.get("link")
        if link is None:
            raise UrdfError(f"{where} has no <{end} link=...>")
        if link not in links:
            raise UrdfError(f"{where} {end} link '{link}' is not a link of the file")
        ends.append(link)
    return ends[0], ends[1]


def _check_link(link: ET.Element) -> None:
    where = f"link '{link.get('name')}'"
    for part in ("inertial", "visual", "collision"):
        for e in link.findall(part):
            _origin(e, f"{where} {part}")
    inertial = link.find("inertial")
    if inertial is not None:
        mass = inertial.find("mass")
        if mass is not None:
            _numbers(mass.get("value"), 1, f"{where} inertial mass")
        inertia = inertial.find("inertia")
        if inertia is not None:
            for attr in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                _numbers(inertia.get(attr), 1, f"{where} inertial inertia {attr}")


def check_urdf(root: ET.Element) -> None:
    """Refuse (UrdfError, naming the element) a URDF pinocchio cannot make a sound model of."""
    names = [link.get("name") for link in root.findall("link")]
    if not names:
        raise UrdfError("it has no <link>")
    if None in names:
        raise UrdfError("a <link> has no name")
    links = set(names)
    for link in root.findall("link"):
        _check_link(link)
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        if joint.get("name") is None:
            raise UrdfError("a <joint> has no name")
        parent, child = _check_joint(joint, links)
        if child in parent_of:
            raise UrdfError(f"joint '{joint.get('name')}' child link '{child}' is already the child of another joint "
                            "(a link has one parent)")
        parent_of[child] = parent
    for start in parent_of:  # walk up from each link: a cycle comes back to where it began
        seen, link = {start}, start
        while link in parent_of:
            link = parent_of[link]
            if link in seen:
                raise UrdfError(f"the joints form a cycle through link '{link}' (a URDF is a tree)")
            seen.add(link)
    roots = sorted(links - set(parent_of))
    if len(roots) != 1:
        raise UrdfError(f"{len(roots)} links have no parent joint ({', '.join(roots[:5])}); a URDF is one tree with one root")
