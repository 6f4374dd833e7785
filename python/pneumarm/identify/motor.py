"""Identify a geared DC motor joint's load, friction and input gain from a log of its
encoder and armature voltage.

The motor joint's dynamics (``actuation/motor.rs``, armature inductance neglected) are linear
in its unknowns:

``J θ'' + G cos φ sin θ + G sin φ cos θ + τ_c sgn θ' + (b + N² k_t² / R) θ' = (N k_t / R) V + τ_ext``

with ``J`` the link's inertia plus the reflected rotor's ``N² J_m``. From voltage and angle
alone the equation fixes everything only up to one common scale (doubling J, G, τ_c, b and
the stall gain ``K = N k_t / R`` moves the joint the same way), so ``K`` is taken from the
description's model (the datasheet's gear ratio, torque constant and resistance) and the
rest is fitted in newton metres. The input gain ``b0 = K / J`` the controllers' LESO uses
(rad/s² per V) does not depend on that choice: it is identified however far the datasheet's
``K`` is off. The viscous term fitted is the total one; the mechanical viscous friction is
what is left after the datasheet's back-EMF damping ``N² k_t² / R``.

With the armature current logged (``current_a``, each period's mean current: a
``[current_sensor]``) the scale is fixed: over a period of constant voltage the mean of
``V = R i + N k_e θ'`` is ``V_k = R i_k + N k_e (θ_{k+1} - θ_k) / T`` (inductance neglected),
linear in ``R`` and ``N k_e`` (``k_e = k_t`` in SI units), which :func:`fit_electrical` fits;
the stall gain ``N k_t / R`` and the back-EMF damping ``(N k_t)² / R`` are then the log's,
not the datasheet's, and J, G and the frictions come out in absolute units. The gear ratio
stays the datasheet's (the torque constant written is ``N k_t`` over it; only the product
acts on the joint).

The same filters as the pair's fit (:mod:`pneumarm.identify.joint`): θ'' by Savitzky-Golay,
every other term by the matching kernel, samples near standstill left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pneumarm import models, plots
from pneumarm.description import Description
from pneumarm.identify import joint as ij
from pneumarm.identify._csv import read_columns
from pneumarm.results import write_json

#: Required CSV columns (SI) of a motor joint's log; ``external_torque_nm`` is optional.
COLUMNS = ("time_s", "angle_rad", "voltage_v")

#: A log whose voltage never exceeds this (V) in magnitude did not drive the motor.
MIN_VOLTAGE = 0.05

#: The optional armature current column (A, each period's mean current).
CURRENT = "current_a"

#: A logged current whose range is below this (A) did not see the motor driven: a sensor
#: not connected, or a log at rest.
MIN_CURRENT_RANGE = 0.05


@dataclass(frozen=True, eq=False)
class MotorLog:
    """One motor joint's log at a uniform rate, SI: time, encoder angle, the armature voltage
    applied (after saturation) and the external torque (zero when not logged)."""

    source: str
    time: np.ndarray
    angle: np.ndarray
    voltage: np.ndarray
    external_torque: np.ndarray
    current: np.ndarray | None = None   # A, each period's mean armature current; None: not logged

    @property
    def period(self) -> float:
        return float((self.time[-1] - self.time[0]) / (len(self.time) - 1))


def check_log(where: str, time: np.ndarray, angle: np.ndarray, min_angle_range: float) -> None:
    """A log's time at a uniform rate (within :data:`joint.TIME_STEP_TOLERANCE`) over at
    least 1 s, and its angle spanning ``min_angle_range`` rad: else one line naming ``where``."""
    n = len(time)
    if n < 2:
        raise ValueError(f"{where}: {n} sample(s): a joint log needs at least 1 s of samples")
    step = np.diff(time)
    bad = np.nonzero(step <= 0)[0]
    if bad.size:
        raise ValueError(f"{where}: sample {bad[0] + 2}: time {time[bad[0] + 1]!r} s is not after "
                         f"{time[bad[0]]!r} s: time must increase")
    period = float(np.median(step))
    bad = np.nonzero(np.abs(step - period) > ij.TIME_STEP_TOLERANCE * period)[0]
    if bad.size:
        raise ValueError(f"{where}: sample {bad[0] + 2}: time step {step[bad[0]]:.6g} s differs from the log's "
                         f"{period:.6g} s by more than {ij.TIME_STEP_TOLERANCE:.0%}: resample to a uniform rate")
    if time[-1] - time[0] < 1.0 - period:
        raise ValueError(f"{where}: {n} samples span {time[-1] - time[0]:.3g} s: a joint log needs at least 1 s")
    span = float(np.ptp(angle))
    if span < min_angle_range:
        raise ValueError(f"{where}: angle_rad spans {span:.3g} rad, below {min_angle_range:.3g} rad (a few "
                         f"encoder counts): the joint was not excited, nothing is identifiable")


def read_motor_csv(path: str | Path, min_angle_range: float = ij.MIN_ANGLE_RANGE,
                   current: bool = False) -> MotorLog:
    """The motor joint's log in CSV file ``path`` (header :data:`COLUMNS`, optionally
    :data:`CURRENT` and ``external_torque_nm``; ``current``: the current column required),
    checked as :func:`check_log` and :func:`motor_log` say."""
    required = (*COLUMNS, CURRENT) if current else COLUMNS
    cols, _ = read_columns(path, (*COLUMNS, CURRENT, "external_torque_nm"), required=tuple((c,) for c in required),
                           form=f"a motor joint's log needs {', '.join(COLUMNS)} (and optionally external_torque_nm)"
                                + (f"; the description's motors have a current sensor, so also {CURRENT}"
                                   if current else f" and {CURRENT}"))
    return motor_log(str(path), cols, min_angle_range)


def motor_log(where: str, cols: dict[str, np.ndarray], min_angle_range: float = ij.MIN_ANGLE_RANGE) -> MotorLog:
    """A :class:`MotorLog` of columns named as :data:`COLUMNS` (and :data:`CURRENT`, when
    there), checked: uniform time, the angle moving, the voltage not flat zero and a logged
    current spanning :data:`MIN_CURRENT_RANGE`."""
    check_log(where, cols["time_s"], cols["angle_rad"], min_angle_range)
    peak = float(np.abs(cols["voltage_v"]).max())
    if peak < MIN_VOLTAGE:
        raise ValueError(f"{where}: voltage_v never exceeds {peak:.3g} V: the motor was not driven, "
                         f"nothing is identifiable")
    current = cols.get(CURRENT)
    if current is not None and np.ptp(current) < MIN_CURRENT_RANGE:
        raise ValueError(f"{where}: {CURRENT} spans {np.ptp(current):.3g} A, below {MIN_CURRENT_RANGE:g} A while the "
                         f"voltage reaches {peak:.3g} V: the current sensor saw no excitation (not connected?), "
                         f"the torque constant and resistance are not identifiable")
    n = len(cols["time_s"])
    return MotorLog(where, cols["time_s"], cols["angle_rad"], cols["voltage_v"],
                    cols.get("external_torque_nm", np.zeros(n)), current)


@dataclass(frozen=True)
class MotorDatasheet:
    """What the fit takes from the description's model: the stall gain ``K = N k_t / R``
    (N m per V), the back-EMF damping ``N² k_t² / R`` (N m s/rad) and the reflected rotor
    inertia ``N² J_m`` (kg m²)."""

    gain: float
    back_emf_damping: float
    reflected_inertia: float

    @classmethod
    def of(cls, desc: Description, joint_name: str) -> MotorDatasheet:
        j = desc.model.joint(joint_name)
        if not j.is_motor:
            raise ValueError(f"joint {joint_name!r} is a muscle pair, not a motor")
        n, kt, r = j.gear_ratio, j.torque_constant, j.resistance
        return cls(n * kt / r, n * n * kt * kt / r, n * n * j.rotor_inertia)

    def with_electrical(self, fit: ElectricalFit) -> MotorDatasheet:
        """The stall gain and back-EMF damping of the identified ``fit``, the rotor's inertia
        still the datasheet's."""
        return MotorDatasheet(fit.back_emf_constant / fit.resistance, fit.back_emf_constant**2 / fit.resistance,
                              self.reflected_inertia)


@dataclass(frozen=True)
class ElectricalFit:
    """The armature circuit identified from a current log: ``resistance`` R (Ω) and the
    joint-side back-EMF constant ``back_emf_constant`` N k_e = N k_t (V s/rad = N m/A), with
    95 % half-widths (``confidence``, also of the stall gain ``stall_gain`` N k_t / R), the rms
    voltage residual (V) and the regressor's condition number."""

    resistance: float
    back_emf_constant: float
    confidence: dict[str, float]
    rms_residual: float
    condition_number: float
    samples_used: int

    @property
    def stall_gain(self) -> float:
        """``N k_t / R``, N m per V."""
        return self.back_emf_constant / self.resistance


def fit_electrical(log: MotorLog, window: float = ij.WINDOW, order: int = ij.ORDER) -> ElectricalFit:
    """Fits ``V_k = R i_k + N k_e (θ_{k+1} - θ_k) / T`` (the module doc) by least squares, the
    voltage, the current and the angle's increments smoothed by the same kernel as the
    mechanical fit (the encoder's quantisation in the increments averaged out), over every
    sample but the filter's edges. Refuses a log without current, a condition number above
    :data:`joint.MAX_CONDITION` (current and speed not told apart) and an R or N k_e whose
    95 % interval is wider than itself, or negative."""
    where = log.source
    if log.current is None:
        raise ValueError(f"{where}: no {CURRENT} column: the armature current is needed to fit k_t and R")
    _, smooth = ij._filters(log.period, window, order)
    n, edge = len(log.time), len(smooth)
    if 4 * edge > n:
        raise ValueError(f"{where}: filter window {window} s is {edge} samples: at most a quarter of the log ({n})")
    speed = np.append(np.diff(log.angle), 0.0) / log.period   # the mean speed over period k
    used = np.ones(n, dtype=bool)
    used[:edge] = used[-edge - 1:] = False

    def filtered(x: np.ndarray) -> np.ndarray:
        return np.convolve(x, smooth, mode="same")

    columns = {"resistance": filtered(log.current), "back_emf_constant": filtered(speed)}
    x, half, condition, predicted = ij._solve(where, columns, filtered(log.voltage), used, 2 * edge,
                                              "the resistance and back-EMF constant")
    ij._check_values(where, x, half, ("resistance", "back_emf_constant"),
                     "the logged current or voltage has the wrong sign or units")
    r, ke = x["resistance"], x["back_emf_constant"]
    half["stall_gain"] = ke / r * math.hypot(half["resistance"] / r, half["back_emf_constant"] / ke)
    residual = np.where(used, filtered(log.voltage), 0.0) - predicted
    return ElectricalFit(r, ke, half, float(np.sqrt(np.mean(residual[used] ** 2))), condition, int(used.sum()))


@dataclass(frozen=True, eq=False)
class MotorFit:
    """The identified motor joint (SI, ``inertia`` including the reflected rotor, the
    viscous friction mechanical) with 95 % half-widths (``confidence``), the total viscous
    term the log shows, the input gain ``b0`` (rad/s² per V) and the fit's quality; the
    filtered applied and predicted torque per sample for plots (NaN where unused)."""

    inertia: float
    gravity_torque: float
    gravity_angle: float
    coulomb_friction: float
    viscous_friction: float
    total_damping: float
    input_gain: float
    confidence: dict[str, float]
    rms_residual: float
    condition_number: float
    samples_used: int
    time: np.ndarray
    torque: np.ndarray
    predicted: np.ndarray

    PARAMETERS = ("inertia", "gravity_torque", "gravity_angle", "coulomb_friction", "viscous_friction",
                  "total_damping", "input_gain")
    UNITS = {"inertia": "kg m^2", "gravity_torque": "N m", "gravity_angle": "rad", "coulomb_friction": "N m",
             "viscous_friction": "N m s/rad", "total_damping": "N m s/rad", "input_gain": "rad/s^2 per V"}

    def parameters(self) -> dict[str, dict]:
        """Each parameter's value, 95 % half-width and unit."""
        return {k: {"value": getattr(self, k), "ci95": self.confidence[k], "unit": self.UNITS[k]}
                for k in self.PARAMETERS}


def fit_motor(log: MotorLog, datasheet: MotorDatasheet, window: float = ij.WINDOW, order: int = ij.ORDER,
              min_speed: float = ij.MIN_SPEED, without: tuple[str, ...] = ()) -> MotorFit:
    """Fits the motor joint's J, G, φ, τ_c and total viscous term to ``log`` with the
    datasheet's stall gain, by least squares over the samples that move; ``without`` leaves
    out terms of :data:`joint.TERMS` (``gravity`` for a vertical axis). Refuses what the
    pair's fit refuses: a condition number above :data:`joint.MAX_CONDITION`, a J, G, τ_c
    or total damping whose 95 % interval is wider than itself, or a negative one."""
    where = log.source
    unknown = [t for t in without if t not in ij.TERMS]
    if unknown:
        raise ValueError(f"{where}: unknown term(s) {', '.join(unknown)} to leave out: valid are {', '.join(ij.TERMS)}")
    second, smooth, acceleration, velocity, used = ij.filters_and_motion(log, window, order, min_speed)

    def filtered(x: np.ndarray) -> np.ndarray:
        return np.convolve(x, smooth, mode="same")

    # The voltage is held over each period from its sample on: its value at a sample instant
    # is the mean of the two periods that meet there.
    held = np.concatenate([log.voltage[:1], (log.voltage[1:] + log.voltage[:-1]) / 2])
    torque = filtered(datasheet.gain * held + log.external_torque)
    columns = {"inertia": acceleration}
    if "gravity" not in without:
        columns["gravity_sin"] = filtered(np.sin(log.angle))
        columns["gravity_cos"] = filtered(np.cos(log.angle))
    if "coulomb" not in without:
        columns["coulomb_friction"] = np.sign(velocity)
    if "viscous" not in without:
        columns["total_damping"] = velocity
    x, half, condition, predicted = ij._solve(where, columns, torque, used, 2 * len(second),
                                              "J, gravity, friction and back-EMF")
    ij._check_values(where, x, half, ("inertia", "gravity_torque", "coulomb_friction", "total_damping"),
                     "the logged voltage does not drive this joint as the motor model says (sign, or units)")
    values = {k: float(x.get(k, 0.0)) for k in ("inertia", "gravity_torque", "gravity_angle", "coulomb_friction",
                                                 "total_damping")}
    confidence = {k: float(half.get(k, 0.0)) for k in values}
    values["viscous_friction"] = values["total_damping"] - datasheet.back_emf_damping
    confidence["viscous_friction"] = confidence["total_damping"]
    values["input_gain"] = datasheet.gain / values["inertia"]
    confidence["input_gain"] = values["input_gain"] * confidence["inertia"] / values["inertia"]
    residual = np.where(used, torque, 0.0) - predicted
    nan = np.where(used, 1.0, math.nan)
    return MotorFit(**values, confidence=confidence, rms_residual=float(np.sqrt(np.mean(residual[used] ** 2))),
                    condition_number=condition, samples_used=int(used.sum()), time=log.time, torque=torque * nan,
                    predicted=predicted * nan)


def horizontal(desc: Description, joint_name: str) -> bool:
    """Whether the model's joint turns about a vertical axis (no gravity torque: a base yaw)."""
    load = models.joint_loads(desc, desc.model)[desc.model.names.index(joint_name)]
    return load.gravity_torque < 1e-9


def run(log: MotorLog, desc: Description, joint_name: str, out_dir: str | Path) -> dict:
    """Identifies motor joint ``joint_name`` from ``log`` (gravity left out where the model's
    axis is vertical); writes ``joint_fit.json`` and ``joint_fit.png`` to ``out_dir`` and
    returns what the JSON holds, with ``description``: the joint's friction keys and, where
    the payload moves this joint's inertia, the payload mass that reproduces the fitted one."""
    out_dir = Path(out_dir)
    datasheet = MotorDatasheet.of(desc, joint_name)
    electrical = None if log.current is None else fit_electrical(log)
    sheet = datasheet if electrical is None else datasheet.with_electrical(electrical)
    without = ("gravity",) if horizontal(desc, joint_name) else ()
    fit = fit_motor(log, sheet, without=without)
    j = desc.model.joint(joint_name)
    load = models.joint_loads(desc, desc.model)[desc.model.names.index(joint_name)]
    payload = ij.payload_equivalent(desc, joint_name, models.JointLoad(fit.inertia - sheet.reflected_inertia,
                                                                       fit.gravity_torque, fit.gravity_angle),
                                    gravity="gravity" not in without)
    if fit.viscous_friction < -fit.confidence["viscous_friction"]:
        source = "datasheet's" if electrical is None else "current log's"
        raise ValueError(f"{log.source}: the total viscous term {fit.total_damping:.4g} N m s/rad is below the "
                         f"{source} back-EMF damping {sheet.back_emf_damping:.4g}: the motor's torque constant "
                         f"or resistance does not match this joint")
    table = {"joints": {joint_name: {"coulomb_friction": fit.coulomb_friction,
                                     "viscous_friction": max(fit.viscous_friction, 0.0)}}}
    if electrical is not None:
        table["joints"][joint_name].update(torque_constant=electrical.back_emf_constant / j.gear_ratio,
                                           resistance=electrical.resistance)
    masses = [m for m in payload.values() if m is not None]
    if masses and min(masses) >= 0 and max(masses) - min(masses) <= 0.1 * max(masses):
        table["payload"] = {"mass": sum(masses) / len(masses)}
    result = {
        "joint": joint_name, "actuator": "motor", "log": log.source, "samples": len(log.time),
        "rate_hz": 1 / log.period, "identified": fit.parameters(),
        "model": {"inertia": load.inertia + sheet.reflected_inertia, "gravity_torque": load.gravity_torque,
                  "gravity_angle": load.gravity_angle, "coulomb_friction": j.coulomb_friction,
                  "viscous_friction": j.viscous_friction,
                  "total_damping": j.viscous_friction + sheet.back_emf_damping,
                  "input_gain": sheet.gain / (load.inertia + sheet.reflected_inertia)},
        "datasheet": {"stall_gain_nm_per_v": datasheet.gain, "back_emf_damping": datasheet.back_emf_damping,
                      "reflected_inertia": datasheet.reflected_inertia},
        "stall_gain_from": "datasheet" if electrical is None else "current",
        "electrical": None if electrical is None else {
            "resistance_ohm": {"value": electrical.resistance, "ci95": electrical.confidence["resistance"]},
            "torque_constant_nm_per_a": {"value": electrical.back_emf_constant / j.gear_ratio,
                                         "ci95": electrical.confidence["back_emf_constant"] / j.gear_ratio},
            "stall_gain_nm_per_v": {"value": electrical.stall_gain, "ci95": electrical.confidence["stall_gain"]},
            "gear_ratio": j.gear_ratio, "rms_voltage_residual_v": electrical.rms_residual,
            "condition_number": electrical.condition_number, "samples_used": electrical.samples_used},
        "rms_residual_nm": fit.rms_residual, "condition_number": fit.condition_number,
        "samples_used": fit.samples_used, "left_out": list(without),
        "settings": {"window_s": ij.WINDOW, "order": ij.ORDER, "min_speed_rad_s": ij.MIN_SPEED},
        "payload_equivalent_kg": payload, "description": table,
    }
    write_json(out_dir / "joint_fit.json", result)
    plots.joint_fit_figure(fit.time, fit.torque, fit.predicted, out_dir / "joint_fit.png",
                           f"Joint {joint_name} (motor): identified from {Path(log.source).name}")
    return result
