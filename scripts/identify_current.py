"""The motor's torque constant and resistance from its armature current, on a hidden motor.

    python scripts/identify_current.py            # writes results/identify/current.json (a few minutes)
    python scripts/identify_current.py --runtime  # results/identify/current_runtime.json (12 s in real time)

A base motor whose torque constant, resistance and Coulomb friction and the arm's payload
are not the datasheet's (:data:`HIDDEN`), with the reference encoder and the reference
current sensor of ``defaults.toml``, is excited as ``pneumarm identify excite --joint base``
does (60 s, one log per excitation seed), and each log is identified twice: with its current
(``pneumarm identify joint``, the stall gain from the log) and without (the datasheet's). The
truth is the plant the description builds with :data:`HIDDEN` (its torque constant and
resistance, the inertia MuJoCo computes for its arm plus the reflected rotor), never a fit.
``--runtime``: the same motor's excitation run through the real-time runtime instead
(``pneumarm identify excite --joint base --io sim``, 12 s, its amplitude scaled to half the
voltage limit: ``loop.runtime_excitation``), identified from the runtime's ``log.mcap``.
docs/identification.md quotes both.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# This folder holds numbers.py, which would shadow the standard library's `numbers` (numpy needs it).
if sys.path and Path(sys.path[0]).resolve() == ROOT / "scripts":
    sys.path.pop(0)

import numpy as np  # noqa: E402

from pneumarm import description, models  # noqa: E402
from pneumarm.identify import joint as ij  # noqa: E402
from pneumarm.identify import loop  # noqa: E402
from pneumarm.identify import motor as im  # noqa: E402
from pneumarm.results import write_json  # noqa: E402

#: The hidden motor (keys under ``plant.``): 10 % more torque per ampere, 15 % more resistance.
HIDDEN = {"joints.base.torque_constant": 0.033, "joints.base.resistance": 2.3,
          "joints.base.coulomb_friction": 0.2, "payload.mass": 0.35, "current_sensor.present": True}
#: Excitation seeds (one 60 s log each).
SEEDS = (0, 1, 2)
#: What the current fixes: the motor's constants and the joint's scale (the friction is
#: reported beside them: its fit is the voltage-only one's, the current changes its scale only).
CONSTANTS = ("torque_constant", "resistance", "stall_gain", "inertia", "input_gain")


def truth(desc: description.Description) -> dict[str, float]:
    """The hidden plant's base motor: what its fit should find."""
    j = desc.plant.joint("base")
    inertia = models.joint_loads(desc, desc.plant)[desc.plant.names.index("base")].inertia \
        + j.gear_ratio**2 * j.rotor_inertia
    gain = j.gear_ratio * j.torque_constant / j.resistance
    return {"torque_constant": j.torque_constant, "resistance": j.resistance, "stall_gain": gain,
            "inertia": inertia, "input_gain": gain / inertia, "coulomb_friction": j.coulomb_friction}


def _errors(found: dict[str, float], true: dict[str, float]) -> dict[str, float]:
    return {k: 100 * (found[k] / true[k] - 1) for k in found}


def main() -> int:
    desc = description.load(None, [f"plant.{k}=" + ("true" if v is True else repr(v)) for k, v in HIDDEN.items()])
    true = truth(desc)
    sheet = im.MotorDatasheet.of(desc, "base")
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in SEEDS:
            logs = loop.excite_joint(desc, "base", Path(tmp) / f"seed_{seed}", 60.0, seed=seed)
            r = ij.run(logs["joint"], desc, "base", Path(tmp) / f"fit_{seed}")
            e, ident = r["electrical"], r["identified"]
            with_current = {"torque_constant": e["torque_constant_nm_per_a"]["value"],
                            "resistance": e["resistance_ohm"]["value"], "stall_gain": e["stall_gain_nm_per_v"]["value"],
                            **{k: ident[k]["value"] for k in ("inertia", "input_gain", "coulomb_friction")}}
            log = im.read_motor_csv(logs["joint"])
            bare = im.fit_motor(im.MotorLog(log.source, log.time, log.angle, log.voltage, log.external_torque),
                                sheet, without=("gravity",))
            without = {"stall_gain": sheet.gain, "inertia": bare.inertia, "input_gain": bare.input_gain,
                       "coulomb_friction": bare.coulomb_friction}
            runs[str(seed)] = {"with_current": with_current, "with_current_error_percent": _errors(with_current, true),
                               "without_current": without, "without_current_error_percent": _errors(without, true),
                               "electrical_condition_number": e["condition_number"],
                               "rms_voltage_residual_v": e["rms_voltage_residual_v"]}
    worst = {mode: {k: max(abs(r[f"{mode}_error_percent"][k]) for r in runs.values())
                    for k in runs[str(SEEDS[0])][f"{mode}_error_percent"]} for mode in ("with_current", "without_current")}
    constants = max(worst["with_current"][k] for k in CONSTANTS)
    sensor = desc.plant.current_sensor
    write_json(ROOT / "results" / "identify" / "current.json", {
        "experiment": "a base motor's torque constant and resistance from its armature current (hidden plant)",
        "hidden_plant": HIDDEN, "truth": true, "seeds": list(SEEDS), "logs": len(SEEDS), "duration_s": 60.0,
        "sensor": {"noise_std_a": sensor.noise_std, "resolution_a": sensor.resolution, "range_a": sensor.range},
        "datasheet": {"torque_constant": desc.model.joint("base").torque_constant,
                      "resistance": desc.model.joint("base").resistance, "stall_gain": sheet.gain},
        "runs": runs, "worst_error_percent": worst,
        "constants_worst_error_percent_with_current": constants,
        "in_sample": "no: every fit is on a simulated log of the hidden plant, the truth is the plant's description"})
    print(f"worst error of {', '.join(CONSTANTS)} with the current {constants:.2f} %: "
          + ", ".join(f"{k} {v:.2f}" for k, v in worst["with_current"].items()))
    print("without: " + ", ".join(f"{k} {v:.2f}" for k, v in worst["without_current"].items()))
    return 0


#: The runtime excitation's length, s (in real time).
RUNTIME_DURATION = 12.0


def runtime_main() -> int:
    """The hidden motor identified from the runtime's MCAP log (``--runtime``)."""
    desc = description.load(None, [f"plant.{k}=" + ("true" if v is True else repr(v)) for k, v in HIDDEN.items()])
    true = truth(desc)
    with tempfile.TemporaryDirectory() as tmp:
        log = loop.excite_runtime(desc, "base", Path(tmp) / "run", "sim", RUNTIME_DURATION, seed=0)
        r = ij.run(log, desc, "base", Path(tmp) / "fit")
    e, ident = r["electrical"], r["identified"]
    found = {"torque_constant": e["torque_constant_nm_per_a"]["value"], "resistance": e["resistance_ohm"]["value"],
             "stall_gain": e["stall_gain_nm_per_v"]["value"],
             **{k: ident[k]["value"] for k in ("inertia", "input_gain", "coulomb_friction")}}
    errors = _errors(found, true)
    full, scaled = (np.abs(x[:, 0] - x[0, 0]).max() for x in (ij.excitation(desc, "base", RUNTIME_DURATION),
                                                             loop.runtime_excitation(desc, "base", RUNTIME_DURATION)))
    write_json(ROOT / "results" / "identify" / "current_runtime.json", {
        "experiment": "the hidden base motor's torque constant and resistance from the runtime's log (pneumarm-rt, "
                      "in-process simulated arm, current sensor on the plant)",
        "hidden_plant": HIDDEN, "truth": true, "duration_s": RUNTIME_DURATION, "samples": r["samples"],
        "amplitude_deg": float(np.degrees(scaled)), "default_amplitude_deg": float(np.degrees(full)),
        "identified": found, "error_percent": errors,
        "constants_worst_error_percent": max(abs(errors[k]) for k in CONSTANTS),
        "electrical_condition_number": e["condition_number"], "rms_voltage_residual_v": e["rms_voltage_residual_v"],
        "in_sample": "no: the fit is on a runtime log of the hidden plant, the truth is the plant's description"})
    print(", ".join(f"{k} {v:+.3f} %" for k, v in errors.items()))
    return 0


if __name__ == "__main__":
    sys.exit(runtime_main() if sys.argv[1:] == ["--runtime"] else main())
