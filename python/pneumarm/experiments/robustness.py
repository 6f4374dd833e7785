"""Robustness sweep: Table 2 over many plants with every physical parameter perturbed.

Sample ``k`` multiplies each physical parameter of the *plant*
(:func:`pneumarm.description.physical_parameters`) by a factor drawn uniformly from
``[1 - spread, 1 + spread]`` (seeded by ``seed + k``); the controllers stay those designed from
the model, as on a real arm whose parameters are only known to within ``spread``. Samples run in
parallel processes or on a Dask cluster (:mod:`pneumarm.sweep`), each worker given the description
and the path's joint reference once. Writes ``robustness.parquet`` (one
row per sample and controller: the factors and the Table 2 metrics), ``robustness.json``
(median, 5th and 95th percentiles, worst and the stable fraction per controller and metric)
and ``robustness.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pneumarm import figures, kinematics, plants, plots, sweep, trajectory
from pneumarm.description import Description, perturbed, physical_parameters
from pneumarm.experiments import tracking
from pneumarm.results import write_json, write_table
from pneumarm.tuning import random_factors


def metric_keys(joints: tuple[str, ...] | list[str]) -> list[tuple[str, str]]:
    """The Table 2 metrics summarised, as (group, field) of :func:`tracking.metrics`."""
    return [(p, f) for p, _ in tracking.POINTS for f in ("max_error_mm", "mse_mm2")] + [
        (n, f) for n in joints for f in ("max_abs_error_deg", "mse_deg2")]


def factors(desc: Description, sample: int, spread: float, seed: int) -> dict[str, float]:
    """The factor of each physical parameter of the plant for ``sample``."""
    return random_factors(desc, seed + sample, spread)


def _one(desc: Description, plant: str, controllers: list[str], sample: int, spread: float, seed: int,
         ref: trajectory.JointReference | None = None) -> list[dict]:
    """The rows of ``sample``; ``ref`` is the path's joint reference (built if not given: it
    depends on the model only, so one serves every plant of a sweep)."""
    if ref is None:
        ref = trajectory.from_description(desc, kinematics.tracked(desc))
    f = factors(desc, sample, spread, seed)
    sampled = perturbed(desc, f)
    rows = []
    for kind in controllers:
        r = plants.simulate(sampled, plant, kind, ref.reference, seed=seed + sample, progress=False)
        m = tracking.metrics(sampled, ref, r)
        row = {"sample": sample, "controller": kind, "stable": m["stable"], "stopped": m["stopped"] or ""}
        row.update({f"{g}.{k}": m[g][k] for g, k in metric_keys(desc.names)})
        row.update({f"factor.{k}": v for k, v in f.items()})
        rows.append(row)
    return rows


def summarise(rows: list[dict], controllers: list[str], joints: tuple[str, ...]) -> dict:
    """Per controller and metric: median, 5th and 95th percentiles and worst (stable runs),
    and the fraction of runs that stayed stable."""
    out = {}
    for kind in controllers:
        mine = [r for r in rows if r["controller"] == kind]
        ok = [r for r in mine if r["stable"]]
        stats = {}
        for g, k in metric_keys(joints):
            v = np.array([r[f"{g}.{k}"] for r in ok], dtype=float)
            stats[f"{g}.{k}"] = ({"median": float(np.median(v)), "p5": float(np.percentile(v, 5)),
                                  "p95": float(np.percentile(v, 95)), "worst": float(v.max())}
                                 if len(v) else None)
        out[kind] = {"runs": len(mine), "stable_fraction": len(ok) / max(len(mine), 1), "metrics": stats}
    return out


def run(desc: Description, controllers: list[str], samples: int, spread: float, out: Path,
        plant: str = "mujoco", seed: int = 100, workers: int | None = None, progress: bool = True,
        scheduler: str | None = None, ref: trajectory.JointReference | None = None) -> dict:
    """Runs the sweep (see the module doc) in ``workers`` local processes or on the Dask
    cluster at ``scheduler`` (``tcp://HOST:PORT``) and writes its files into ``out``.
    ``ref``: the path's joint reference of ``desc`` if already built."""
    if samples < 1:
        raise ValueError(f"samples = {samples}: must be >= 1")
    if not 0.0 <= spread < 1.0:
        raise ValueError(f"spread = {spread}: valid range is [0, 1)")
    if plant not in plants.PLANTS:
        raise ValueError(f"unknown plant {plant!r}: expected one of {', '.join(plants.PLANTS)}")
    # The path's IK, once: it refuses a bad path before any worker starts, and every worker
    # receives it (with the description) once, instead of rebuilding it per sample.
    if ref is None:
        ref = trajectory.from_description(desc, kinematics.tracked(desc))
    rows: list[dict] = []
    interrupted = sweep.run(_sample, (desc, ref, plant, controllers, spread, seed), range(samples), rows.extend,
                            workers=workers, scheduler=scheduler, label=f"robustness ({plant})", unit="plant",
                            progress=progress)
    if rows:
        _write(desc, rows, controllers, samples, spread, seed, plant, out, interrupted)
    if interrupted:
        raise KeyboardInterrupt(f"robustness sweep: {len(rows) // len(controllers)} of {samples} samples "
                                f"finished and written")
    return json.loads((out / "robustness.json").read_text())


def _sample(shared: tuple, sample: int) -> list[dict]:
    desc, ref, plant, controllers, spread, seed = shared
    return _one(desc, plant, controllers, sample, spread, seed, ref)


def _write(desc: Description, rows: list[dict], controllers: list[str], samples: int, spread: float, seed: int,
           plant: str, out: Path, interrupted: bool) -> None:
    rows.sort(key=lambda r: (r["sample"], controllers.index(r["controller"])))
    write_table(out / "robustness.parquet", {k: [r[k] for r in rows] for k in rows[0]})
    summary = {"experiment": "robustness sweep (Table 2 over perturbed plants)", "plant": plant,
               "samples": samples, "samples_finished": len(rows) // len(controllers), "interrupted": interrupted,
               "spread": spread, "seed": seed, "joints": list(desc.names),
               "parameters": physical_parameters(desc), "controllers": summarise(rows, controllers, desc.names)}
    write_json(out / "robustness.json", summary)
    figures.draw(plots.robustness_figure, rows, controllers, list(desc.names), out / "robustness.png")


def table_markdown(summary: dict) -> str:
    """Median [5th-95th percentile] of the end-effector and joint maximum errors per controller."""
    kinds = list(summary["controllers"])
    keys = [("end_effector.max_error_mm", "end effector max error (mm)"),
            ("tool.max_error_mm", "tool point max error (mm)")] + [
        (f"{n}.max_abs_error_deg", f"{n} max abs error (deg)") for n in summary["joints"]]
    lines = ["| metric | " + " | ".join(kinds) + " |", "|---|" + "---|" * len(kinds),
             "| stable runs | " + " | ".join(f"{summary['controllers'][k]['stable_fraction']:.0%}" for k in kinds) + " |"]
    for key, label in keys:
        cells = []
        for k in kinds:
            s = summary["controllers"][k]["metrics"][key]
            cells.append("–" if s is None else f"{s['median']:.3f} [{s['p5']:.3f}–{s['p95']:.3f}]")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
