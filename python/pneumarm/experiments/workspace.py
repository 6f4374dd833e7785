"""Workspace (paper Fig. 7): tracked points (the tool, or the last joint frame's origin as
the paper's) of uniformly sampled joint angles within the limits.

The volume estimate counts occupied cubic cells of ``voxel`` edge; it converges from below
as samples grow and overstates by at most a surface layer of cells.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pneumarm import figures, kinematics, plots
from pneumarm.description import Description
from pneumarm.results import write_json, write_table


def sample(desc: Description, samples: int, seed: int) -> np.ndarray:
    """Tracked-point positions (samples, 3), m, for uniform random angles within the joint limits."""
    if samples < 1:
        raise ValueError(f"invalid samples = {samples}: must be >= 1")
    arm = kinematics.tracked(desc)
    lim = np.array(arm.limits)
    q = np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], size=(samples, len(lim)))
    return arm.forward_batch(q)[:, :3, 3]


def volume(points: np.ndarray, voxel: float) -> float:
    """Reachable volume (m³): occupied cells of edge ``voxel`` (m) times the cell volume."""
    if voxel <= 0:
        raise ValueError(f"invalid voxel = {voxel}: must be > 0 m")
    cells = np.unique(np.floor(points / voxel).astype(np.int64), axis=0)
    return float(len(cells) * voxel**3)


def run(desc: Description, out: Path) -> dict:
    """Writes ``workspace.parquet``, ``workspace.json`` and ``fig7_workspace.png`` into ``out``."""
    w = desc.experiments.workspace
    points = sample(desc, w.samples, w.seed)
    reach = np.linalg.norm(points, axis=1)
    summary = {"experiment": "workspace (Fig. 7)", "samples": len(points),
               "volume_m3": volume(points, w.voxel), "voxel_m": w.voxel,
               "reach_min_m": float(reach.min()), "reach_max_m": float(reach.max()),
               "bounds_m": [points.min(0).tolist(), points.max(0).tolist()]}
    write_table(out / "workspace.parquet", {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]})
    write_json(out / "workspace.json", summary)
    figures.draw(plots.workspace_figure, points[:: max(1, len(points) // 20000)], out / "fig7_workspace.png")
    return summary
