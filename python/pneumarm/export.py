"""The arm as MuJoCo MJCF and as URDF, generated from the robot description.

Body ``link{i}`` carries DH frame ``i``: its pose in its parent is the fixed part of Eq. 4,
``RotX(α_{i-1}) TransX(a_{i-1}) TransZ(d_i) RotZ(offset_i)``, and its hinge turns about its
own z axis, so MuJoCo's and pinocchio's joint angles are the paper's θ. Masses: the turret
(link 1) a cylinder on the base axis, the upper arm (link 2) a cylinder along a2, the forearm
(link 3) a cylinder along d4, the wrist mass split over links 4-6 as spheres at the wrist
centre, and the payload a sphere ``wrist_length`` along the tool axis. Joint friction and
limits come from the description; the motor's reflected rotor inertia is MuJoCo's
``armature`` on joint 1. XML is written with the standard library's ElementTree.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from pneumarm.description import Description
from pneumarm.models import JOINT_NAMES, is_motor, joint_limits


def _link_offsets(desc: Description) -> list[tuple[np.ndarray, np.ndarray]]:
    """(position, rotation) of each DH frame in its parent at θ = 0, from the Rust chain's
    frames (so the exported bodies cannot drift from our kinematics)."""
    from pneumarm.kinematics import arm
    frames = [np.eye(4)] + [np.array(f) for f in arm(desc).frames([0.0] * 6)]
    out = []
    for parent, child in zip(frames, frames[1:]):
        r = parent[:3, :3].T
        out.append((r @ (child[:3, 3] - parent[:3, 3]), r @ child[:3, :3]))
    return out


def _quat(r: np.ndarray) -> list[float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    t = np.trace(r)
    if t > 0:
        w = math.sqrt(1 + t) / 2
        return [w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1 + r[i, i] - r[j, j] - r[k, k]) * 2
    q = [0.0] * 4
    q[0] = (r[k, j] - r[j, k]) / s
    q[1 + i] = s / 4
    q[1 + j] = (r[j, i] + r[i, j]) / s
    q[1 + k] = (r[k, i] + r[i, k]) / s
    return q


def _rpy(r: np.ndarray) -> list[float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    return [math.atan2(r[2, 1], r[2, 2]), -math.asin(max(-1.0, min(1.0, r[2, 0]))), math.atan2(r[1, 0], r[0, 0])]


def _fmt(v) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def _masses(desc: Description) -> list[list[tuple[str, float, np.ndarray, np.ndarray]]]:
    """Per link: (shape, mass, from, to, radius) solids in the link frame; a sphere sits at
    ``from``."""
    k, m = desc["kinematics"], desc["links"]
    z, r = np.zeros(3), m["link_radius"]
    w = m["wrist_mass"]
    tip = np.array([0, 0, m["wrist_length"]])
    return [
        [("cylinder", m["base_mass"], np.array([0, 0, -0.04]), np.array([0, 0, 0.04]), 2 * r)],
        [("cylinder", m["upper_arm_mass"], z, np.array([k["a2"], 0, 0]), r)],
        [("cylinder", m["forearm_mass"], z, np.array([0, k["d4"], 0]), r)],
        [("sphere", w / 4, z, z, 1.2 * r)],
        [("sphere", w / 2, z, z, 1.2 * r)],
        [("sphere", w / 4, z, z, 1.2 * r), ("sphere", m["payload_mass"], tip, tip, r)],
    ]


def mjcf(desc: Description) -> str:
    """The arm as an MJCF model: six hinges named after ``JOINT_NAMES``, timestep = T /
    substeps (the actuator torques are recomputed every sub-step, see ``plants.simulate``)."""
    m, fr = desc["links"], desc["friction"]
    root = ET.Element("mujoco", model="pneumarm")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=f"{desc['control']['period'] / desc['control']['substeps']:.17g}",
                  gravity=_fmt([0, 0, -m["gravity"]]), integrator="implicitfast")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="960", offheight="720")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", rgb1=".25 .28 .32",
                  rgb2=".18 .2 .24", width="256", height="256")
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="8 8")
    ET.SubElement(root, "default")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0.5 -1 1.5", dir="-0.3 0.6 -1", diffuse=".8 .8 .8")
    ET.SubElement(world, "geom", name="mount", type="box", size="0.12 0.12 0.01", pos="0 0 0.06",
                  rgba=".5 .5 .55 1", contype="0", conaffinity="0")
    ET.SubElement(world, "geom", name="floor", type="plane", size="1 1 0.01", pos="0 0 -0.75",
                  material="grid", contype="0", conaffinity="0")
    parent = world
    limits = joint_limits(desc)
    colours = ["0.3 0.3 0.35 1", "0.85 0.45 0.1 1", "0.2 0.5 0.8 1", "0.6 0.6 0.6 1", "0.6 0.6 0.6 1", "0.9 0.8 0.2 1"]
    for i, ((pos, rot), geoms) in enumerate(zip(_link_offsets(desc), _masses(desc))):
        body = ET.SubElement(parent, "body", name=f"link{i + 1}", pos=_fmt(pos), quat=_fmt(_quat(rot)))
        name = JOINT_NAMES[i]
        attrs = dict(name=name, type="hinge", axis="0 0 1", range=_fmt(limits[i]),
                     frictionloss=f"{fr['coulomb']:.17g}", damping=f"{fr['viscous']:.17g}")
        if is_motor(desc, name):
            spec = desc["joints"][name]   # reflected rotor inertia N² J_m
            attrs["armature"] = f"{spec['gear_ratio'] ** 2 * spec['rotor_inertia']:.17g}"
        ET.SubElement(body, "joint", **attrs)
        for shape, mass, a, b, size in geoms:
            g = dict(type=shape, mass=f"{mass:.17g}", rgba=colours[i], contype="0", conaffinity="0",
                     size=f"{size:.17g}")
            if shape == "sphere":
                g.update(pos=_fmt(a))
            else:
                g.update(fromto=_fmt(list(a) + list(b)))
            ET.SubElement(body, "geom", **g)
        parent = body
    ET.SubElement(parent, "site", name="tool", pos="0 0 0", size="0.01")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _inertia(shape: str, mass: float, a: np.ndarray, b: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass and inertia about it, link frame: a solid cylinder a-b or a sphere."""
    if shape == "sphere":
        return a, np.eye(3) * 2 / 5 * mass * radius**2
    axis = b - a
    length = np.linalg.norm(axis)
    u = axis / length
    along = mass * radius**2 / 2
    across = mass * (3 * radius**2 + length**2) / 12
    return (a + b) / 2, across * np.eye(3) + (along - across) * np.outer(u, u)


def urdf(desc: Description) -> str:
    """The arm as URDF: links ``link0`` (base) to ``link6``, revolute joints named after
    ``JOINT_NAMES``, inertias of the same solids as :func:`mjcf`."""
    fr = desc["friction"]
    robot = ET.Element("robot", name="pneumarm")
    ET.SubElement(robot, "link", name="link0")
    limits = joint_limits(desc)
    for i, ((pos, rot), geoms) in enumerate(zip(_link_offsets(desc), _masses(desc))):
        link = ET.SubElement(robot, "link", name=f"link{i + 1}")
        parts = [(mass, *_inertia(shape, mass, a, b, size)) for shape, mass, a, b, size in geoms]
        total = sum(p[0] for p in parts)
        com = sum(p[0] * p[1] for p in parts) / total
        inertia = sum(p[2] + p[0] * ((p[1] - com) @ (p[1] - com) * np.eye(3) - np.outer(p[1] - com, p[1] - com))
                      for p in parts)
        inert = ET.SubElement(link, "inertial")
        ET.SubElement(inert, "origin", xyz=_fmt(com), rpy="0 0 0")
        ET.SubElement(inert, "mass", value=f"{total:.17g}")
        ET.SubElement(inert, "inertia", ixx=f"{inertia[0, 0]:.17g}", ixy=f"{inertia[0, 1]:.17g}",
                      ixz=f"{inertia[0, 2]:.17g}", iyy=f"{inertia[1, 1]:.17g}",
                      iyz=f"{inertia[1, 2]:.17g}", izz=f"{inertia[2, 2]:.17g}")
        joint = ET.SubElement(robot, "joint", name=JOINT_NAMES[i], type="revolute")
        ET.SubElement(joint, "parent", link=f"link{i}")
        ET.SubElement(joint, "child", link=f"link{i + 1}")
        ET.SubElement(joint, "origin", xyz=_fmt(pos), rpy=_fmt(_rpy(rot)))
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=f"{limits[i][0]:.17g}", upper=f"{limits[i][1]:.17g}",
                      effort="100", velocity="10")
        ET.SubElement(joint, "dynamics", damping=f"{fr['viscous']:.17g}", friction=f"{fr['coulomb']:.17g}")
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")
