"""Serial chains of revolute joints from URDF, read with the standard library's ElementTree.

Joint ``i`` of the chain is the URDF joint's origin (``xyz``, then ``rpy`` as
``Rz(yaw) Ry(pitch) Rx(roll)``) followed by a rotation about its ``axis``. The chain turns
each joint about its own z axis, so a fixed rotation ``A_i`` taking z onto the axis is
appended to the joint's fixed pose and its inverse put before the next one (or the tool):
``origin · A_i · RotZ(q) · A_iᵀ`` is the URDF joint. ``A_i`` is the identity for an axis
along +z, so the chain's frames are then the URDF link frames. Fixed joints are folded into
the next joint's fixed pose, or into the tool after the last movable joint. Continuous
joints get the limits (-π, π) (the IK wraps a full-turn range instead of clamping it).

>>> chain, names, limits = chain_from_urdf('''<robot name="r">
...   <link name="a"/><link name="b"/><link name="tip"/>
...   <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
...     <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/><limit lower="-1" upper="1"/></joint>
...   <joint name="t" type="fixed"><parent link="b"/><child link="tip"/>
...     <origin xyz="0.2 0 0"/></joint></robot>''')
>>> names, limits, [round(v, 9) for v in chain.forward([0.5])[2][:4]]
(['j'], [(-1.0, 1.0)], [-0.479425539, 0.0, 0.877582562, 0.404114892])
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import numpy as np

from pneumarm._core import Chain, pose_from_rpy

MOVABLE = ("revolute", "continuous")


def _vector(element, attribute: str, default: str, where: str) -> np.ndarray:
    text = element.get(attribute, default) if element is not None else default
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{where}: {attribute}={text!r} must be three finite numbers")
    return np.array(values)


def _origin(joint, where: str) -> np.ndarray:
    """The joint's ``<origin>`` as a 4×4 pose (identity if absent, as URDF specifies)."""
    o = joint.find("origin")
    roll, pitch, yaw = _vector(o, "rpy", "0 0 0", f"{where} <origin>")
    xyz = _vector(o, "xyz", "0 0 0", f"{where} <origin>")
    return np.array(pose_from_rpy(xyz.tolist(), roll, pitch, yaw))   # URDF's R = Rz(y) Ry(p) Rx(r)


def _align(axis: np.ndarray) -> np.ndarray:
    """A 4×4 rotation whose z column is the unit ``axis`` (the shortest turn from z)."""
    t = np.eye(4)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, axis), float(z @ axis)
    s2 = float(v @ v)
    if s2 < 1e-30:
        if c < 0:
            t[:3, :3] = np.diag([1.0, -1.0, -1.0])
        return t
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    t[:3, :3] = np.eye(3) + k + k @ k * ((1 - c) / s2)
    return t


def _parse(text_or_path: str) -> ET.Element:
    text = text_or_path
    if not text_or_path.lstrip().startswith("<"):
        if not os.path.exists(text_or_path):
            raise ValueError(f"URDF: {text_or_path!r} is neither XML nor an existing file")
        with open(text_or_path, encoding="utf-8") as f:
            text = f.read()
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ValueError(f"URDF: not well-formed XML ({e})") from None
    if root.tag != "robot":
        raise ValueError(f"URDF: root element is <{root.tag}>, expected <robot>")
    return root


def _path(root: ET.Element, base_link: str | None, tip_link: str | None) -> list[ET.Element]:
    """The joints from ``base_link`` to ``tip_link``, in order."""
    links = [link.get("name") for link in root.findall("link")]
    by_child, below = {}, {name: [] for name in links}
    for j in root.findall("joint"):
        name = j.get("name")
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            raise ValueError(f"joint {name!r}: needs <parent link=…> and <child link=…>")
        p, c = parent.get("link"), child.get("link")
        for role, link in (("parent", p), ("child", c)):
            if link not in below:
                raise ValueError(f"joint {name!r}: {role} link {link!r} is not a <link> of the robot")
        if c in by_child:
            raise ValueError(f"link {c!r}: child of two joints ({by_child[c].get('name')!r}, {name!r})")
        by_child[c] = j
        below[p].append(j)
    for name, given in (("base_link", base_link), ("tip_link", tip_link)):
        if given is not None and given not in below:
            raise ValueError(f"{name} {given!r} is not a <link> of the robot")
    if base_link is None:
        roots = [name for name in links if name not in by_child]
        if len(roots) != 1:
            raise ValueError(f"URDF: {len(roots)} root links {roots}; give base_link")
        base_link = roots[0]
    if tip_link is None:
        path, link = [], base_link
        while below[link]:
            if len(below[link]) > 1:
                names = [j.get("name") for j in below[link]]
                raise ValueError(f"link {link!r}: branches into joints {names}; give tip_link to pick a serial chain")
            path.append(below[link][0])
            link = path[-1].find("child").get("link")
        return path
    path, link = [], tip_link
    while link != base_link:
        if link not in by_child:
            raise ValueError(f"tip_link {tip_link!r} is not below base_link {base_link!r}")
        path.append(by_child[link])
        link = by_child[link].find("parent").get("link")
    return path[::-1]


def chain_from_urdf(text_or_path: str, base_link: str | None = None, tip_link: str | None = None):
    """The serial chain from ``base_link`` (default: the root link) to ``tip_link`` (default:
    the end of the only branch) of a URDF given as XML text or a file path: ``(Chain,
    joint names, limits)``. Revolute and continuous joints move, fixed joints are folded in;
    any other joint type on the path, a branch without ``tip_link``, or a malformed element
    raises one ``ValueError`` naming it."""
    root = _parse(text_or_path)
    fixed, names, limits = [], [], []
    pending = np.eye(4)
    for j in _path(root, base_link, tip_link):
        name, kind = j.get("name"), j.get("type")
        where = f"joint {name!r}"
        origin = _origin(j, where)
        if kind == "fixed":
            pending = pending @ origin
            continue
        if kind not in MOVABLE:
            raise ValueError(f"{where}: type {kind!r} is not supported (only revolute, continuous and fixed)")
        axis = _vector(j.find("axis"), "xyz", "1 0 0", f"{where} <axis>")
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise ValueError(f"{where} <axis>: xyz must not be zero")
        if kind == "revolute":
            limit = j.find("limit")
            if limit is None:
                raise ValueError(f"{where}: a revolute joint needs <limit lower=… upper=…>")
            try:
                lo, hi = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
            except ValueError:
                raise ValueError(f"{where} <limit>: lower and upper must be numbers") from None
        else:
            lo, hi = -math.pi, math.pi
        align = _align(axis / norm)
        fixed.append((pending @ origin @ align).tolist())
        pending = align.T
        names.append(name)
        limits.append((lo, hi))
    if not names:
        raise ValueError("URDF: no revolute or continuous joint between base_link and tip_link")
    try:
        chain = Chain(fixed, [0.0] * len(names), limits, pending.tolist())
    except ValueError as e:
        raise ValueError(f"URDF chain {names}: {e}") from None
    return chain, names, limits
