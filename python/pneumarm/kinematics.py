"""Arm kinematics from the description, and the Fig. 5 verification (path → IK → FK).

A chain of the paper's Table 1 structure (modified DH, the Eq. 6 offsets) is the core's
closed-form 6R ``Arm`` (all eight IK branches); any other chain (DH of any length, either
convention, or a URDF) is the core's general ``Chain`` with numerical IK. Both have the same
methods. The tip is the tool point, or the origin of the last joint frame with
``tool=False`` (the paper's Eq. 6 ``p``).

>>> import numpy as np
>>> from pneumarm.description import load
>>> a = chain(load().model, tool=False)
>>> np.round(np.array(a.forward([0.0] * 6))[:3, 3], 6).tolist()   # Eq. 6 at θ = 0
[0.0, 0.06, -0.55]
"""

from __future__ import annotations

import math

import numpy as np

from pneumarm._core import Arm, Chain
from pneumarm.description import Description, PhysicalArm

#: Table 1's twists α_{i-1} and offsets: the structure the closed-form IK is derived for.
_TABLE1_TWISTS = (0.0, -math.pi / 2, math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2)
_TABLE1_OFFSETS = (0.0, math.pi / 2, -math.pi / 2, 0.0, 0.0, 0.0)


def table1_lengths(arm: PhysicalArm) -> tuple[float, float, float] | None:
    """``(d2, a2, d4)`` if the chain has the paper's Table 1 structure, else None."""
    k = arm.kinematics
    if k.convention != "modified" or len(k.dh) != 6:
        return None
    rows = k.dh
    close = lambda a, b: abs(a - b) < 1e-12  # noqa: E731
    if not all(close(r[0], t) and close(r[3], o) for r, t, o in zip(rows, _TABLE1_TWISTS, _TABLE1_OFFSETS)):
        return None
    d2, a2, d4 = rows[1][2], rows[2][1], rows[3][2]
    zeros = [rows[0][1], rows[0][2], rows[1][1], rows[2][2], rows[3][1], rows[4][1], rows[4][2], rows[5][1], rows[5][2]]
    if any(z != 0.0 for z in zeros) or d2 < 0 or a2 <= 0 or d4 <= 0:
        return None
    return d2, a2, d4


def flange(arm: PhysicalArm) -> np.ndarray:
    """The last joint frame's fixed continuation (4×4): a URDF's fixed joints after its last
    moving one, identity for a DH chain."""
    if arm.kinematics.convention != "urdf":
        return np.eye(4)
    from pneumarm.urdf import chain_from_urdf
    return np.array(chain_from_urdf(str(arm.kinematics.urdf))[0].tool)


def tool_pose(arm: PhysicalArm) -> np.ndarray:
    """The tool point's pose (4×4) in the last joint frame: the flange, then ``[tool]``."""
    from pneumarm import pose_from_rpy
    return flange(arm) @ np.array(pose_from_rpy(list(arm.tool.position), *arm.tool.rpy))


def chain(arm: PhysicalArm, tool: bool = True) -> Arm | Chain:
    """The kinematic chain of ``arm`` with its joint limits; its tip is the tool point
    (``tool``) or the origin of the last joint frame (for a URDF: of its last link, after
    any fixed joints)."""
    from pneumarm.models import joint_limits
    limits = joint_limits(arm)
    pose = tool_pose(arm).tolist() if tool else None
    k = arm.kinematics
    lengths = table1_lengths(arm)
    if lengths is not None:
        return Arm(*lengths, limits, tool=pose)
    if k.convention == "modified":
        return Chain.from_modified_dh([list(r) for r in k.dh], limits, tool=pose)
    if k.convention == "standard":
        return Chain.from_standard_dh([list(r) for r in k.dh], limits, tool=pose)
    from pneumarm.urdf import chain_from_urdf
    imported = chain_from_urdf(str(k.urdf))[0]   # its joint count is checked at load
    return Chain(imported.fixed, imported.offsets, limits, tool=pose if tool else flange(arm).tolist())


def tracked(desc: Description, arm: PhysicalArm | None = None) -> Arm | Chain:
    """The chain of ``arm`` (default: the model) whose tip is the tracking experiment's
    ``tracked_point``."""
    return chain(arm or desc.model, tool=desc.experiments.tracking.tracked_point == "tool")


def verify(desc: Description, n: int = 400) -> dict:
    """Fig. 5: ``n`` points of the tracking experiment's path → IK (the within-limits
    solution nearest the previous, ``nearest``) → FK → error (m)."""
    from pneumarm.trajectory import from_description
    a = tracked(desc)
    ref = from_description(desc, a)
    step = max(1, len(ref.path.position) // n)
    path = ref.path.position[::step]
    seed = [float(v) for v in ref.reference[ref.path_start, :, 0]]
    target = np.array(a.forward(seed))
    errors = []
    for point in path:
        target[:3, 3] = point
        best = a.nearest(target.tolist(), seed)
        if best is None:
            raise ValueError(f"path point {point.tolist()} is not reachable within the joint limits")
        seed = best
        errors.append(np.linalg.norm(np.array(a.forward(seed))[:3, 3] - point))
    return {"points": len(path), "max_error_m": float(max(errors)), "mean_error_m": float(np.mean(errors))}
