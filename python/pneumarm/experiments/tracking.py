"""End-effector path tracking (paper Figs. 13-17, Table 2) on the arm, every controller.

Table 2 metrics, over the path (the approach move from rest is excluded): per joint the
maximum absolute error and the mean-square error (deg, deg²); the maximum Euclidean error of
Eq. 39 and its mean square (mm, mm²) of two points: ``end_effector``, the origin of the last
joint frame (the paper's quantity, Eq. 6's p), and ``tool``, the tool point, where wrist
errors show. Each compares the point of the true joint angles (the plant's kinematics)
with the same point of the reference angles (the model's).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pneumarm import figures, kinematics, plants, plots, trajectory
from pneumarm.description import Description
from pneumarm.experiments.threads import run_cancellable
from pneumarm.results import write_json, write_table, write_text

#: The paper's Table 2 (NPSMC on the real arm): max |error| and MSE, deg and deg², mm and mm².
PAPER_TABLE2 = {"end_effector": (8.6751, 6.8802), "shoulder": (0.3302, 0.0194),
                "elbow": (0.3082, 0.0080), "wrist": (0.2435, 0.0117)}


#: The two points of Table 2 and the tip of their chains.
POINTS = (("end_effector", False), ("tool", True))


def metrics(desc: Description, ref: trajectory.JointReference, run: dict) -> dict:
    """Table 2 for one run (path part only). A run stopped as unstable keeps the metrics of
    the part it ran (None if it never reached the path) and says why in ``stopped``;
    ``safety`` is the supervisors' first fault (None if no joint was held or stopped)."""
    k0 = ref.path_start
    angle, desired = run["angle"][k0:], run["reference"][k0:]
    names = desc.names
    if len(angle) == 0:
        empty = {n: {"max_abs_error_deg": None, "mse_deg2": None} for n in names}
        points = {p: {"max_error_mm": None, "mse_mm2": None} for p, _ in POINTS}
        return {**empty, **points, "stable": run["stable"], "stopped": run["stopped"],
                "safety": run["safety"]["first_fault"]}
    err = np.degrees(angle - desired)
    out = {n: {"max_abs_error_deg": float(np.abs(err[:, i]).max()),
               "mse_deg2": float(np.mean(err[:, i] ** 2))} for i, n in enumerate(names)}
    for point, tool in POINTS:
        true = kinematics.chain(desc.plant, tool).forward_batch(np.ascontiguousarray(angle))[:, :3, 3]
        wanted = kinematics.chain(desc.model, tool).forward_batch(np.ascontiguousarray(desired))[:, :3, 3]
        e = np.linalg.norm(true - wanted, axis=1) * 1000
        out[point] = {"max_error_mm": float(e.max()), "mse_mm2": float(np.mean(e**2))}
    out["stable"] = run["stable"]
    out["stopped"] = run["stopped"]
    out["safety"] = run["safety"]["first_fault"]
    return out


def table_markdown(results: dict[str, dict], paper: bool = True) -> str:
    """Table 2 as Markdown, ours per controller beside the paper's NPSMC (``paper``: for the
    paper's arm only)."""
    lines = ["| quantity | " + ("paper (NPSMC) | " if paper else "") + " | ".join(results) + " |",
             "|---|" + ("---|" if paper else "") + "---|" * len(results)]
    rows = [("end effector (last joint frame) max error (mm)", "end_effector", "max_error_mm", 0),
            ("end effector (last joint frame) MSE (mm²)", "end_effector", "mse_mm2", 1),
            ("tool point max error (mm)", "tool", "max_error_mm", 0),
            ("tool point MSE (mm²)", "tool", "mse_mm2", 1)]
    first = next(iter(results.values()))
    names = [k for k, v in first.items() if isinstance(v, dict) and "max_abs_error_deg" in v]
    for n in names:
        rows += [(f"{n} max abs error (deg)", n, "max_abs_error_deg", 0), (f"{n} MSE (deg²)", n, "mse_deg2", 1)]
    def cell(r: dict, key: str, field: str) -> str:
        v = r[key][field]
        text = "–" if v is None else f"{v:.4f}"
        return text if r["stable"] else f"{text} (unstable)"

    for label, key, field, col in rows:
        theirs = (f"{PAPER_TABLE2[key][col]:.4f} | " if key in PAPER_TABLE2 else "– | ") if paper else ""
        ours = " | ".join(cell(r, key, field) for r in results.values())
        lines.append(f"| {label} | {theirs}{ours} |")
    stops = [f"- {k}: stopped as unstable, {r['stopped']}" for k, r in results.items() if r["stopped"]]
    return "\n".join(lines + ([""] + stops if stops else [])) + "\n"


def simulate_all(desc: Description, plant: str, controllers: list[str], reference: np.ndarray, seed: int,
                 workers: int | None = None, progress: bool = True) -> dict[str, dict]:
    """:func:`plants.simulate` of every controller along ``reference``, in order; with more
    than one worker (default: one per core, at most one per controller) the MuJoCo runs go to
    threads that Ctrl-C and SIGTERM stop at their next chunk of periods
    (:func:`pneumarm.experiments.threads.run_cancellable`). The decoupled plant runs here: it
    is faster than a thread pool pays off."""
    workers = min(workers or os.cpu_count() or 1, len(controllers))
    bar = tqdm(total=len(controllers), desc=f"tracking ({plant})", unit="controller", disable=not progress)
    runs: dict[str, dict] = {}
    if workers <= 1 or plant == "decoupled":
        for kind in controllers:
            runs[kind] = plants.simulate(desc, plant, kind, reference, seed=seed, progress=progress)
            bar.update()
    else:
        runs = run_cancellable(lambda kind, cancelled: plants.simulate(
            desc, plant, kind, reference, seed=seed, progress=False, cancelled=cancelled),
            controllers, workers, "pneumarm-track", bar.update)
    bar.close()
    return {kind: runs[kind] for kind in controllers}


def run(desc: Description, controllers: list[str], out: Path, plant: str = "mujoco",
        progress: bool = True, render: bool = False, workers: int | None = None,
        ref: trajectory.JointReference | None = None) -> dict:
    """Tracks the description's path with each controller on ``plant`` (the controllers in
    parallel, :func:`simulate_all`); writes ``tracking.parquet``, ``table2.json``,
    ``table2.md``, Figs. 13-17 and (``render``) a MuJoCo frame strip and GIF of the first
    controller's run into ``out``. ``ref``: the path's joint reference of ``desc`` if already
    built (``reproduce`` builds it once for tracking, robustness and safety)."""
    if plant not in plants.PLANTS:
        raise ValueError(f"unknown plant {plant!r}: expected one of {', '.join(plants.PLANTS)}")
    if ref is None:
        ref = trajectory.from_description(desc, kinematics.tracked(desc))
    seed = desc.experiments.tracking.seed
    names = desc.names
    runs = simulate_all(desc, plant, controllers, ref.reference, seed, workers, progress)
    results = {kind: metrics(desc, ref, r) for kind, r in runs.items()}
    logged = [name for name, values in runs[controllers[0]].items() if isinstance(values, np.ndarray) and values.ndim == 2]
    columns: dict[str, np.ndarray] = {"controller": np.concatenate([np.full(r["completed"], kind) for kind, r in runs.items()]),
                                      "time": np.concatenate([r["time"] for r in runs.values()])}
    for name in logged:
        values = np.concatenate([r[name] for r in runs.values()])
        for i, joint in enumerate(names):
            columns[f"{name}_{joint}"] = values[:, i]
    write_table(out / "tracking.parquet", columns)
    summary = {"experiment": "path tracking (Figs. 13-17, Table 2)", "plant": plant,
               "joints": list(names), "tracked_point": desc.experiments.tracking.tracked_point,
               "path": desc.as_dict()["experiments"]["tracking"], "controllers": results,
               "paper_table2": PAPER_TABLE2 if kinematics.table1_lengths(desc.model) else None,
               "units": {"joint errors": "deg, deg^2", "end effector": "mm, mm^2"}}
    shown = [(n, j) for n, j in ((13, "shoulder"), (14, "elbow"), (15, "wrist")) if j in names]
    shown = shown or [(13 + i, j) for i, j in enumerate(names[:3])]
    plotted = figures.columns(runs, ("time", "reference", "angle", "disturbance", "voltage_left"))
    for number, joint in shown:
        figures.draw(plots.joint_tracking_figure, plotted, names.index(joint), ref.path_start,
                     out / f"fig{number}_{joint}.png", f"{joint} joint")
    tip = kinematics.tracked(desc, desc.plant)
    traces = {k: tip.forward_batch(np.ascontiguousarray(r["angle"]))[:, :3, 3] for k, r in runs.items()}
    tools = {k: t[ref.path_start:] for k, t in traces.items()}
    figures.draw(plots.path_figure, ref.path.position, tools, out / "fig16_path.png")
    figures.draw(plots.end_effector_error_figure, ref.path.time, ref.path.position, tools, out / "fig17_ee_error.png")
    if render:
        from pneumarm import render as rendering
        first = controllers[0]
        summary["render"] = {"controller": first, **rendering.render_run(
            desc, runs[first]["angle"], ref.path.position, traces[first], out)}
    write_json(out / "table2.json", summary)
    write_text(out / "table2.md", table_markdown(results, summary["paper_table2"] is not None))
    return summary
