"""The real-time runtime from Python: the resolved spec the Rust binary ``pneumarm-rt`` runs,
the binary itself, and its MCAP log read back (docs/runtime.md).

The spec is JSON holding exactly the arguments of the core's constructors, resolved from the
description here (layering, checks and MuJoCo's joint loads stay in Python; the binary
validates every value again with the core's constructors). ``controllers`` come from
:func:`pneumarm.models.controller_args`, the plant and model joints from the same fields
:mod:`pneumarm.models` builds the Rust objects from.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np

from pneumarm import kinematics, models, trajectory
from pneumarm.description import Description, _error

#: Spec format the binary reads (``pneumarm_rt::spec::SPEC_VERSION``).
SPEC_VERSION = 1
#: The MCAP topics of a runtime log.
CYCLE_TOPIC, EVENT_TOPIC = "/pneumarm/cycle", "/pneumarm/event"
#: Per-joint columns of a cycle message, as the simulation's.
JOINT_COLUMNS = ("reference", "reference_velocity", "reference_acceleration", "measured", "pressure_left",
                 "pressure_right", "current", "command", "pressure_command_left", "pressure_command_right", "voltage_left", "voltage_right", "proxy", "disturbance",
                 "velocity_estimate", "sliding", "coupling")


def binary() -> Path:
    """``pneumarm-rt``: ``$PNEUMARM_RT``, else the workspace's release build (``scripts/setup``
    makes it), else the debug build, else one on ``PATH``."""
    if os.environ.get("PNEUMARM_RT"):
        return Path(os.environ["PNEUMARM_RT"])
    root = Path(__file__).resolve().parents[2] / "target"
    for build in ("release", "debug"):
        if (root / build / "pneumarm-rt").is_file():
            return root / build / "pneumarm-rt"
    found = shutil.which("pneumarm-rt")
    if found is None:
        raise ValueError("pneumarm-rt not found: build it with `cargo build -p pneumarm-rt --release` "
                         "(scripts/setup does) or set PNEUMARM_RT")
    return Path(found)


def _valve(v) -> dict:
    return {"full_scale_pressure": v.full_scale_pressure, "max_voltage": v.max_voltage,
            "time_constant": v.time_constant, "transport_delay": v.transport_delay}


def _load(load, joint) -> dict:
    return {"inertia": load.inertia, "gravity_torque": load.gravity_torque, "gravity_angle": load.gravity_angle,
            "coulomb_friction": joint.coulomb_friction, "viscous_friction": joint.viscous_friction}


def _side(side) -> dict:
    m = side.muscle
    return {"muscle": {**models.muscle(m).coefficients, "nominal_length": m.nominal_length,
                       "max_contraction": m.max_contraction, "max_pressure": m.max_pressure},
            "pulley_radius": side.pulley_radius, "pre_contraction": side.pre_contraction,
            "hysteresis_half_width": m.hysteresis_half_width, "hysteresis_stroke": m.hysteresis_stroke}


def plant_spec(desc: Description, arm=None) -> list[dict]:
    """Each joint of ``arm`` (default: the plant, the simulated truth) as the core's
    constructor arguments (a motor's with ``current_sensor`` when the arm has one)."""
    arm = arm or desc.plant
    loads = models.joint_loads(desc, arm)
    e = arm.encoder
    out = []
    for j, load in zip(arm.joints, loads):
        enc = {"counts_per_revolution": e.counts_per_revolution, "noise_std": e.noise_std}
        if j.is_motor:
            out.append({"kind": "motor", "load": _load(load, j), "gear_ratio": j.gear_ratio,
                        "torque_constant": j.torque_constant, "resistance": j.resistance,
                        "rotor_inertia": j.rotor_inertia, "voltage_limit": j.voltage_limit, **enc,
                        **({} if arm.current_sensor is None else {"current_sensor": dataclasses.asdict(arm.current_sensor)})})
        else:
            out.append({"kind": "pma", "left": _side(j.left), "right": _side(j.right),
                        "bias_pressure": arm.pneumatics.bias_pressure, "supply_pressure": arm.pneumatics.supply_pressure,
                        "load": _load(load, j), "valves": [_valve(j.left.valve), _valve(j.right.valve)], **enc})
    return out


def safety_spec(desc: Description) -> dict:
    """``[safety]`` as the core's ``SafetyConfig`` (the watchdog as a time), with ``contact``
    (the contact reaction's settings) only when ``contact_reaction`` is on, ``consistency`` (the
    monitor's, with each joint's model input gain) only when ``consistency_monitor`` is on."""
    s = desc.safety
    monitors = [models.consistency_monitor(desc, name) for name in desc.names] if s.consistency_monitor else []
    if monitors:
        monitor = {"consistency": {"threshold": s.consistency_threshold, "persistence": s.consistency_persistence,
                                           "time_constant": s.consistency_time_constant,
                                           "bandwidth": s.consistency_bandwidth,
                                           "input_gains": [m[0] for m in monitors],
                                           "input_lags": [m[5] for m in monitors],
                                           "input_delays": [m[6] for m in monitors],
                                           "stiffnesses": [m[7] for m in monitors],
                                           "dampings": [m[8] for m in monitors]}}
    else:
        monitor = {}
    contact = {} if not s.contact_reaction else {"contact": {
        "error_threshold": s.contact_error_threshold, "persistence": s.contact_persistence,
        "still_band": s.contact_still_band, "lead": s.contact_lead, "rejoin_rate": s.contact_rejoin_rate,
        "release_time": s.contact_release_time}}
    return {**contact, **monitor, "controlled_stop_time": s.controlled_stop_time,
            "velocity_limit": s.velocity_limit, "angle_margin": s.angle_margin,
            "pressure_slew_rate": s.pressure_slew_rate, "voltage_slew_rate": s.voltage_slew_rate,
            "watchdog_timeout": s.watchdog_factor * desc.control.period, "action": s.action,
            "vent_rate": s.vent_rate, "safe_pressure": s.safe_pressure, "soft_start_time": s.soft_start_time,
            "jump_limit": s.jump_limit, "frozen_periods": s.frozen_periods, "frozen_velocity": s.frozen_velocity,
            "hold_periods": s.hold_periods, "encoder_range": list(s.encoder_range)}


def joint_spec(desc: Description, controller: str, coupled: bool) -> list[dict]:
    """What the runtime knows of each joint (the model): encoder, the model joint (for the
    supervisor and the pressure-to-voltage map), limits and controller. The runtime does not
    carry ``[controllers.options]`` (docs/options.md), the inner pressure loop
    (``[controllers.pressure_loop]``) or the LESO anti-windup: with one on it refuses, naming it."""
    arm = desc.model
    on = [k for k in ("feedforward", "b0_schedule", "valve_preview") if getattr(desc.controllers.options, k)]
    if on:
        raise _error(desc.layers, f"controllers.options.{on[0]}", True,
                     "the real-time runtime runs the paper's controllers only: set it false for `pneumarm run`")
    if desc.controllers.pressure_loop.enabled:
        raise _error(desc.layers, "controllers.pressure_loop.enabled", True,
                     "the real-time runtime has no inner pressure loop yet: set it false for `pneumarm run`")
    if desc.controllers.observer_anti_windup:
        raise _error(desc.layers, "controllers.observer_anti_windup", True,
                     "the real-time runtime's LESO has no anti-windup: set it false for `pneumarm run`")
    return [{"counts_per_revolution": arm.encoder.counts_per_revolution, "limits": list(limits), "model": model,
             "controller": {"kind": controller, **models.controller_args(desc, controller, j.name, coupled)}}
            for j, limits, model in zip(arm.joints, models.joint_limits(arm), plant_spec(desc, arm))]


def reference(desc: Description) -> trajectory.JointReference:
    """The tracking path of the description (``experiments.tracking``) as joint references."""
    return trajectory.from_description(desc, kinematics.tracked(desc))


def spec(desc: Description, controller: str, ref: np.ndarray, seed: int | None = None,
         path_start: int = 0, coupled: bool = False) -> dict:
    """The runtime spec: ``controller`` on every joint along ``ref`` (N, n, 3) designed for
    the decoupled plant (the controllers' b0 from each joint's own inertia, as
    :func:`pneumarm.plants.simulate` does there) or, ``coupled``, for the coupled arm (b0 from
    the apparent inertia, as on ``mujoco``: a MuJoCo HIL server or the real arm);
    ``path_start``: the first period of the path after the approach (for the metrics of
    ``pneumarm log plot``)."""
    r = desc.runtime
    return {"version": SPEC_VERSION, "period": desc.control.period, "substeps": desc.control.substeps,
            "seed": desc.experiments.tracking.seed if seed is None else seed, "names": list(desc.names),
            "joints": joint_spec(desc, controller, coupled=coupled), "plant": plant_spec(desc),
            "initial_angles": [float(x) for x in ref[0, :, 0]], "path_start": int(path_start),
            "reference": np.ascontiguousarray(ref, dtype=float).ravel().tolist(),
            "runtime": {"hold_cycles": r.hold_cycles, "stop_ramp_time": r.stop_ramp_time,
                        "watchdog": r.watchdog, "abort_error": r.abort_error},
            "safety": safety_spec(desc)}


def write_spec(path: Path, data: dict) -> Path:
    """Writes the spec atomically."""
    from pneumarm.results import write_text
    return write_text(Path(path), json.dumps(data))


def serve_mujoco(desc: Description, spec_file: Path, bind: str, stats_file: Path, **options) -> dict:
    """``pneumarm hil-server --plant mujoco``: the spec's plant behind the protocol on UDP at
    ``bind``, its rigid bodies in MuJoCo (the description's chain, :func:`pneumarm.plants.mujoco_model`,
    at the spec's initial angles), everything else the decoupled server's: pneumarm-rt's
    protocol, pacing, watchdog and lossy mode (``options``: duration, exit_on_stop, seed, drop,
    delay, delay_periods, duplicate, corrupt, cut_after, lockstep), run in Rust with the GIL released
    (``pneumarm._core.serve_mujoco``). Prints ``listening on ADDRESS`` when bound; SIGINT or
    SIGTERM ends it cleanly. Writes and returns the server's statistics."""
    import mujoco

    from pneumarm import plants
    from pneumarm._core import serve_mujoco as serve
    from pneumarm.results import write_json

    initial = json.loads(Path(spec_file).read_text())["initial_angles"]
    model = plants.mujoco_model(desc)
    data = mujoco.MjData(model)
    data.qpos[:] = initial
    mujoco.mj_forward(model, data)

    def ready(address: str) -> None:
        print(f"listening on {address}", flush=True)

    try:
        stats = json.loads(serve(str(spec_file), model, data, plants.mj_step_address(), bind, ready, **options))
    except RuntimeError as exc:   # the socket (address in use, not ours): one line, as the binary's
        raise ValueError(str(exc)) from None
    write_json(Path(stats_file), stats)
    print(f"stopped after {stats['periods']} periods, {stats['watchdog_trips']} watchdog trips")
    return stats


def call(args: list[str]) -> int:
    """Runs ``pneumarm-rt args``; SIGTERM to this process reaches the runtime (which then
    stops safely) and Ctrl-C reaches it through the terminal. Returns its exit code; a
    bad-input exit (2) is raised as ``ValueError`` with the binary's one line."""
    proc = subprocess.Popen([str(binary()), *args], stderr=subprocess.PIPE, text=True)
    old = signal.getsignal(signal.SIGTERM)

    def forward(signum, frame):
        proc.send_signal(signal.SIGTERM)

    try:
        signal.signal(signal.SIGTERM, forward)
    except ValueError:   # not the main thread: nothing to forward from
        old = None
    try:
        _, err = proc.communicate()
    except KeyboardInterrupt:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate()
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    lines = [ln for ln in (err or "").splitlines() if ln.strip()]
    if proc.returncode == 2:
        raise ValueError(lines[-1].removeprefix("pneumarm-rt: ") if lines else "pneumarm-rt: bad input")
    for ln in lines:
        print(ln)
    return proc.returncode


def read_log(path: str | Path) -> dict:
    """A runtime's MCAP log as arrays: every per-joint column (K, n), ``time`` (K, s since
    the first deadline), ``log_time_ns`` (K, ``CLOCK_MONOTONIC``), ``mode``
    (K,), ``fresh`` (K,), ``wake_error_ns``, ``compute_ns``, ``events`` (list of dicts) and
    ``metadata``. Reads a log cut short by a crash (no summary, a partial last chunk) up to
    its last whole chunk."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message, Metadata
    from mcap.stream_reader import StreamReader, breakup_chunk

    channels, cycles, events, meta = {}, [], [], {}
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=True)
        try:
            for record in reader.records:
                inner = breakup_chunk(record) if isinstance(record, Chunk) else [record]
                for r in inner:
                    if isinstance(r, Channel):
                        channels[r.id] = r.topic
                    elif isinstance(r, Metadata) and r.name == "pneumarm":
                        meta = dict(r.metadata)
                    elif isinstance(r, Message):
                        topic = channels.get(r.channel_id)
                        if topic == CYCLE_TOPIC:
                            cycles.append({**json.loads(r.data), "log_time": r.log_time})
                        elif topic == EVENT_TOPIC:
                            events.append(json.loads(r.data))
        except (McapError, EOFError, ValueError, OSError):
            pass   # a crash cut the file: keep every whole record before the cut
    out: dict = {"metadata": meta, "events": events, "cycles": len(cycles)}
    for c in JOINT_COLUMNS:   # a column an older runtime did not log (current) reads NaN
        out[c] = np.array([[np.nan if v is None else v for v in m.get(c) or [None] * len(m["measured"])]
                           for m in cycles], dtype=float)
    for c in ("t", "wake_error_ns", "compute_ns"):
        out["time" if c == "t" else c] = np.array([m[c] for m in cycles], dtype=float)
    out["log_time_ns"] = np.array([m["log_time"] for m in cycles], dtype=np.int64)
    out["k"] = np.array([m["k"] for m in cycles], dtype=np.int64)
    out["mode"] = np.array([m["mode"] for m in cycles], dtype=object)
    out["supervisor"] = (np.array([m["supervisor"] for m in cycles], dtype=object).reshape(len(cycles), -1)
                         if cycles else np.empty((0, 0), dtype=object))   # not a log: no cycle to shape
    out["fresh"] = np.array([m["fresh"] for m in cycles], dtype=bool)
    return out


def as_run(log: dict, controller: str) -> dict:
    """A log in the shape of :func:`pneumarm.plants.simulate`'s result, the encoder reading
    standing for the angle (what a lab measures), so the simulation's metrics and figures apply."""
    from pneumarm.plants import safety_outcome
    stopped = [e["text"] for e in log["events"] if e["text"].startswith("safe stop:")]
    names = log["metadata"].get("names", "").split(",")
    modes = log["supervisor"]
    transitions = []
    for i in range(modes.shape[1] if modes.ndim == 2 else 0):
        change = np.flatnonzero(modes[1:, i] != modes[:-1, i]) + 1
        for k in change:
            reason = "ramp_done" if modes[k - 1, i] == "starting" else (stopped[0] if stopped else "logged")
            transitions.append({"joint": names[i] if i < len(names) else str(i + 1), "from": modes[k - 1, i],
                                "to": modes[k, i], "reason": reason, "period": int(k)})
    transitions.sort(key=lambda t: t["period"])
    return {**{c: log[c] for c in JOINT_COLUMNS}, "angle": log["measured"], "time": log["time"],
            "completed": log["cycles"], "stable": not stopped, "stopped": stopped[0] if stopped else None,
            "controller": controller, "safety": safety_outcome(transitions)}


def log_command(part: str, run: Path, out: Path, desc: Description, fmt: str = "parquet",
                joint: str | None = None) -> None:
    """``pneumarm log export|plot RUN``: into ``out`` (a folder of its own, so the run's
    folder keeps its one manifest). ``joint``: export that joint as the CSV ``pneumarm
    identify joint`` reads (time as the cycle's nominal time k T, the encoder angle and the
    measured pressures)."""
    from pneumarm import plots
    from pneumarm.experiments import tracking
    from pneumarm.results import write_json, write_table, write_text
    path = Path(run) / "log.mcap"
    if not path.is_file():
        raise ValueError(f"RUN {str(run)!r}: no log.mcap in it (a folder written by pneumarm run)")
    log = read_log(path)
    if log["cycles"] == 0:
        raise ValueError(f"{path}: no cycle in the log")
    n = log["measured"].shape[1]
    names = log["metadata"].get("names", "").split(",")
    if len(names) != n:
        names = [str(i + 1) for i in range(n)]
    if part == "export" and joint is not None:
        from pneumarm.identify import joint as joint_id
        if joint not in names:
            raise ValueError(f"--joint {joint!r}: not a joint of the log (valid: {', '.join(names)})")
        i = names.index(joint)
        if not np.isfinite(log["pressure_left"][:, i]).all():
            raise ValueError(f"--joint {joint!r}: the log has no pressure readings for it (a motor, or no sensors)")
        period = float(log["metadata"].get("period", desc.control.period))
        path = joint_id.write_csv({"time_s": log["k"] * period, "angle_rad": log["measured"][:, i],
                                   "pressure_left_pa": log["pressure_left"][:, i],
                                   "pressure_right_pa": log["pressure_right"][:, i]}, out / f"joint_{joint}.csv")
        print(f"wrote {path} (pneumarm identify joint reads it)")
        return
    if part == "export":
        columns = {"time": log["time"], "mode": log["mode"].astype(str), "fresh": log["fresh"],
                   "wake_error_ns": log["wake_error_ns"], "compute_ns": log["compute_ns"]}
        for c in JOINT_COLUMNS:
            for i, name in enumerate(names):
                columns[f"{c}_{name}"] = log[c][:, i]
        if fmt == "parquet":
            print(f"wrote {write_table(out / 'log.parquet', columns)}")
        else:
            keys = list(columns)
            rows = [",".join(keys)] + [",".join(str(columns[k][r]) for k in keys) for r in range(log["cycles"])]
            print(f"wrote {write_text(out / 'log.csv', chr(10).join(rows) + chr(10))}")
        return
    spec_file = Path(run) / "spec.json"
    start = json.loads(spec_file.read_text()).get("path_start", 0) if spec_file.is_file() else 0
    if tuple(names) != tuple(desc.names):
        raise ValueError(f"RUN {str(run)!r}: logged joints {', '.join(names)} are not the description's "
                         f"{', '.join(desc.names)} (pass the run's --config)")
    controller = log["metadata"].get("controllers", "run").split(",")[0]
    r = as_run(log, controller)
    ref = trajectory.JointReference(None, None, None, min(start, log["cycles"]))
    metrics = tracking.metrics(desc, ref, r)
    write_json(out / "table2.json", {"source": str(path), "angles": "encoder readings",
                                           "controllers": {controller: metrics}})
    write_text(out / "table2.md", tracking.table_markdown({controller: metrics}, paper=False))
    for i, name in enumerate(names):
        plots.joint_tracking_figure({controller: r}, i, ref.path_start, out / f"track_{name}.png", f"{name} joint")
    print(tracking.table_markdown({controller: metrics}, paper=False))
