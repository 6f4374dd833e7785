"""Set-point compliance test (paper Eq. 38, Fig. 11) on one antagonistic joint.

The reference jumps to ``high`` at t = 0 and back to ``low`` at ``switch_time``; while each
load window is open an external torque of ``load_torque`` pushes the joint (sign
alternating between windows). Every controller runs on the same plant with the same noise.

A run is ``completed`` only when it ran every period, never left the joint's limits and never
stopped on its hard stop (the end of the muscles' stroke, where the plant clamps the joint);
``stopped`` says which. Settling times are measured on a second run of the same steps
without the load windows (otherwise the next push would cut them short), to the end of each
step's hold: None when the joint is still outside the band there. ``reproduce`` runs the test
at ``high`` (the paper's 15°) and at :func:`large_high` (60°, within the joint's limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pneumarm import figures, models, plants, plots
from pneumarm.description import Description
from pneumarm.results import write_json, write_table


@dataclass(frozen=True)
class Scenario:
    """Reference (N, 3) and external torque (N,) sampled at the control period."""

    time: np.ndarray
    reference: np.ndarray
    external_torque: np.ndarray
    events: list[tuple[float, float]]


def scenario(desc: Description) -> Scenario:
    """The Eq. 38 reference and the load windows of ``experiments.setpoint`` (checked when
    the description was loaded)."""
    s = desc.experiments.setpoint
    period = desc.control.period
    n = int(round(s.duration / period))
    t = np.arange(n) * period
    reference = np.zeros((n, 3))
    reference[:, 0] = np.where(t < s.switch_time, s.high, s.low)
    load = np.zeros(n)
    windows = list(s.load_windows)
    for i, (start, end) in enumerate(windows):
        load[(t >= start) & (t < end)] = s.load_torque * (-1) ** i
    return Scenario(t, reference, load, windows)


def _segments(desc: Description, sc: Scenario) -> list[tuple[float, float]]:
    """Intervals between successive events (steps, load on, load off)."""
    s = desc.experiments.setpoint
    marks = sorted({0.0, s.switch_time, s.duration, *[x for w in sc.events for x in w]})
    return list(zip(marks[:-1], marks[1:]))


def _overshoot(angle: np.ndarray, start: float, target: float) -> float:
    """Largest excursion past ``target`` in the direction of travel, % of the step."""
    direction = math.copysign(1.0, target - start)
    return max(0.0, float((direction * (angle - target)).max())) / abs(target - start) * 100


def large_high(desc: Description) -> float:
    """``experiments.setpoint.large_high`` (rad), at most 90 % of the way from 0 to the
    joint's limit in its direction, so that an arm with a shorter range gets its own large step."""
    s = desc.experiments.setpoint
    lo, hi = dict(zip(desc.names, models.joint_limits(desc.model)))[s.joint]
    return min(max(s.large_high, 0.9 * min(lo, 0.0)), 0.9 * max(hi, 0.0))


#: A joint within this of the end of its stroke (rad) is on its hard stop.
HARD_STOP_MARGIN = 1e-6


def settling_time(t: np.ndarray, err: np.ndarray, band: float, start: float) -> float | None:
    """Time from ``start`` after which ``|err|`` stays within ``band`` to the end of ``t``;
    None if the last sample is outside it."""
    outside = np.nonzero(np.abs(err) > band)[0]
    if outside.size == 0:
        return 0.0
    if outside[-1] == len(err) - 1:
        return None
    return float(t[outside[-1] + 1] - start)


def limit_flags(desc: Description, angle: np.ndarray, time: np.ndarray) -> dict:
    """Whether the joint left its limits (the description's) or reached its hard stop (the
    end of the plant's muscle stroke), and the first time it did (None if never)."""
    s = desc.experiments.setpoint
    lo, hi = dict(zip(desc.names, models.joint_limits(desc.plant)))[s.joint]
    stop_lo, stop_hi = models.pma_joint(desc, s.joint).angle_limits
    outside = (angle < lo - HARD_STOP_MARGIN) | (angle > hi + HARD_STOP_MARGIN)
    stop = (angle <= stop_lo + HARD_STOP_MARGIN) | (angle >= stop_hi - HARD_STOP_MARGIN)

    def first(m: np.ndarray) -> float | None:
        return float(time[np.argmax(m)]) if m.any() else None

    return {"left_limits": bool(outside.any()), "left_limits_at_s": first(outside),
            "hard_stop": bool(stop.any()), "hard_stop_at_s": first(stop)}


def metrics(desc: Description, sc: Scenario, run: dict[str, np.ndarray],
            unloaded: dict[str, np.ndarray] | None = None) -> dict:
    """Overshoot (% of step), settling time (2 % band, measured on ``unloaded``, the run of
    the same steps without loads; default ``run`` itself, for a run without loads),
    steady-state error, peak velocity and RMS error, in degrees and seconds; the limit and
    hard-stop flags (:func:`limit_flags`), ``safety`` (the supervisor's first fault, if it held
    or stopped the joint) and ``completed``. Steady state is the last 0.5 s of each quiet segment
    (after a step or a release, before the next event)."""
    s = desc.experiments.setpoint
    t, angle = run["time"], np.degrees(run["angle"])
    err = np.degrees(run["reference"] - run["angle"])
    high, low = math.degrees(s.high), math.degrees(s.low)
    step = abs(high - low)
    first_load = min([w[0] for w in sc.events] + [s.switch_time])
    second_load = min([w[0] for w in sc.events if w[0] >= s.switch_time] + [s.duration])
    up = t < first_load
    down = (t >= s.switch_time) & (t < second_load)
    overshoot_up = _overshoot(angle[up], float(angle[0]), high)
    overshoot_down = _overshoot(angle[down], high, low)

    quiet = []
    loaded = {w[0] for w in sc.events}
    for a, b in _segments(desc, sc):
        if a not in loaded and b - a > 1.0:
            quiet.append(np.abs(err[(t >= b - 0.5) & (t < b)]).mean())
    release = []
    for a, b in sc.events:
        push = np.sign(err[(t >= a) & (t < b)].mean())
        after = (t >= b) & (t < b + 2.0)
        release.append(max(0.0, float((-push * err[after]).max())))
    out = {
        "overshoot_percent": max(overshoot_up, overshoot_down),
        "overshoot_step_up_percent": overshoot_up,
        "overshoot_step_down_percent": overshoot_down,
        "settling_time_s": _settling_both(desc, run if unloaded is None else unloaded, step),
        "steady_state_error_deg": float(max(quiet)),
        "peak_velocity_deg_s": float(np.degrees(np.abs(run["velocity"])).max()),
        "rms_error_deg": float(np.sqrt(np.mean(err**2))),
        "max_load_deflection_deg": float(max(np.abs(err[(t >= a) & (t < b)]).max() for a, b in sc.events)) if sc.events else 0.0,
        "release_overshoot_deg": float(max(release)) if release else 0.0,
        "safety": run["safety"]["first_fault"],
    }
    flags = limit_flags(desc, run["angle"], t)
    ran = bool(run["completed"] == len(sc.time))
    why = [w for w, bad in ((f"left the joint's limits at {flags['left_limits_at_s']} s", flags["left_limits"]),
                            (f"on its hard stop at {flags['hard_stop_at_s']} s", flags["hard_stop"]),
                            (f"unstable after {len(t)} of {len(sc.time)} periods", not ran),
                            (_supervised(run["safety"]["first_fault"]), run["safety"]["first_fault"] is not None))
           if bad]
    out.update(flags, ran_to_end=ran, completed=not why, stopped="; ".join(why) or None)
    return out


def _supervised(fault: dict | None) -> str:
    """A supervisor's first fault in words."""
    return "" if fault is None else f"the supervisor went to {fault['to']} ({fault['reason']}) at {fault['time']:g} s"


def _settling_both(desc: Description, run: dict[str, np.ndarray], step: float) -> float | None:
    """The longer of the settling times after the step up and the step down, each to the end
    of its hold (None if either never settles)."""
    s = desc.experiments.setpoint
    t = run["time"]
    err = np.degrees(run["reference"] - run["angle"])
    times = [settling_time(t[m], err[m], 0.02 * step, start) if m.any() else None
             for m, start in (((t < s.switch_time), 0.0), ((t >= s.switch_time), s.switch_time))]
    return None if None in times else max(times)


def run(desc: Description, controllers: list[str], out: Path, progress: bool = True) -> dict:
    """Runs the set-point test for ``controllers``; writes ``setpoint.parquet``,
    ``setpoint_metrics.json`` and ``fig11_setpoint.png`` into ``out``; returns the metrics."""
    s = desc.experiments.setpoint
    joint = s.joint
    if joint is None:
        raise ValueError("the set-point test needs an antagonistic joint; this arm has none")
    sc = scenario(desc)
    runs, results = {}, {}
    for kind in tqdm(controllers, desc="set-point", unit="controller", disable=not progress):
        r = plants.simulate_joint(desc, joint, kind, sc.reference, sc.external_torque, seed=s.seed)
        unloaded = plants.simulate_joint(desc, joint, kind, sc.reference, np.zeros_like(sc.external_torque),
                                         seed=s.seed)
        runs[kind] = r
        results[kind] = metrics(desc, sc, r, unloaded)
    shown = desc.as_dict()
    columns: dict[str, list] = {"controller": []}
    for kind, r in runs.items():
        n = len(r["time"])
        columns["controller"].extend([kind] * n)
        for name, values in r.items():
            if isinstance(values, np.ndarray):
                columns.setdefault(name, []).extend(values.tolist())
    write_table(out / "setpoint.parquet", columns)
    summary = {
        "experiment": "setpoint (Eq. 38, Fig. 11)",
        "joint": joint,
        "step_deg": math.degrees(s.high - s.low),
        "controllers": results,
        "units": {"angles": "deg", "time": "s", "velocity": "deg/s"},
        "parameters": {"controllers": shown["controllers"], "control": shown["control"],
                       "setpoint": shown["experiments"]["setpoint"]},
    }
    write_json(out / "setpoint_metrics.json", summary)
    figures.draw(plots.setpoint_figure, figures.columns(runs, (
        "time", "reference", "angle", "velocity", "voltage_left", "voltage_right", "external_torque")),
        out / "fig11_setpoint.png", title=f"Set-point compliance test, {joint} joint")
    return summary
