"""The identification loop a lab goes through: excite, measure, fit, write the model.

:func:`excite` produces the logs (on the simulated plant; on a rig the lab records the same
columns): a joint's designed excitation, with the commanded and measured pressure of each of
its valves from the same run, or a static sweep of a muscle on a virtual test bench.
:func:`identify_all` fits every log given, muscles first (the joints' fits need the muscle
model), and writes ``model.toml``: a description layer whose model is the fitted one, each
value with its source and 95 % interval as comments, to be given after the arm's own
description (``--config ARM --config model.toml``).
"""

from __future__ import annotations

import csv
import re
import tempfile
from pathlib import Path

import numpy as np

from pneumarm import description, models
from pneumarm.description import Description
from pneumarm.identify import joint as joint_id
from pneumarm.identify import muscle as muscle_id
from pneumarm.identify import valve as valve_id
from pneumarm.results import write_json, write_text

#: The virtual muscle bench: pressures (Pa), contractions (fraction of the stroke) and the
#: force sensor's noise (N) of a static sweep.
BENCH_PRESSURES = np.linspace(1e5, 6e5, 6)
BENCH_STROKE = np.linspace(0.0, 1.0, 26)
BENCH_NOISE = 3.0


def excite_joint(desc: Description, joint_name: str, out: Path, duration: float = 60.0, seed: int = 0) -> dict:
    """Runs the joint's designed excitation on the plant; writes ``joint_<name>.csv`` and,
    for a pair, ``valve_<name>_left.csv`` / ``_right.csv``; returns their paths."""
    run = joint_id.simulate_log(desc, joint_name, joint_id.excitation(desc, joint_name, duration, seed=seed), seed)
    paths = {"joint": joint_id.write_csv({k: v for k, v in run.items() if k != "true_angle_rad"},
                                         out / f"joint_{joint_name}.csv")}
    if desc.plant.joint(joint_name).is_motor:
        return paths
    for side in ("left", "right"):   # row k: period k's command and the pressure at its start
        log = {"time_s": run["time_s"], "command_pa": run[f"command_{side}_pa"], "pressure_pa": run[f"pressure_{side}_pa"]}
        paths[f"valve_{side}"] = valve_id.write_valve_csv(out / f"valve_{joint_name}_{side}.csv", log)
    return paths


#: Through the runtime a joint error past ``[runtime] abort_error`` stops the run, so a motor's
#: excitation there is scaled until the model's armature voltage for it stays within this
#: fraction of the voltage limit: the rest is the margin for the plant the model does not know
#: (at the default amplitude the base needs more than its 24 V and falls 30 degrees behind).
RUNTIME_VOLTAGE_MARGIN = 0.5


def runtime_excitation(desc: Description, joint_name: str, duration: float = 60.0, seed: int = 0) -> np.ndarray:
    """The joint's designed excitation (:func:`pneumarm.identify.joint.excitation`) as the
    runtime runs it: a pair's as it is; a motor's with its amplitude lowered, where needed, so
    that the model's voltage ``(J θ'' + (b + N² k_t² / R) θ' + τ_c + G) R / (N k_t)`` (the
    inertia with the reflected rotor's, the friction and gravity at their largest) peaks at
    :data:`RUNTIME_VOLTAGE_MARGIN` of the voltage limit."""
    excitation = joint_id.excitation(desc, joint_name, duration, seed=seed)
    j = desc.model.joint(joint_name)
    if not j.is_motor:
        return excitation
    load = models.joint_loads(desc, desc.model)[desc.model.names.index(joint_name)]
    gain = j.gear_ratio * j.torque_constant / j.resistance   # N m per V at stall
    inertia = load.inertia + j.gear_ratio ** 2 * j.rotor_inertia
    damping = j.viscous_friction + j.gear_ratio * j.torque_constant * gain
    moving = np.abs(inertia * excitation[:, 2] + damping * excitation[:, 1]).max() / gain   # V, linear in the amplitude
    budget = RUNTIME_VOLTAGE_MARGIN * j.voltage_limit - (j.coulomb_friction + load.gravity_torque) / gain
    if budget <= 0:
        raise ValueError(f"joint {joint_name!r}: friction and gravity alone need more than "
                         f"{RUNTIME_VOLTAGE_MARGIN:.0%} of its {j.voltage_limit:g} V: it cannot be excited safely")
    if moving <= budget:
        return excitation
    amplitude = np.abs(excitation[:, 0] - excitation[0, 0]).max()   # it starts at rest at the centre
    return joint_id.excitation(desc, joint_name, duration, amplitude=amplitude * budget / moving, seed=seed)


def excite_runtime(desc: Description, joint_name: str, out: Path, io: str = "sim", duration: float = 60.0,
                   seed: int = 0) -> Path:
    """Runs the joint's designed excitation (:func:`runtime_excitation`) through the real-time
    runtime (``pneumarm-rt`` on ``io``: ``sim``, the simulated arm in-process, or
    ``udp://HOST:PORT``, an I/O server or a rig), every other joint holding its operating
    angle; the runtime writes ``log.mcap`` (with ``spec.json`` and ``timing.json``) into
    ``out``, with each motor's armature current where the arm has a ``[current_sensor]``
    (the in-process arm's sensor). Returns the log's path; an excitation the runtime stopped
    is refused."""
    from pneumarm import results, runtime
    if not (io == "sim" or io.startswith("udp://")):
        raise ValueError(f"--io {io}: unknown I/O; expected sim or udp://HOST:PORT")
    excitation = runtime_excitation(desc, joint_name, duration, seed=seed)
    hold = models.operating_angles(desc, desc.model)
    reference = np.zeros((len(excitation), len(desc.names), 3))
    reference[:, :, 0] = hold
    reference[:, desc.names.index(joint_name)] = excitation
    spec = runtime.write_spec(out / "spec.json", runtime.spec(desc, joint_id.EXCITATION_CONTROLLER, reference,
                                                              seed=seed))
    code = runtime.call(["run", "--spec", str(spec), "--io", io, "--out", str(out), "--priority", "0"])
    log = out / "log.mcap"
    for name in ("log.mcap", "timing.json"):
        if (out / name).is_file():
            results.record(out / name)
    if code != 0 or not log.is_file():
        raise ValueError(f"the excitation of joint {joint_name!r} through the runtime failed (pneumarm-rt exit "
                         f"code {code})")
    stops = [e["text"] for e in runtime.read_log(log)["events"] if e["text"].startswith("safe stop")]
    if stops:
        raise ValueError(f"the excitation of joint {joint_name!r} was stopped by the runtime: {stops[0]}; "
                         "lower its amplitude or check [safety]")
    return log


def excite_muscle(desc: Description, muscle_name: str, out: Path, seed: int = 0) -> Path:
    """A static sweep of the plant's muscle type on a virtual bench (pressures 1-6 bar over
    its stroke, force sensor noise :data:`BENCH_NOISE`); writes ``muscle_<name>.csv``."""
    muscle = next((s.muscle for j in desc.plant.joints if not j.is_motor for s in (j.left, j.right)
                   if s.muscle.name == muscle_name), None)
    if muscle is None:
        raise ValueError(f"no joint of the plant uses a muscle type {muscle_name!r}")
    rust = models.muscle(muscle)
    rng = np.random.default_rng(seed)
    path = out / f"muscle_{muscle_name}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["contraction", "pressure_pa", "force_n"])
        for p in BENCH_PRESSURES[BENCH_PRESSURES <= muscle.max_pressure]:
            for e in BENCH_STROKE * muscle.max_contraction:
                w.writerow([repr(float(e)), repr(float(p)), repr(rust.force(float(e), float(p)) + rng.normal(0, BENCH_NOISE))])
    return path


def _pairs(items: list[str], what: str) -> dict[str, Path]:
    """``NAME=FILE`` arguments."""
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--{what} {item!r}: must look like NAME=FILE")
        out[name] = Path(path)
    return out


def identify_all(configs: list, muscles: list[str], valves: list[str], joints: list[str], out: Path) -> dict:
    """Fits every ``NAME=FILE`` log against the description of ``configs`` (its model names
    the muscle types, valve types and joints) and writes ``model.toml`` and ``identify.json``
    into ``out``; returns the summary."""
    muscle_logs, valve_logs, joint_logs = _pairs(muscles, "muscle"), _pairs(valves, "valve"), _pairs(joints, "joint")
    if not (muscle_logs or valve_logs or joint_logs):
        raise ValueError("identify all needs at least one --muscle, --valve or --joint NAME=FILE")
    desc = description.load(configs)
    types = {s.muscle.name: s.muscle for j in desc.model.joints if not j.is_motor for s in (j.left, j.right)}
    valve_types = {s.valve.name for j in desc.model.joints if not j.is_motor for s in (j.left, j.right)}
    parts, summary = [], {"muscles": {}, "valves": {}, "joints": {}}
    for name, path in muscle_logs.items():
        if name not in types:
            raise ValueError(f"--muscle {name}=...: the description's joints use muscle types {', '.join(types)}")
        r = muscle_id.run(path, out / "muscles" / name, name, types[name].nominal_length, types[name].max_pressure)
        parts.append((out / "muscles" / name / "muscle.toml").read_text())
        summary["muscles"][name] = r
    for name, path in valve_logs.items():
        if name not in valve_types:
            raise ValueError(f"--valve {name}=...: the description's joints use valve types {', '.join(valve_types)}")
        default = name == description.DEFAULT_VALVE   # the [valve] table itself, not a named type
        r = valve_id.run(path, out / "valves" / name, "valve" if default else name)
        text = (out / "valves" / name / "valve.toml").read_text()
        parts.append(text.replace("[valves.valve]", "[valve]") if default else text)
        summary["valves"][name] = r
    if joint_logs:   # the joints' fits use the muscles just identified
        with tempfile.TemporaryDirectory() as tmp:
            layer = Path(tmp) / "muscles.toml"
            layer.write_text("\n".join(parts))
            fitted = description.load([*configs, layer]) if parts else desc
            for name, path in joint_logs.items():
                summary["joints"][name] = joint_id.run(path, fitted, name, out / "joints" / name)
        parts = _with_hysteresis(parts, summary, desc)
        parts.append(_joint_tables(summary["joints"]))
    text = "# Identified by `pneumarm identify all`: the model layer of the description, to be given\n" \
           "# after the arm's own (--config ARM --config model.toml). Sources and 95 % intervals as comments.\n\n"
    write_text(out / "model.toml", text + "\n".join(parts))
    description.load([*configs, out / "model.toml"])   # what is written loads, and checks
    write_json(out / "identify.json", summary)
    return summary


def _with_hysteresis(parts: list[str], summary: dict, desc: Description) -> list[str]:
    """The muscle tables with each type's hysteresis half-width from the joints' fits that
    identified one (their mean, when they agree within 10 %): put into the bench's table when
    the bench had no up/down sweeps, a table of its own when the type had no bench log."""
    found: dict[str, list[tuple[str, float, float]]] = {}
    for joint, r in summary["joints"].items():
        h = r.get("hysteresis") or {}
        for muscle_type, value in r["description"].get("muscles", {}).items():
            found.setdefault(muscle_type, []).append((joint, value["hysteresis_half_width"], h.get("ci95_n", 0.0)))
    out = list(parts)
    for muscle_type, fits in found.items():
        values = [v for _, v, _ in fits]
        if max(values) - min(values) > 0.1 * max(max(values), joint_id.HYSTERESIS_RESOLUTION):
            continue   # the joints disagree: the reports say so, nothing is written
        value = float(np.mean(values))
        note = (f"N at max_pressure, from joint(s) {', '.join(j for j, _, _ in fits)} "
                f"(95 % ± {max(c for _, _, c in fits):.3g})")
        bench = summary["muscles"].get(muscle_type)
        line = f"hysteresis_half_width = {value!r}".ljust(30) + f"  # {note}"
        if bench is None:
            out.append(f"[muscles.{muscle_type}]\n{line}\n")
        elif bench.get("hysteresis_half_width_95_half_width_n") is None:
            i = next(k for k, p in enumerate(out) if f"[muscles.{muscle_type}]" in p)
            out[i] = re.sub(r"^hysteresis_half_width = .*$", lambda _: line, out[i], count=1, flags=re.M)
    return out


def _joint_tables(fits: dict[str, dict]) -> str:
    lines = []
    payloads = []
    for name, r in fits.items():
        ident, table = r["identified"], r["description"]["joints"][name]
        viscous = "N m s/rad" + ((", the total less the current log's back-EMF damping" if r.get("electrical") else
                                  ", the total less the datasheet's back-EMF damping") if r.get("actuator") == "motor" else "")
        lines += [f"[joints.{name}]                  # from {Path(r['log']).name}, rms torque residual "
                  f"{r['rms_residual_nm']:.3g} N m",
                  f"coulomb_friction = {table['coulomb_friction']!r}   # N m, 95 % ± {ident['coulomb_friction']['ci95']:.3g}",
                  f"viscous_friction = {table['viscous_friction']!r}   # {viscous}, 95 % ± {ident['viscous_friction']['ci95']:.3g}"]
        if r.get("electrical"):
            e = r["electrical"]
            lines += [f"torque_constant = {table['torque_constant']!r}   # N m/A, from the current log (the gear ratio "
                      f"{e['gear_ratio']:g} the datasheet's), 95 % ± {e['torque_constant_nm_per_a']['ci95']:.3g}",
                      f"resistance = {table['resistance']!r}   # ohm, from the current log, 95 % ± "
                      f"{e['resistance_ohm']['ci95']:.3g}"]
        lines.append("")
        if "payload" in r["description"]:
            payloads.append(r["description"]["payload"]["mass"])
    if payloads and max(payloads) - min(payloads) <= 0.1 * max(payloads):
        lines += ["[payload]                        # the mass that reproduces the fitted inertia and gravity",
                  f"mass = {float(np.mean(payloads))!r}   # kg, from {len(payloads)} joint(s)", ""]
    return "\n".join(lines)
