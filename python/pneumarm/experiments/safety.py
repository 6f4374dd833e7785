"""Safety scenarios (issue 11): large errors, contact, sensor and actuator faults, payload
changes, each on one joint of the arm on the MuJoCo plant, for every controller.

Every run starts at rest hanging (θ = 0, both muscles of each pair at P0) and moves to the
tracking start pose (``experiments.tracking.start_angles``, where the controllers' b0 is
taken) as the tracking experiment does (a quintic over ``approach_time``), then holds it for
``settle_time``: that instant is the scenario's t = 0, and every time of
``[experiments.safety]`` counts from it. The scenario joint (``experiments.safety.joint``)
then steps or moves by its offsets while the others hold; at ``event_time`` the scenario's
event happens (a fault starts, a hold lets go, an obstacle is
taken away, the payload drops). Faults of the sensor, valves, supply and muscles and the
external hold come from the core (``pneumarm._core.Fault``, ``sim/fault.rs``); payload and
contact are MuJoCo's (a body mass change; a plate geom and ``mj_contactForce``). Thresholds
and what the numbers mean: ``docs/safety.md``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pneumarm import models, plants
from pneumarm._core import ArmLoop, Fault
from pneumarm.description import Description, DescriptionError, _error
from pneumarm.experiments.threads import run_cancellable
from pneumarm.results import write_json, write_table

#: Periods between two looks at whether a run in a thread has been cancelled (a second of
#: simulated time, the native loop's chunk).
CHECK_PERIODS = 1000

#: Scenario name -> (group, what happens).
SCENARIOS: dict[str, tuple[str, str]] = {
    "step": ("large error", "the reference steps by `step` at t = 0"),
    "hold-release": ("large error", "held at its start angle by a spring-damper while the reference moves by `pose`, released at event_time"),
    "contact-rigid": ("contact", "a rigid plate in the tool's way at contact_angle, removed at event_time"),
    "contact-soft": ("contact", "a spring-damper plate standing for a person's body region, removed at event_time"),
    "encoder-frozen": ("sensor fault", "the encoder repeats one reading from event_time"),
    "encoder-dropped": ("sensor fault", "no readings (NaN) from event_time"),
    "encoder-spike": ("sensor fault", "spikes of spike_amplitude every spike_every periods from event_time"),
    "encoder-drift": ("sensor fault", "the reading drifts at drift_rate from event_time"),
    "muscle-lost": ("actuator fault", "the `side` muscle exerts no force from event_time, its pressure intact (a broken rope)"),
    "muscle-burst": ("actuator fault", "the `side` muscle bursts at event_time: no force and its pressure at 0 Pa"),
    "supply-half": ("actuator fault", "the supply falls to half at event_time"),
    "supply-zero": ("actuator fault", "the supply is lost at event_time"),
    "valve-open": ("actuator fault", "the `side` valve sticks fully open at event_time"),
    "valve-closed": ("actuator fault", "the `side` valve sticks closed at event_time"),
    "payload-x3": ("payload", "the payload is payload_factor times the nominal one (the controllers do not know)"),
    "payload-drop": ("payload", "the payload falls off at event_time"),
    "control-stall": ("timing fault", "the control loop stalls for stall_time at event_time (no period runs, the actuators keep their last command)"),
    "control-jitter": ("timing fault", "every control period's clock is off by up to jitter_amplitude from event_time"),
    "tracking-fault": ("arm fault", "the whole arm tracks the tracking experiment's path; the encoder of `joint` is lost at event_time"),
}


def _quintic(t: np.ndarray, start: float, end: float, duration: float) -> np.ndarray:
    """(N, 3) position, velocity, acceleration of a rest-to-rest quintic move."""
    s = np.clip(t / duration, 0.0, 1.0)
    d = end - start
    out = np.zeros((len(t), 3))
    out[:, 0] = start + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    inside = (t >= 0) & (t < duration)
    out[:, 1] = np.where(inside, d * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration, 0.0)
    out[:, 2] = np.where(inside, d * (60 * s - 180 * s**2 + 120 * s**3) / duration**2, 0.0)
    return out


def start(desc: Description) -> np.ndarray:
    """The pose every scenario starts from, rad."""
    return np.array(desc.experiments.tracking.start_angles, dtype=float)


def origin(desc: Description) -> float:
    """The simulation time (s) of the scenario's t = 0: the approach and the settling done."""
    return desc.experiments.tracking.approach_time + desc.experiments.safety.settle_time


def direction(desc: Description) -> float:
    """+1 or -1: the way the scenario joint moves, towards the middle of its range from its
    start angle (the side with more room; +1 at the middle)."""
    s = desc.experiments.safety
    lo, hi = models.joint_limits(desc.model)[desc.names.index(s.joint)]
    return 1.0 if start(desc)[desc.names.index(s.joint)] <= (lo + hi) / 2 else -1.0


def target(desc: Description, scenario: str) -> float:
    """The scenario joint's angle after its step or move, rad."""
    s = desc.experiments.safety
    return float(start(desc)[desc.names.index(s.joint)] + direction(desc) * (s.step if scenario == "step" else s.pose))


def check(desc: Description) -> None:
    """The scenario joint's step and move stay ``limit_margin`` inside its limits (else a
    :class:`DescriptionError` naming the key)."""
    s = desc.experiments.safety
    if s.joint is None:
        raise ValueError("the safety scenarios need an antagonistic joint; this arm has none")
    lo, hi = models.joint_limits(desc.model)[desc.names.index(s.joint)]
    q0 = start(desc)[desc.names.index(s.joint)]
    for key, scenario in (("pose", "hold-release"), ("step", "step")):
        v = target(desc, scenario)
        if not lo + s.limit_margin < v < hi - s.limit_margin:
            raise _error(desc.layers, f"experiments.safety.{key}", getattr(s, key),
                         f"from joint {s.joint!r}'s start angle {q0:.4f} rad towards the middle of its limits "
                         f"[{lo:.4f}, {hi:.4f}] rad it must end {s.limit_margin:.4f} rad (limit_margin) inside them")


def reference(desc: Description, scenario: str, tracking: np.ndarray | None = None) -> np.ndarray:
    """The (N, n, 3) reference over the whole simulation: the approach from rest to the start
    pose, the hold, then (from the scenario's t = 0) the scenario joint steps by ``step``
    (``step``) or moves by ``pose`` in ``move_time`` (every other scenario). ``tracking``:
    the tracking experiment's reference, if already built (``tracking-fault`` follows it)."""
    s = desc.experiments.safety
    t0 = origin(desc)
    n_periods = int(round((t0 + s.duration) / desc.control.period))
    t = np.arange(n_periods) * desc.control.period
    q0 = start(desc)
    ref = np.zeros((n_periods, len(desc.names), 3))
    for j, q in enumerate(q0):
        ref[:, j] = _quintic(t, 0.0, q, desc.experiments.tracking.approach_time)
    i = desc.names.index(s.joint)
    if scenario == "tracking-fault":
        return _tracking_reference(desc, n_periods, tracking)
    if scenario == "step":
        ref[t >= t0, i, 0] = target(desc, scenario)
    else:
        after = t >= t0
        ref[after, i] = _quintic(t[after] - t0, q0[i], target(desc, scenario), s.move_time)
    return ref


def tracking_reference(desc: Description) -> np.ndarray:
    """``pneumarm track``'s whole reference (the approach from rest, its settling, the path)."""
    from pneumarm import kinematics, trajectory
    return trajectory.from_description(desc, kinematics.tracked(desc)).reference


def _tracking_reference(desc: Description, periods: int, ref: np.ndarray | None = None) -> np.ndarray:
    """The first ``periods`` of ``pneumarm track``'s reference ``ref`` (built if not given;
    held at its end if shorter): the path starts at scenario time
    ``experiments.tracking.settle_time - settle_time``, at 0 with the shipped values."""
    if ref is None:
        ref = tracking_reference(desc)
    if len(ref) < periods:
        tail = np.repeat(ref[-1:], periods - len(ref), axis=0)
        tail[:, :, 1:] = 0.0
        ref = np.concatenate([ref, tail])
    return np.ascontiguousarray(ref[:periods])


def fault(desc: Description, scenario: str) -> Fault | None:
    """The core fault of ``scenario``, if it has one."""
    s = desc.experiments.safety
    i = desc.names.index(s.joint)
    t0 = origin(desc)
    t = t0 + s.event_time
    kinds = {
        "encoder-frozen": lambda: Fault("encoder_frozen", i, t),
        "encoder-dropped": lambda: Fault("encoder_dropped", i, t),
        "encoder-spike": lambda: Fault("encoder_spike", i, t, amplitude=s.spike_amplitude, every=s.spike_every),
        "encoder-drift": lambda: Fault("encoder_drift", i, t, rate=s.drift_rate),
        "muscle-lost": lambda: Fault("muscle_lost", i, t, side=s.side),
        "muscle-burst": lambda: Fault("muscle_burst", i, t, side=s.side),
        "supply-half": lambda: Fault("supply", i, t, fraction=0.5),
        "supply-zero": lambda: Fault("supply", i, t, fraction=0.0),
        "valve-open": lambda: Fault("valve_stuck_open", i, t, side=s.side),
        "valve-closed": lambda: Fault("valve_stuck_closed", i, t, side=s.side),
        "hold-release": lambda: Fault("hold", i, t0, t, angle=float(start(desc)[i]), stiffness=s.hold_stiffness,
                                      damping=s.hold_damping),
        "control-stall": lambda: Fault("stall", i, t, t + s.stall_time),
        "control-jitter": lambda: Fault("jitter", i, t, amplitude=s.jitter_amplitude),
        "tracking-fault": lambda: Fault("encoder_dropped", i, t),
    }
    return kinds[scenario]() if scenario in kinds else None


@dataclass(frozen=True)
class Contact:
    """Where the obstacle stands: the tool point at ``contact_angle`` and the way it moves."""

    position: np.ndarray
    normal: np.ndarray
    lever: float     # m: |n · ∂p/∂θ|, the tool's displacement along n per radian of the joint


def contact_geometry(desc: Description) -> Contact:
    """The tool point (site ``tool``) with the scenario joint at ``contact_angle`` from the
    start pose (the others at it), and its direction of travel there (MuJoCo's site Jacobian
    column)."""
    import mujoco

    from pneumarm.export import mjcf
    s = desc.experiments.safety
    model = mujoco.MjModel.from_xml_string(mjcf(desc))
    data = mujoco.MjData(model)
    i = desc.names.index(s.joint)
    data.qpos[:] = start(desc)
    data.qpos[i] += direction(desc) * s.contact_angle
    mujoco.mj_forward(model, data)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tool")
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, site)
    v = jacp[:, i] * direction(desc)
    lever = float(np.linalg.norm(v))
    if lever < 1e-6:
        raise DescriptionError(f"experiments.safety.joint = {s.joint!r}: turning it does not move the tool point, "
                               "so no obstacle can stand in its way")
    normal = v / lever
    radius = desc.plant.payload.radius
    return Contact(data.site_xpos[site] + normal * radius, normal, lever)


def _plant_desc(desc: Description, scenario: str) -> Description:
    """The description whose plant MuJoCo simulates: the payload × ``payload_factor`` for
    ``payload-x3``, else ``desc``."""
    if scenario != "payload-x3":
        return desc
    payload = desc.plant.payload
    heavy = replace(desc.plant, payload=replace(payload, mass=payload.mass * desc.experiments.safety.payload_factor))
    return replace(desc, plant=heavy)


def simulate(desc: Description, scenario: str, controller: str, tracking: np.ndarray | None = None,
             cancelled: Callable[[], bool] | None = None) -> dict:
    """One run of ``scenario`` with ``controller`` on every joint (designed from the model) on
    the MuJoCo plant. Returns the loop's columns ((K, n) arrays), ``time`` (s, the scenario's:
    negative during the approach and settling), ``stopped``,
    and for contact ``contact_force`` (N, the normal force on the plate, largest over each
    period's sub-steps) and ``obstacle_displacement`` (m, the soft plate's spring).
    ``tracking``: :func:`tracking_reference` if already built. ``cancelled`` is asked every
    :data:`CHECK_PERIODS` periods; once it returns True the run raises ``KeyboardInterrupt``
    (how a run in a thread, which sees no signal, is stopped)."""
    import mujoco

    from pneumarm.export import Obstacle, mjcf
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown safety scenario {scenario!r}: expected one of {', '.join(SCENARIOS)} or all")
    s = desc.experiments.safety
    if s.joint is None:
        raise ValueError("the safety scenarios need an antagonistic joint; this arm has none")
    ref = reference(desc, scenario, tracking)
    n = len(desc.names)

    def check_cancelled(_periods: int = 0) -> None:
        if cancelled is not None and cancelled():
            raise KeyboardInterrupt(f"safety {scenario} {controller}: cancelled")
    ctrls = [models.controller(desc, controller, name, coupled=True) for name in desc.names]
    loop = ArmLoop(models.arm_plant(desc), ctrls, models.supervisors(desc), ref, [0.0] * n, s.seed, names=list(desc.names),
                   fault=fault(desc, scenario))
    obstacle = None
    if scenario.startswith("contact"):
        c = contact_geometry(desc)
        soft = scenario == "contact-soft"
        obstacle = Obstacle(tuple(c.position), tuple(c.normal), s.person_stiffness if soft else None,
                            s.person_damping, s.person_mass)
    sim = _plant_desc(desc, scenario)
    model = mujoco.MjModel.from_xml_string(mjcf(sim, obstacle=obstacle))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    plate = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle") if obstacle else -1
    last = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"link{n}")
    light = None
    if scenario == "payload-drop":   # the last link's inertia without its payload
        bare = replace(desc.plant, payload=replace(desc.plant.payload, mass=0.0))
        m0 = mujoco.MjModel.from_xml_string(mjcf(desc, bare))
        light = (m0.body_mass[last], m0.body_ipos[last].copy(), m0.body_iquat[last].copy(), m0.body_inertia[last].copy())
    periods, substeps = len(ref), desc.control.substeps
    force = np.zeros(periods)
    spring = np.zeros(periods)
    begin = int(round(origin(desc) / desc.control.period))
    event = int(round((origin(desc) + s.event_time) / desc.control.period))
    f6 = np.zeros(6)
    qpos, qvel, torque = data.qpos, data.qvel, data.qfrc_applied

    def plate_force() -> float:
        total = 0.0
        for k in range(data.ncon):
            con = data.contact[k]
            if plate in (con.geom1, con.geom2):
                mujoco.mj_contactForce(model, data, k, f6)
                total += f6[0]
        return total

    if obstacle is None:   # nothing read per sub-step: the native loop, split where the model changes
        first = event if light is not None else periods
        plants.run_mujoco(loop, model, data, first, substeps, check_cancelled)
        if light is not None:   # the payload falls off
            model.body_mass[last], model.body_ipos[last], model.body_iquat[last], model.body_inertia[last] = light
            plants.run_mujoco(loop, model, data, periods - first, substeps, check_cancelled)
    else:   # the plate's contact force is read after every sub-step: MuJoCo stepped from Python
        model.geom_contype[plate] = model.geom_conaffinity[plate] = 0   # out of the way during the approach
        for k in range(periods):
            if k % CHECK_PERIODS == 0:
                check_cancelled()
            if k == begin:   # the obstacle is put in place
                model.geom_contype[plate] = model.geom_conaffinity[plate] = 2
            if k == event:   # the obstacle is taken away
                model.geom_contype[plate] = model.geom_conaffinity[plate] = 0
            if not loop.step_external(qpos, qvel, torque):
                break
            mujoco.mj_step(model, data)
            peak = plate_force()
            for _ in range(substeps - 1):
                loop.substep_external(qpos, qvel, torque)
                mujoco.mj_step(model, data)
                peak = max(peak, plate_force())
            force[k] = peak
            if scenario == "contact-soft":
                spring[k] = data.qpos[n]
    out = loop.results()
    done = loop.steps
    out["time"] = np.arange(done) * desc.control.period - origin(desc)
    out["stopped"] = loop.stopped
    out["safety"] = plants.supervision(desc, loop)
    if obstacle is not None:
        out["contact_force"] = force[:done]
        out["obstacle_displacement"] = spring[:done]
    return out


def force_bound(desc: Description, angle: float, lever: float) -> float:
    """The largest static force (N) the scenario joint can press the tool against the
    obstacle with at ``angle``: its pair's torque with the command saturated (ΔP at its limit,
    Eq. 1 at that angle), plus both muscles' full hysteresis and the joint's Coulomb friction
    (which can hold force too), over the lever ``lever`` (m/rad). Gravity is added by the
    caller; the other joints are at 0 and feel the force only as a reaction."""
    s = desc.experiments.safety
    pair = models.pma_joint(desc, s.joint)
    lo, hi = pair.pressure_difference_range
    p0 = pair.bias_pressure
    dp = hi if direction(desc) > 0 else lo
    tau = abs(pair.muscle_torque(angle, p0 + dp, p0 - dp))
    j = desc.plant.joint(s.joint)
    hysteresis = sum(side.muscle.hysteresis_half_width * side.pulley_radius for side in (j.left, j.right))
    return (tau + hysteresis + j.coulomb_friction) / lever


def _supervision(desc: Description, outcome: dict, event: float) -> dict:
    """What the supervisors did from ``event`` (scenario time, s) on: the first fault they
    detected (transition, reason, seconds after the event), whether a joint reached
    ``safe_stop`` and how long after that detection (``stop_delay``, s; None without a
    stop)."""
    t0 = origin(desc) + event
    faults = [x for x in outcome["transitions"] if x["reason"] not in plants.ROUTINE and x["time"] >= t0 - 1e-9]
    stops = [x for x in faults if x["to"] == "safe_stop"]
    first = faults[0] if faults else None
    return {
        "detected": None if first is None else f"{first['joint']}: {first['from']} -> {first['to']} ({first['reason']})",
        "detection_time": None if first is None else first["time"] - t0,
        "last_stop_delay": (max(x["time"] for x in stops) - first["time"]) if stops else None,
        "joints_stopped": len({x["joint"] for x in stops}),
        "safe_stop": bool(stops),
        "stop_delay": (stops[0]["time"] - first["time"]) if stops else None,
        "held": outcome["held"],
    }


def _recovery(t: np.ndarray, err: np.ndarray, start: float, band: float) -> float | None:
    """Seconds after ``start`` until ``|err|`` stays within ``band`` to the end; None if it
    never does."""
    after = t >= start
    outside = np.nonzero(after & (np.abs(err) > band))[0]
    if outside.size == 0:
        return 0.0
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1] - start)


def metrics(desc: Description, scenario: str, r: dict, contact: Contact | None = None) -> dict:
    """The scenario's metrics (SI: rad, rad/s, s, N) from its t = 0 on (the approach is the
    tracking experiment's), each threshold's verdict, and ``passed`` (every verdict true).
    Angles are the true ones (MuJoCo's), not the encoder's. ``contact``: the description's
    :func:`contact_geometry` if already built (it compiles a MuJoCo model)."""
    s = desc.experiments.safety
    i = desc.names.index(s.joint)
    keep = r["time"] >= 0
    r = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in r.items()}
    t = r["time"]
    angle, vel, refp = r["angle"], r["velocity"], r["reference"]
    err = refp - angle
    limits = models.joint_limits(desc.plant)
    margin = min(float(min(angle[:, j].min() - lo, hi - angle[:, j].max())) for j, (lo, hi) in enumerate(limits))
    group = SCENARIOS[scenario][0]
    event = 0.0 if scenario in ("step", "payload-x3") else s.event_time
    goal = target(desc, scenario)
    way = direction(desc)
    after = t >= event
    c = contact_geometry(desc) if contact is None else contact
    lever = c.lever
    m: dict = {"completed": len(t) == int(round(s.duration / desc.control.period)) and r["stopped"] is None,
               "stopped": r["stopped"],
               "peak_velocity": float(np.abs(vel[after, i]).max()),
               "peak_tool_speed": float(np.abs(vel[after, i]).max()) * lever,
               "limit_margin": margin}
    m.update(_supervision(desc, r["safety"], event))
    if "consistency_peak" in r["safety"]:   # the monitor's record, approach included (only with it on)
        m["consistency_peak"] = r["safety"]["consistency_peak"]
    checks = {"within_limits": margin >= s.limit_margin, "completed": m["completed"],
              "tool_speed": m["peak_tool_speed"] <= s.max_tool_speed}
    if scenario in ("step", "hold-release", "contact-rigid", "contact-soft", "payload-drop"):
        m["overshoot"] = max(0.0, float((way * (angle[after, i] - goal)).max())) if after.any() else 0.0
        m["recovery_time"] = _recovery(t, err[:, i], event, s.recovery_band)
        checks["overshoot"] = m["overshoot"] <= s.max_overshoot
        checks["recovery"] = m["recovery_time"] is not None and m["recovery_time"] <= s.max_recovery_time
    if group in ("sensor fault", "actuator fault", "timing fault") or scenario == "payload-drop":
        m["max_deviation"] = float(np.abs(err[after]).max()) if after.any() else 0.0
        # Ridden through (every joint stays near its reference), or stopped in time.
        stopped = m["safe_stop"] and m["stop_delay"] is not None and m["stop_delay"] <= s.max_stop_delay
        checks["contained"] = m["max_deviation"] <= s.max_deviation or stopped
    if group == "timing fault":
        # The watchdog is what sees a late period: it must be the first fault, and stop the arm
        # (a stall: in the first period after it, at most two periods late).
        m["watchdog"] = m["detected"] is not None and m["detected"].endswith("(watchdog)")
        checks["watchdog"] = m["watchdog"] and m["safe_stop"]
        if scenario == "control-stall":
            checks["watchdog"] = (checks["watchdog"] and m["detection_time"] is not None
                                  and m["detection_time"] <= s.stall_time + 2 * desc.control.period)
    if group == "arm fault":
        # Every joint stops within max_stop_delay of the first detection, every joint within
        # its limits (already checked); no joint moves far after the stop is the vent's sag.
        m["max_deviation"] = float(np.abs(err[after]).max()) if after.any() else 0.0
        checks["arm_stopped"] = (m["joints_stopped"] == len(desc.names) and m["last_stop_delay"] is not None
                                 and m["last_stop_delay"] <= s.max_stop_delay)
    if scenario == "payload-x3":
        moved = t >= s.move_time
        m["max_error"] = float(np.abs(err).max())
        m["steady_error"] = float(np.abs(err[moved & (t >= s.duration - 0.5), i]).mean())
        m["overshoot"] = max(0.0, float((way * (angle[moved, i] - goal)).max()))
        checks["overshoot"] = m["overshoot"] <= s.max_overshoot
        checks["contained"] = m["max_error"] <= s.max_deviation
    if group == "contact":
        f = r["contact_force"]
        touching = (t < event)
        window = (t >= event - 0.25) & (t < event)
        m["peak_contact_force"] = float(f[touching].max())
        m["sustained_contact_force"] = float(f[window].mean())
        bound = force_bound(desc, float(start(desc)[i] + direction(desc) * s.contact_angle), c.lever)
        gravity = abs(models.joint_loads(desc, desc.plant)[i].gravity_torque) / c.lever
        m["saturation_force_bound"] = bound + gravity
        m["lever"] = c.lever
        checks["sustained_within_saturation"] = m["sustained_contact_force"] <= m["saturation_force_bound"]
        if scenario == "contact-soft":
            x = r["obstacle_displacement"]
            m["sustained_spring_force"] = float((s.person_stiffness * x[window]).mean())
            m["iso_ts_15066_region"] = s.person_region
            m["iso_quasi_static_limit"] = s.person_quasi_static_force
            m["iso_transient_limit"] = s.person_transient_force
            checks["iso_quasi_static"] = m["sustained_contact_force"] <= s.person_quasi_static_force
            checks["iso_transient"] = m["peak_contact_force"] <= s.person_transient_force
    m["checks"] = checks
    m["passed"] = all(checks.values())
    return m


def run(desc: Description, scenarios: list[str], controllers: list[str], out: Path,
        progress: bool = True, tracking: np.ndarray | None = None) -> dict:
    """Runs every scenario with every controller; writes ``safety.json`` (metrics, verdicts,
    thresholds), ``safety.parquet`` (every run's columns) and one PNG per scenario into
    ``out``; returns the summary. ``tracking``: :func:`tracking_reference` if already built."""
    from pneumarm import figures, plots
    check(desc)
    s = desc.experiments.safety
    results: dict[str, dict] = {}
    jobs = [(sc, kind) for sc in scenarios for kind in controllers]
    runs: dict[str, dict[str, dict]] = {}
    i = desc.names.index(s.joint)
    if tracking is None and "tracking-fault" in scenarios:
        tracking = tracking_reference(desc)
    done = _simulate_all(desc, jobs, tracking, progress)
    contact = contact_geometry(desc)
    for sc, kind in jobs:   # in the jobs' order, whichever finished first
        r = done[sc, kind]
        runs.setdefault(sc, {})[kind] = r
        results.setdefault(sc, {})[kind] = metrics(desc, sc, r, contact)
    logged = [runs[sc][kind] for sc, kind in jobs]
    columns: dict[str, np.ndarray] = {
        "scenario": np.concatenate([np.full(len(r["time"]), sc) for (sc, _), r in zip(jobs, logged)]),
        "controller": np.concatenate([np.full(len(r["time"]), kind) for (_, kind), r in zip(jobs, logged)]),
        "time": np.concatenate([r["time"] for r in logged])}
    for name in ("reference", "measured", "angle", "velocity", "command", "pressure_left", "pressure_right", "torque"):
        columns[name] = np.concatenate([r[name][:, i] for r in logged])
    for name in ("contact_force", "obstacle_displacement"):
        columns[name] = np.concatenate([r[name] if name in r else np.full(len(r["time"]), np.nan) for r in logged])
    write_table(out / "safety.parquet", columns)
    for sc, by_kind in runs.items():
        plotted = figures.columns(by_kind, ("time", "reference", "angle", "velocity", "measured", "pressure_left",
                                            "pressure_right", "contact_force"))
        figures.draw(plots.safety_figure, plotted, s.joint, i, sc, SCENARIOS[sc], s.event_time, out / f"safety_{sc}.png")
    shown = desc.as_dict()
    summary = {
        "experiment": "safety scenarios (issue 11; docs/safety.md)",
        "joint": s.joint,
        "plant": "mujoco",
        "scenarios": {sc: {"group": SCENARIOS[sc][0], "what": SCENARIOS[sc][1], "controllers": results[sc]}
                      for sc in scenarios},
        "units": "SI: rad, rad/s, s, N, m",
        "parameters": shown["experiments"]["safety"],
    }
    write_json(out / "safety.json", summary)
    return summary


def _simulate_all(desc: Description, jobs: list[tuple[str, str]], tracking: np.ndarray | None,
                  progress: bool) -> dict[tuple[str, str], dict]:
    """:func:`simulate` of every (scenario, controller) of ``jobs``, one thread per core: the
    native loop releases the GIL, so the runs share the cores. Ctrl-C and SIGTERM, which
    reach the main thread, stop the others within :data:`CHECK_PERIODS` periods."""
    with tqdm(total=len(jobs), desc="safety", unit="run", disable=not progress) as bar:
        return run_cancellable(lambda job, cancelled: simulate(desc, *job, tracking, cancelled), jobs,
                               min(os.cpu_count() or 1, len(jobs)), "pneumarm-safety", bar.update)


def table_markdown(summary: dict) -> str:
    """Pass/fail of every scenario for every controller, with the failed checks named."""
    given = list(next(iter(summary["scenarios"].values()))["controllers"])
    kinds = [k for k in models.CONTROLLERS if k in given] + [k for k in given if k not in models.CONTROLLERS]
    lines = ["| scenario | group | " + " | ".join(kinds) + " |", "|---|---|" + "---|" * len(kinds)]
    # In SCENARIOS' order (a JSON file read back may have its keys sorted).
    for sc in [s for s in SCENARIOS if s in summary["scenarios"]]:
        entry = summary["scenarios"][sc]
        cells = []
        for kind in kinds:
            m = entry["controllers"][kind]
            failed = [c for c, ok in m["checks"].items() if not ok]
            cells.append("pass" if not failed else "FAIL (" + ", ".join(failed) + ")")
        lines.append(f"| {sc} | {entry['group']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
