"""The scorecard (issue 10): every controller over a fixed battery of paths × plants.

Each case is one reference (a *path*) run on one *plant*; the plant is the description's
plant changed by the case (:func:`pneumarm.description.perturbed`), the controllers are
always designed from the unchanged model, as on a lab's arm whose true values are only known
roughly. Every run is on the MuJoCo arm.

Paths (:data:`PATHS`):

- ``default``, ``default_2x``, ``default_4x``: the description's tracking path
  (``experiments.tracking``; on the reference arm the vertical 60 mm circle) at its own speed,
  twice and four times as fast (``lap_time`` / k, or ``speed`` × k for waypoints);
- ``lemniscate``: a figure of eight of the same size, plane and lap time;
- ``waypoints``: rest-to-rest straight segments round the rectangle that bounds the default
  circle (2 r by 2 r, in the path's plane) at ``experiments.tracking.speed``;
- ``step_15``, ``step_60``: joint-space set-points: from rest every joint steps to +15° (+60°;
  at most 10° inside its upper limit) at 0.5 s, holds for 5 s, steps back to 0 and holds 5 s;
  with ``controllers.setpoint_filter`` on (the default) the steps reach the controllers through
  its rate- and acceleration-limited follower (:mod:`pneumarm.setpoint_filter`), as a lab's
  set-point interface does; the overshoot and settling are still measured against the step.

The first five start with the approach from rest and are scored on the path only, exactly as
Table 2 (:mod:`pneumarm.experiments.tracking`). A step cannot be tracked, so a set-point case is
scored on the last 2 s of each hold (the held error), and its overshoot (% of the step) and
2 % settling time (to the end of the hold; None if it never settles) are recorded beside.

Plants (:data:`PLANTS`): ``nominal``; valve lag and transport delay each × 0.5 and × 2
(every valve type); payload × 0 and × 3; muscle force × 0.8 and × 1.2 (``force_scale``);
friction × 2 (Coulomb and viscous, every joint); and ``random_0`` … ``random_3``, every physical
parameter (:data:`pneumarm.description.PHYSICAL`) × U(0.8, 1.2), seeded 1000 + k (apart from
the tuner's 900, 901 and the robustness sweep's 100 + k).

Every run starts at rest where its plant's pairs at P0 hold the arm, as a lab's arm is when
its soft start hands over to the controller (:func:`pneumarm.plants.rest_angles`): on a
random plant whose pairs are uneven that is a few degrees off θ = 0, and its reference moves
from there to the path's over the first 0.5 s; every other plant rests at θ = 0.

A run is *stable* when it runs to the end (no non-finite state, no joint error beyond the abort
limit: ``experiments.tracking.abort_error``, plus the step for a set-point case) and no joint
reaches a hard stop (within :data:`HARD_STOP_MARGIN` of its limit); ``stopped`` says why not.
Per run: the maximum end-effector error (the last joint frame's origin, the paper's Eq. 6 p:
``end_effector``; and the ``tool`` point) in mm and its RMS, each joint's maximum |error|
(deg), the saturation time (s the command of a joint sits on its limit, the worst joint), and
the valve-command chattering: the total variation per second of each valve's voltage (V/s,
the worst valve), over the scored part. The summary gives, per controller and over the stable
runs of a group of cases, the median, 95th percentile and worst of each.

The ``default``/``nominal`` case is in-sample: the shipped gains were tuned on it.
"""

from __future__ import annotations

import fnmatch
import math
import os
import resource
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pneumarm import kinematics, models, plants, setpoint_filter, sweep, trajectory
from pneumarm.description import Description, apply_overrides, perturbed
from pneumarm.experiments.setpoint import settling_time
from pneumarm.experiments.tracking import POINTS
from pneumarm.results import save_figure, write_json, write_table, write_text
from pneumarm.tuning import random_factors

PATHS = ("default", "default_2x", "default_4x", "lemniscate", "waypoints", "step_15", "step_60")
#: Set-point paths and their step (deg).
STEPS = {"step_15": 15.0, "step_60": 60.0}
#: Plant cases and the factors on the plant's canonical keys (random ones drawn per seed).
PLANT_FACTORS: dict[str, dict[str, float]] = {
    "nominal": {},
    "lag_0.5": {"valves.*.time_constant": 0.5}, "lag_2": {"valves.*.time_constant": 2.0},
    "delay_0.5": {"valves.*.transport_delay": 0.5}, "delay_2": {"valves.*.transport_delay": 2.0},
    "payload_0": {"payload.mass": 0.0}, "payload_3": {"payload.mass": 3.0},
    "force_0.8": {"muscles.*.force_scale": 0.8}, "force_1.2": {"muscles.*.force_scale": 1.2},
    "friction_2": {"joints.*.coulomb_friction": 2.0, "joints.*.viscous_friction": 2.0},
}
#: Seeds of the random ±20 % plants.
RANDOM_SEEDS = {f"random_{k}": 1000 + k for k in range(4)}
RANDOM_SPREAD = 0.2
PLANTS = (*PLANT_FACTORS, *RANDOM_SEEDS)
#: ``--quick``: a battery small enough for tests.
QUICK = ("default/nominal", "default/delay_2", "step_15/nominal", "step_15/lag_2")
#: A joint this close to its limit (rad, 0.25°) is on its hard stop.
HARD_STOP_MARGIN = math.radians(0.25)
#: Set-point timing (s): rest before the step, each hold, the scored end of each hold.
STEP_REST, STEP_HOLD, STEP_SCORED = 0.5, 5.0, 2.0
#: How far inside its upper limit a joint's set-point stays (rad, 10°).
STEP_MARGIN = math.radians(10.0)
#: Groups of cases summarised: all, the default path over every plant, the nominal plant over every path.
GROUPS = {"all": "*/*", "default_path": "default/*", "nominal_plant": "*/nominal"}


def battery() -> list[str]:
    """Every case of the battery, ``PATH/PLANT``, paths first."""
    return [f"{p}/{q}" for p in PATHS for q in PLANTS]


def select(patterns: list[str] | None, quick: bool = False) -> list[str]:
    """The battery's cases matching any of ``patterns`` (``PATH/PLANT``, ``*`` wildcards; a bare
    name matches a path or a plant), in battery order; all (or :data:`QUICK`) without any. A
    pattern matching no case is refused, naming the valid names."""
    cases = battery()
    if not patterns:
        return list(QUICK) if quick else cases
    chosen = set()
    for pat in patterns:
        full = pat if "/" in pat else None
        hits = [c for c in cases if (fnmatch.fnmatchcase(c, full) if full else
                                     pat in c.split("/") or any(fnmatch.fnmatchcase(x, pat) for x in c.split("/")))]
        if not hits:
            raise ValueError(f"--cases {pat!r}: no such battery case; cases are PATH/PLANT with PATH one of "
                             f"{', '.join(PATHS)} and PLANT one of {', '.join(PLANTS)} (* matches any)")
        chosen.update(hits)
    return [c for c in cases if c in chosen]


@dataclass(frozen=True)
class CaseReference:
    """A path's joint reference (N, n, 3), where scoring starts, the scored samples and the
    set-point step (rad per joint, None for a path)."""

    reference: np.ndarray
    path_start: int
    scored: np.ndarray
    step: np.ndarray | None


def _scaled(desc: Description, k: float) -> Description:
    e = desc.experiments.tracking
    key = f"experiments.tracking.speed={e.speed * k!r}" if e.path == "waypoints" else \
        f"experiments.tracking.lap_time={e.lap_time / k!r}"
    return apply_overrides(desc, [key])


def _path_reference(desc: Description, ref: trajectory.JointReference) -> CaseReference:
    n = len(ref.reference)
    return CaseReference(ref.reference, ref.path_start, np.arange(n) >= ref.path_start, None)


def _waypoints(desc: Description) -> trajectory.JointReference:
    e = desc.experiments.tracking
    arm = kinematics.tracked(desc)
    start = np.array(e.start_angles, dtype=float)
    tip = np.array(arm.forward(start.tolist()))[:3, 3]
    r = e.radius
    local = np.array([[0, 0, 0], [0, r, 0], [-2 * r, r, 0], [-2 * r, -r, 0], [0, -r, 0], [0, 0, 0]], dtype=float)
    points = tip + local @ trajectory._plane(e.tilt, e.yaw).T
    path = trajectory.segments(points, e.speed, e.settle_time, desc.control.period)
    tracked = trajectory.joint_reference(arm, path, start)
    approach = trajectory.joint_move(np.zeros(len(start)), start, e.approach_time, desc.control.period)
    return trajectory.JointReference(path, np.concatenate([approach, tracked.reference]), tracked.orientation,
                                     len(approach))


def step_targets(desc: Description, degrees: float) -> np.ndarray:
    """Each joint's set-point (rad): ``degrees``, at most :data:`STEP_MARGIN` inside its upper
    limit (and never below 0)."""
    hi = np.array([h for _, h in models.joint_limits(desc.model)])
    return np.clip(hi - STEP_MARGIN, 0.0, math.radians(degrees))


def _step_reference(desc: Description, degrees: float) -> CaseReference:
    period = desc.control.period
    n = int(round((STEP_REST + 2 * STEP_HOLD) / period))
    t = np.arange(n) * period
    target = step_targets(desc, degrees)
    up = (t >= STEP_REST) & (t < STEP_REST + STEP_HOLD)
    ref = np.zeros((n, len(desc.names), 3))
    ref[up, :, 0] = target
    f = desc.controllers.setpoint_filter
    if f.enabled:
        ref = setpoint_filter.shape(ref[:, :, 0], period, f.rate, f.acceleration)
    first, second = STEP_REST + STEP_HOLD, STEP_REST + 2 * STEP_HOLD
    scored = ((t >= first - STEP_SCORED) & (t < first)) | (t >= second - STEP_SCORED)
    return CaseReference(ref, 0, scored, target)


def reference(desc: Description, path: str) -> CaseReference:
    """The joint reference of battery path ``path`` (see the module doc)."""
    if path in STEPS:
        return _step_reference(desc, STEPS[path])
    if path == "waypoints":
        return _path_reference(desc, _waypoints(desc))
    if path == "lemniscate":
        d = apply_overrides(desc, ['experiments.tracking.path="lemniscate"']) \
            if desc.experiments.tracking.path != "lemniscate" else desc
    elif path == "default":
        d = desc
    else:
        d = _scaled(desc, {"default_2x": 2.0, "default_4x": 4.0}[path])
    return _path_reference(desc, trajectory.from_description(d, kinematics.tracked(d)))


def plant_case(desc: Description, plant: str) -> Description:
    """``desc`` with its plant changed as plant case ``plant`` says (the model unchanged)."""
    if plant in RANDOM_SEEDS:
        return perturbed(desc, random_factors(desc, RANDOM_SEEDS[plant], RANDOM_SPREAD))
    factors = dict(PLANT_FACTORS[plant])
    if "payload.mass" in factors:
        return apply_overrides(desc, [f"plant.payload.mass={desc.plant.payload.mass * factors['payload.mass']!r}"])
    return perturbed(desc, factors) if factors else desc


def run_metrics(desc: Description, case: CaseReference, run: dict) -> dict:
    """The scorecard's metrics of one run (see the module doc); None where nothing was scored."""
    names, period = desc.names, desc.control.period
    k = run["completed"]
    angle, desired = run["angle"][:k], run["reference"][:k]
    lo, hi = np.array(models.joint_limits(desc.plant)).T
    on_stop = (angle <= lo + HARD_STOP_MARGIN) | (angle >= hi - HARD_STOP_MARGIN)
    stopped = run["stopped"]
    if stopped is None and on_stop.any():
        i, j = np.argwhere(on_stop)[0]
        stopped = f"joint {names[j]!r} on its hard stop at t = {i * period:.3f} s"
    out: dict = {"stable": bool(run["stable"] and not on_stop.any()), "stopped": stopped or ""}
    mask = case.scored[:k]
    err = np.degrees(angle - desired)[mask]
    for i, n in enumerate(names):
        out[f"{n}.max_abs_error_deg"] = float(np.abs(err[:, i]).max()) if len(err) else None
    out["joints.max_abs_error_deg"] = float(np.abs(err).max()) if len(err) else None
    for point, tool in POINTS:
        if len(err):
            true = kinematics.chain(desc.plant, tool).forward_batch(np.ascontiguousarray(angle[mask]))[:, :3, 3]
            wanted = kinematics.chain(desc.model, tool).forward_batch(np.ascontiguousarray(desired[mask]))[:, :3, 3]
            e = np.linalg.norm(true - wanted, axis=1) * 1000
            out[f"{point}.max_error_mm"], out[f"{point}.rms_error_mm"] = float(e.max()), float(np.sqrt(np.mean(e**2)))
        else:
            out[f"{point}.max_error_mm"] = out[f"{point}.rms_error_mm"] = None
    seconds = max(int(mask.sum()), 1) * period
    command = run["command"][:k][mask]
    sat = []
    for i, n in enumerate(names):
        c_lo, c_hi = models.command_limits(desc, n)
        tol = 1e-6 * (c_hi - c_lo)
        sat.append(float(((command[:, i] <= c_lo + tol) | (command[:, i] >= c_hi - tol)).sum() * period))
    out["saturation_s"] = max(sat) if len(command) else None
    out["saturation_joint"] = names[int(np.argmax(sat))] if len(command) and max(sat) > 0 else ""
    chatter = {}
    pairs = [i for i, n in enumerate(names) if not desc.model.joint(n).is_motor]
    within = np.diff(np.nonzero(mask)[0]) == 1   # successive samples of one scored window
    for side in ("left", "right"):
        v = run[f"voltage_{side}"][:k][mask]
        for i in pairs:
            chatter[f"{names[i]}.{side}"] = float(np.abs(np.diff(v[:, i]))[within].sum() / seconds) \
                if len(v) > 1 else None
    known = [c for c in chatter.values() if c is not None]
    out["chattering_v_per_s"] = max(known) if known else None
    out["chattering_valve"] = max(chatter, key=lambda key: chatter[key] or 0.0) if known else ""
    if case.step is not None:
        out.update(_step_metrics(desc, case, run))
    return out


def _step_metrics(desc: Description, case: CaseReference, run: dict) -> dict:
    """Worst joint's overshoot (% of its step) and 2 % settling time after the step up and down."""
    period, k = desc.control.period, run["completed"]
    t = np.arange(k) * period
    angle = run["angle"][:k]
    up = (t >= STEP_REST) & (t < STEP_REST + STEP_HOLD)
    down = t >= STEP_REST + STEP_HOLD
    overshoot, settle = 0.0, 0.0
    for i, s in enumerate(case.step):
        if s == 0:
            continue
        overshoot = max(overshoot, float(((angle[up, i] - s) / s).max(initial=0.0)) * 100,
                        float((-angle[down, i] / s).max(initial=0.0)) * 100)
        for mask, target, start in ((up, s, STEP_REST), (down, 0.0, STEP_REST + STEP_HOLD)):
            ts = settling_time(t[mask], angle[mask, i] - target, 0.02 * abs(s), start) if mask.any() else None
            settle = None if ts is None or settle is None else max(settle, ts)
    return {"overshoot_percent": overshoot, "settling_time_s": settle}


def _case(shared: tuple[Description, dict[str, CaseReference]], job: tuple[str, list[str], int]) -> list[dict]:
    """One case on a worker, which received the description and the references once."""
    desc, refs = shared
    name, controllers, seed = job
    return run_case(desc, refs, name, controllers, seed)


def run_case(desc: Description, refs: dict[str, CaseReference], name: str, controllers: list[str],
             seed: int) -> list[dict]:
    """One case (``PATH/PLANT``) with each controller: one row each."""
    path, plant = name.split("/")
    case = refs[path]
    sampled = plant_case(desc, plant)
    abort = desc.experiments.tracking.abort_error + (0.0 if case.step is None else float(case.step.max()))
    rows = []
    for kind in controllers:
        r = plants.simulate(sampled, "mujoco", kind, case.reference, seed=seed, progress=False, abort_error=abort)
        rows.append({"case": name, "path": path, "plant": plant, "controller": kind,
                     **run_metrics(sampled, case, r)})
    return rows


#: The metrics summarised per controller: the summary's name (no dots, so that a docs marker can
#: name it), the run row's column and the label.
SUMMARISED = {"end_effector_max_mm": ("end_effector.max_error_mm", "end effector (frame 6) max error (mm)"),
              "tool_max_mm": ("tool.max_error_mm", "tool point max error (mm)"),
              "joint_max_deg": ("joints.max_abs_error_deg", "worst joint max abs error (deg)"),
              "saturation_s": ("saturation_s", "saturation time (s)"),
              "chattering_v_per_s": ("chattering_v_per_s", "valve chattering (V/s)")}


def summarise(rows: list[dict], controllers: list[str], joints: list[str]) -> dict:
    """Per group (:data:`GROUPS`) and controller: the cases, the stable fraction, the unstable
    cases, and median, p95 and worst of every metric of the run rows over the stable runs."""
    out = {}
    for group, pattern in GROUPS.items():
        out[group] = {}
        for kind in controllers:
            mine = [r for r in rows if r["controller"] == kind and fnmatch.fnmatchcase(r["case"], pattern)]
            ok = [r for r in mine if r["stable"]]
            stats = {}
            columns = {name: col for name, (col, _) in SUMMARISED.items()}
            columns.update({f"{n}_max_deg": f"{n}.max_abs_error_deg" for n in joints})
            for name, col in columns.items():
                v = np.array([r[col] for r in ok if r[col] is not None], dtype=float)
                stats[name] = ({"median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
                                "worst": float(v.max())} if len(v) else None)
            out[group][kind] = {"cases": len(mine), "stable": len(ok),
                                "stable_fraction": len(ok) / len(mine) if mine else None,
                                "unstable": [f"{r['case']}: {r['stopped']}" for r in mine if not r["stable"]],
                                "metrics": stats}
    return out


def run(desc: Description, controllers: list[str], out: Path, cases: list[str] | None = None,
        quick: bool = False, workers: int | None = None, seed: int | None = None, progress: bool = True,
        scheduler: str | None = None) -> dict:
    """Runs the battery's ``cases`` (see :func:`select`) for ``controllers`` in ``workers``
    processes or on the Dask cluster at ``scheduler`` (:mod:`pneumarm.sweep`); writes ``evaluate.parquet`` (one row per case and controller), ``evaluate.json``
    (the rows' summary, and the run's wall-clock and CPU seconds, this process and its workers),
    ``evaluate.md`` and ``evaluate.png`` into ``out``. An interrupted run
    (Ctrl-C, SIGTERM) writes the cases finished and raises KeyboardInterrupt. Every run draws its
    sensor noise from ``seed`` (default ``experiments.tracking.seed``, so that ``default/nominal``
    is Table 2's run)."""
    seed = desc.experiments.tracking.seed if seed is None else seed
    chosen = select(cases, quick)
    unknown = [k for k in controllers if k not in models.CONTROLLERS]
    if unknown:
        raise ValueError(f"unknown controller {unknown[0]!r}: expected one of {', '.join(models.CONTROLLERS)}")
    paths = list(dict.fromkeys(c.split("/")[0] for c in chosen))
    started = time.perf_counter()
    refs = {p: reference(desc, p) for p in paths}   # once, in this process: a bad path fails before forking
    rows: list[dict] = []
    interrupted = sweep.run(_case, (desc, refs), [(c, controllers, seed) for c in chosen], rows.extend,
                            workers=workers, scheduler=scheduler, label="scorecard", unit="case", progress=progress)
    workers = max(1, min(workers or os.cpu_count() or 1, len(chosen)))
    summary = None
    if rows:
        cpu = sum(getattr(resource.getrusage(who), f) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
                  for f in ("ru_utime", "ru_stime"))
        timing = {"wall_s": time.perf_counter() - started, "cpu_s": cpu, "workers": workers,
                  "cpu_count": os.cpu_count()}
        summary = _write(desc, rows, controllers, chosen, seed, out, interrupted, timing)
    if interrupted:
        raise KeyboardInterrupt(f"scorecard: {len(rows) // len(controllers)} of {len(chosen)} cases finished "
                                f"and written")
    return summary


def _write(desc: Description, rows: list[dict], controllers: list[str], chosen: list[str], seed: int,
           out: Path, interrupted: bool, timing: dict) -> dict:
    order = {c: i for i, c in enumerate(chosen)}
    rows.sort(key=lambda r: (order[r["case"]], controllers.index(r["controller"])))
    columns = {k: [np.nan if r[k] is None else r[k] for r in rows] for k in rows[0]}
    write_table(out / "evaluate.parquet", columns)
    nominal = {r["controller"]: r for r in rows if r["case"] == "default/nominal"}
    summary = {"experiment": "scorecard (issue 10): controllers over a battery of paths x plants, MuJoCo plant",
               "cases": chosen, "cases_finished": len(rows) // len(controllers), "interrupted": interrupted,
               "controllers": controllers, "joints": list(desc.names), "seed": seed,
               "paths": [p for p in PATHS if any(c.startswith(p + "/") for c in chosen)],
               "plants": [q for q in PLANTS if any(c.endswith("/" + q) for c in chosen)],
               "in_sample": "default/nominal (the shipped gains were tuned on it)",
               "summary": summarise(rows, controllers, list(desc.names)),
               "default_nominal": {k: {**{m: r[col] for m, (col, _) in SUMMARISED.items()},
                                       **{f"{n}_max_deg": r[f"{n}.max_abs_error_deg"] for n in desc.names},
                                       "stable": r["stable"]} for k, r in nominal.items()},
               "timing": timing,
               "units": {"errors": "mm, deg", "saturation": "s", "chattering": "V/s", "timing": "s"}}
    write_json(out / "evaluate.json", summary)
    write_text(out / "evaluate.md", markdown(summary))
    figure(rows, controllers, out / "evaluate.png")
    return summary


def markdown(summary: dict) -> str:
    """Per group: stable runs and median / p95 / worst of every summarised metric per controller."""
    kinds = summary["controllers"]
    text = [f"Cases: {summary['cases_finished']} of {len(summary['cases'])}"
            + (" (interrupted)" if summary["interrupted"] else "")
            + f"; in-sample: {summary['in_sample']}. Cells: median / p95 / worst over the stable runs.", ""]
    for group, by_kind in summary["summary"].items():
        if not any(v["cases"] for v in by_kind.values()):
            continue
        text += [f"### {group} ({GROUPS[group]})", "", "| metric | " + " | ".join(kinds) + " |",
                 "|---|" + "---|" * len(kinds),
                 "| stable runs | " + " | ".join(f"{by_kind[k]['stable']}/{by_kind[k]['cases']}" for k in kinds) + " |"]
        for key, (_, label) in SUMMARISED.items():
            cells = []
            for k in kinds:
                s = by_kind[k]["metrics"].get(key)
                cells.append("–" if s is None else f"{s['median']:.3g} / {s['p95']:.3g} / {s['worst']:.3g}")
            text.append(f"| {label} | " + " | ".join(cells) + " |")
        bad = [f"- {k}: unstable on {u}" for k in kinds for u in by_kind[k]["unstable"]]
        text += [""] + (bad + [""] if bad and group == "all" else [])
    return "\n".join(text) + "\n"


def figure(rows: list[dict], controllers: list[str], path: Path) -> Path:
    """End-effector (frame 6) max error per case, one panel per path: a dot per plant and
    controller, a cross at the top where the run was unstable."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pneumarm.plots import STYLE
    paths = list(dict.fromkeys(r["path"] for r in rows))
    fig, axes = plt.subplots(1, len(paths), figsize=(2.3 * len(paths) + 1, 3.8), sharey=True, squeeze=False)
    values = [r["end_effector.max_error_mm"] for r in rows if r["stable"] and r["end_effector.max_error_mm"]]
    top = max(values) * 2 if values else 1.0
    for ax, p in zip(axes[0], paths):
        for j, k in enumerate(controllers):
            mine = [r for r in rows if r["path"] == p and r["controller"] == k]
            ok = [r["end_effector.max_error_mm"] for r in mine if r["stable"] and r["end_effector.max_error_mm"]]
            bad = [r for r in mine if not r["stable"]]
            color = STYLE.get(k, ("tab:gray", k))[0]
            ax.scatter(np.full(len(ok), j) + np.linspace(-0.25, 0.25, len(ok)), ok, s=10, color=color)
            if bad:
                ax.scatter(np.full(len(bad), j), np.full(len(bad), top), marker="x", color=color)
        ax.set_xticks(range(len(controllers)), controllers, rotation=45)
        ax.set_title(p, fontsize=9)
        if values:
            ax.set_yscale("log")
    axes[0][0].set_ylabel("end effector max error (mm); x: unstable")
    fig.tight_layout()
    return save_figure(fig, path)
