"""Arm kinematics from the description, and the Fig. 5 verification (path → IK → FK).

>>> import numpy as np
>>> a = arm(__import__("pneumarm.description", fromlist=["load"]).load())
>>> np.round(np.array(a.forward([0.0] * 6))[:3, 3], 6).tolist()   # Eq. 6 at θ = 0
[0.0, 0.06, -0.55]
"""

from __future__ import annotations

import math

import numpy as np

from pneumarm._core import Arm
from pneumarm.description import Description


def arm(desc: Description) -> Arm:
    """The modified-DH chain of ``[kinematics]`` (Table 1 with the Eq. 6 offsets)."""
    k = desc["kinematics"]
    return Arm(k["d2"], k["a2"], k["d4"])


def nearest(solutions: list[dict], seed: list[float]) -> dict | None:
    """The within-limits branch closest to ``seed`` (angle differences wrapped to ±π)."""
    ok = [s for s in solutions if s["within_limits"]]
    if not ok:
        return None
    def distance(s):
        d = np.asarray(s["angles"]) - np.asarray(seed)
        return float(np.abs(np.angle(np.exp(1j * d))).sum())
    return min(ok, key=distance)


def circle_path(a: Arm, n: int = 400, radius: float = 0.08) -> np.ndarray:
    """A horizontal circle of wrist-centre positions around the pose q = (0, -30°, 60°, 0, 0, 0)."""
    q0 = [0.0, math.radians(-30), math.radians(60), 0.0, 0.0, 0.0]
    centre = np.array(a.forward(q0))[:3, 3]
    phi = np.linspace(0.0, 2 * math.pi, n)
    return centre + radius * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)


def verify(desc: Description, n: int = 400) -> dict:
    """Fig. 5: desired path → position IK (branch nearest the previous) → FK → error (m)."""
    a = arm(desc)
    path = circle_path(a, n)
    seed = [0.0, math.radians(-30), math.radians(60), 0.0, 0.0, 0.0]
    errors = []
    for target in path:
        result = a.inverse_position(target.tolist())
        best = nearest(result["solutions"], seed) if result["reachable"] else None
        if best is None:
            raise ValueError(f"path point {target.tolist()} is not reachable within the joint limits")
        seed = best["angles"]
        errors.append(np.linalg.norm(np.array(a.forward(seed))[:3, 3] - target))
    return {"points": n, "max_error_m": float(max(errors)), "mean_error_m": float(np.mean(errors))}
