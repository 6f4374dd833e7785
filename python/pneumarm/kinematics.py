"""Arm kinematics from the description, and the Fig. 5 verification (path → IK → FK).

>>> import numpy as np
>>> a = arm(__import__("pneumarm.description", fromlist=["load"]).load())
>>> np.round(np.array(a.forward([0.0] * 6))[:3, 3], 6).tolist()   # Eq. 6 at θ = 0
[0.0, 0.06, -0.55]
"""

from __future__ import annotations

import numpy as np

from pneumarm._core import Arm
from pneumarm.description import Description


def arm(desc: Description) -> Arm:
    """The modified-DH chain of ``[kinematics]`` (Table 1 with the Eq. 6 offsets) and the
    joint limits of the description."""
    from pneumarm.models import joint_limits
    k = desc["kinematics"]
    return Arm(k["d2"], k["a2"], k["d4"], joint_limits(desc))


def verify(desc: Description, n: int = 400) -> dict:
    """Fig. 5: ``n`` points of the tracking experiment's path → position IK (the within-limits
    branch nearest the previous, ``Arm.nearest_position``) → FK → error (m)."""
    from pneumarm.trajectory import from_description
    a = arm(desc)
    ref = from_description(desc, a)
    path = ref.path.position[:: max(1, len(ref.path.position) // n)]
    seed = [float(v) for v in ref.reference[ref.path_start, :3, 0]] + [0.0, 0.0, 0.0]
    errors = []
    for target in path:
        best = a.nearest_position(target.tolist(), seed)
        if best is None:
            raise ValueError(f"path point {target.tolist()} is not reachable within the joint limits")
        seed = best
        errors.append(np.linalg.norm(np.array(a.forward(seed))[:3, 3] - target))
    return {"points": len(path), "max_error_m": float(max(errors)), "mean_error_m": float(np.mean(errors))}
