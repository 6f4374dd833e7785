"""Identify an antagonistic joint's load and friction from a log of its encoder and pressures.

With the muscles' force law known (the description's model pair), Eq. 2 is linear in the
joint's unknowns:

``J θ'' + G cos φ sin θ + G sin φ cos θ + τ_c sgn θ' + b θ' = τ_muscle(θ, P_L, P_R) + τ_ext``

so one least-squares solve gives the inertia J, the gravity amplitude G and phase φ and the
Coulomb and viscous friction, with confidence intervals. θ'' comes from the encoder through
a Savitzky-Golay filter; every other term is filtered with the kernel ``g`` for which
``g * D2 = h_SG`` (``D2`` the second difference), so both sides of the equation carry the
same filter and its lag and attenuation cancel instead of biasing J.

A log is a CSV file sampled at a uniform rate (:data:`COLUMNS`); :func:`excitation` and
:func:`simulate_log` make one on the description's plant for tests and dry runs.

>>> from pneumarm.description import load
>>> desc = load()
>>> reference = excitation(desc, "elbow", duration=20.0)
>>> log = simulate_log(desc, "elbow", reference)
>>> sorted(set(log) - set(COLUMNS))   # beyond a lab's joint log: valve commands, and the truth
['command_left_pa', 'command_right_pa', 'external_torque_nm', 'true_angle_rad']
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import minimum_filter1d
from scipy.signal import savgol_coeffs
from scipy.stats import norm

from pneumarm import description, models, plants, plots
from pneumarm._core import AntagonisticJoint, PairSide
from pneumarm.description import Description
from pneumarm.identify._csv import fast_numeric
from pneumarm.results import write_json

#: Required CSV columns (SI) and the optional one; other columns are ignored.
COLUMNS = ("time_s", "angle_rad", "pressure_left_pa", "pressure_right_pa")
OPTIONAL_COLUMNS = ("external_torque_nm",)

#: Smallest angle range (rad) that counts as excitation: five counts of a 10 000-count encoder.
MIN_ANGLE_RANGE = 5 * 2 * math.pi / 10_000
#: Largest relative deviation of a time step from the log's median step.
TIME_STEP_TOLERANCE = 0.01

#: Savitzky-Golay window (s) and polynomial order for θ''. At 1 kHz 101 samples: the
#: quantisation noise of a 10 000-count encoder then adds about 0.05 rad/s² to θ'', far
#: below a useful excitation's, while the shared filter keeps the equation exact to a few
#: hertz (order 2 and 3 give the same central estimate).
WINDOW = 0.1
ORDER = 3
#: Samples are used only where the filtered speed stays above this (rad/s) over the whole
#: window: near a reversal the joint may stick, and there Coulomb friction is anything in
#: [-τ_c, τ_c] rather than τ_c sgn θ'.
MIN_SPEED = 0.05
#: A fit whose regressor (each column scaled to unit norm) has a larger condition number
#: cannot separate its parameters.
MAX_CONDITION = 1.0e3
#: Terms a fit may leave out (``without``): a horizontal joint has no gravity torque.
TERMS = ("gravity", "coulomb", "viscous")

#: The excitation: a multi-sine joint reference of lines 0.2-2.0 Hz every 0.1 Hz with random
#: phases, faded in and out (sin² over ``EXCITATION_RAMP``) after and before
#: ``EXCITATION_REST`` s of rest, centred in the joint's range and tracked by the model's
#: ``EXCITATION_CONTROLLER``: on the reference arm's light, spring-dominated wrist joints
#: the tuned PID, PSMC and ADRC limit-cycle on so wide a multi-sine; NPSMC stays off the
#: stops on every pair (it may track the light ones at a smaller amplitude).
EXCITATION_BAND = np.arange(2, 21) * 0.1
EXCITATION_REST = 1.0
EXCITATION_RAMP = 3.0
EXCITATION_CONTROLLER = "npsmc"
#: Default and largest peak of the excitation, as a fraction of the joint's half range: the
#: controller's tracking error then still keeps the joint 10 % of its range away from the
#: hard stops (at the largest, the reference arm's pairs stay at least 18 % away).
EXCITATION_FRACTION = 0.5
MAX_EXCITATION_FRACTION = 0.6

_Z95 = float(norm.ppf(0.975))


@dataclass(frozen=True, eq=False)
class JointLog:
    """One joint's log at a uniform rate, SI: time, encoder angle, both muscles' measured
    gauge pressures and the external torque (zero when not logged)."""

    source: str
    time: np.ndarray
    angle: np.ndarray
    pressure_left: np.ndarray
    pressure_right: np.ndarray
    external_torque: np.ndarray

    @property
    def period(self) -> float:
        return float((self.time[-1] - self.time[0]) / (len(self.time) - 1))


def read_joint_csv(path: str | Path, min_angle_range: float = MIN_ANGLE_RANGE) -> JointLog:
    """The log in CSV file ``path`` (header :data:`COLUMNS`, optionally
    ``external_torque_nm``), checked: every cell a finite number, time increasing at a
    uniform rate, at least 1 s of samples, the angle spanning ``min_angle_range`` (rad)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the joint log: {exc}") from None
    # numpy's parser reads a clean log; the csv module's rows are only parsed to name a problem.
    first = [h.strip() for h in next(csv.reader([text.split("\n", 1)[0]]), [])]
    wanted = [c for c in (*COLUMNS, *OPTIONAL_COLUMNS) if c in first]
    fast = fast_numeric(text, first, wanted) if all(c in first for c in COLUMNS) else None
    rows = [first] if fast is not None else list(csv.reader(io.StringIO(text, newline="")))
    if not rows:
        raise ValueError(f"{path}: empty file: a joint log needs a header {', '.join(COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ValueError(f"{path}:1: missing column(s) {', '.join(missing)}: a joint log needs "
                         f"{', '.join(COLUMNS)} (and optionally {', '.join(OPTIONAL_COLUMNS)})")
    wanted = [c for c in (*COLUMNS, *OPTIONAL_COLUMNS) if c in header]
    index = [header.index(c) for c in wanted]
    data = np.empty((len(rows) - 1, len(wanted))) if fast is None else fast
    n = 0 if fast is None else len(fast)
    for line, row in enumerate(rows[1:] if fast is None else [], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise ValueError(f"{path}:{line}: {len(row)} cells, the header has {len(header)}")
        for k, (name, i) in enumerate(zip(wanted, index)):
            try:
                value = float(row[i])
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise ValueError(f"{path}:{line}: {name} = {row[i].strip()!r}: must be a finite number")
            data[n, k] = value
        n += 1
    data = data[:n]
    cols = dict(zip(wanted, data.T))
    if n < 2:
        raise ValueError(f"{path}: {n} sample(s): a joint log needs at least 1 s of samples")
    time = cols["time_s"]
    step = np.diff(time)
    bad = np.nonzero(step <= 0)[0]
    if bad.size:
        raise ValueError(f"{path}:{bad[0] + 3}: time_s = {time[bad[0] + 1]!r} is not after {time[bad[0]]!r}: "
                         f"time must increase")
    period = float(np.median(step))
    bad = np.nonzero(np.abs(step - period) > TIME_STEP_TOLERANCE * period)[0]
    if bad.size:
        raise ValueError(f"{path}:{bad[0] + 3}: time step {step[bad[0]]:.6g} s differs from the log's "
                         f"{period:.6g} s by more than {TIME_STEP_TOLERANCE:.0%}: resample to a uniform rate")
    if time[-1] - time[0] < 1.0 - period:
        raise ValueError(f"{path}: {n} samples span {time[-1] - time[0]:.3g} s at {1 / period:.6g} Hz: "
                         f"a joint log needs at least 1 s")
    for side in ("pressure_left_pa", "pressure_right_pa"):
        if np.abs(cols[side]).max() < 1e3:
            raise ValueError(f"{path}: {side} never exceeds {np.abs(cols[side]).max():.4g}: pressures are "
                             f"gauge pressures in Pa (bar × 1e5)")
    span = float(np.ptp(cols["angle_rad"]))
    if span < min_angle_range:
        raise ValueError(f"{path}: angle_rad spans {span:.3g} rad, below {min_angle_range:.3g} rad (a few "
                         f"encoder counts): the joint was not excited, nothing is identifiable")
    return JointLog(str(path), time, cols["angle_rad"], cols["pressure_left_pa"], cols["pressure_right_pa"],
                    cols.get("external_torque_nm", np.zeros(n)))


@dataclass(frozen=True, eq=False)
class JointFit:
    """The identified load and friction (SI) with 95 % confidence half-widths
    (``confidence``, same keys), the input gain b0 at θ = 0 that follows (rad/s² per Pa),
    the fit's quality, the pair rebuilt with the fitted load (``joint``) and, for plots, the
    filtered measured and predicted torque per sample (NaN where a sample was not used)."""

    inertia: float
    gravity_torque: float
    gravity_angle: float
    coulomb_friction: float
    viscous_friction: float
    confidence: dict[str, float]
    input_gain: float
    rms_residual: float
    condition_number: float
    samples_used: int
    joint: AntagonisticJoint
    time: np.ndarray
    torque: np.ndarray
    predicted: np.ndarray
    hysteresis: dict | None = None

    PARAMETERS = ("inertia", "gravity_torque", "gravity_angle", "coulomb_friction", "viscous_friction",
                  "input_gain")
    UNITS = {"inertia": "kg m^2", "gravity_torque": "N m", "gravity_angle": "rad", "coulomb_friction": "N m",
             "viscous_friction": "N m s/rad", "input_gain": "rad/s^2 per Pa"}

    def parameters(self) -> dict[str, dict]:
        """Each parameter's value, 95 % half-width and unit."""
        return {k: {"value": getattr(self, k), "ci95": self.confidence[k], "unit": self.UNITS[k]}
                for k in self.PARAMETERS}


def _filters(period: float, window: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """The Savitzky-Golay kernel of θ'' and the smoothing kernel ``g`` with ``g * D2`` equal
    to it, for the other terms (``h`` annihilates constants and ramps, so its double
    cumulative sum ends in zeros and ``g`` is finite)."""
    n = 2 * int(round(window / period / 2)) + 1
    second = savgol_coeffs(n, order, deriv=2, delta=period, use="conv")
    smooth = np.cumsum(np.cumsum(second))[: n - 2] * period**2
    return second, smooth


def _newey_west(regressor: np.ndarray, residual: np.ndarray, lags: int) -> np.ndarray:
    """Covariance of the least-squares estimate with residuals correlated over ``lags``
    samples (the filters make them so), Bartlett weights."""
    scores = regressor * residual[:, None]
    meat = scores.T @ scores
    for lag in range(1, lags + 1):
        cross = scores[lag:].T @ scores[:-lag]
        meat += (1 - lag / (lags + 1)) * (cross + cross.T)
    bread = np.linalg.inv(regressor.T @ regressor)
    return bread @ meat @ bread


def _solve(where: str, columns: dict[str, np.ndarray], target: np.ndarray, used: np.ndarray,
           lags: int, what: str) -> tuple[dict[str, float], dict[str, float], float, np.ndarray]:
    """Least squares of ``target`` on ``columns`` over the ``used`` samples, with Newey-West
    95 % half-widths over ``lags`` samples: the estimates and half-widths by column name
    (``gravity_sin``/``gravity_cos`` also as ``gravity_torque`` and ``gravity_angle``), the
    condition number of the unit-norm regressor, and the prediction per sample. Refuses a
    condition number above :data:`MAX_CONDITION`; ``what`` names the parameters in that message."""
    names = list(columns)
    regressor = np.column_stack(list(columns.values()))
    regressor[~used] = 0.0
    target = np.where(used, target, 0.0)
    condition = float(np.linalg.cond(regressor[used] / np.linalg.norm(regressor[used], axis=0)))
    if not condition <= MAX_CONDITION:
        raise ValueError(f"{where}: regressor condition number {condition:.3g} exceeds {MAX_CONDITION:g}: "
                         f"{what} are not separable in this log, excite the joint more widely")
    solution, *_ = np.linalg.lstsq(regressor, target, rcond=None)
    predicted = regressor @ solution
    covariance = _newey_west(regressor, target - predicted, lags)
    x = dict(zip(names, (float(v) for v in solution)))
    half = dict(zip(names, (float(v) for v in _Z95 * np.sqrt(np.diag(covariance)))))
    if "gravity_sin" in x:
        a, c = x["gravity_sin"], x["gravity_cos"]
        gravity, phase = math.hypot(a, c), math.atan2(c, a)
        i, j = names.index("gravity_sin"), names.index("gravity_cos")
        sub = covariance[np.ix_([i, j], [i, j])]
        for name, grad in (("gravity_torque", np.array([a, c]) / gravity),
                           ("gravity_angle", np.array([-c, a]) / gravity**2)):
            half[name] = _Z95 * math.sqrt(grad @ sub @ grad)
        x["gravity_torque"], x["gravity_angle"] = gravity, phase
    return x, half, condition, predicted


def _check_values(where: str, x: dict[str, float], half: dict[str, float], checked: tuple[str, ...],
                  what: str) -> None:
    """Refuses estimates among ``checked`` whose 95 % interval is wider than the value, or
    that are negative."""
    checked = [k for k in checked if k in x]
    vague = [k for k in checked if half[k] >= abs(x[k])]
    if vague:
        raise ValueError(f"{where}: not identifiable: the 95 % interval of "
                         + ", ".join(f"{k} = {x[k]:.4g} ± {half[k]:.3g}" for k in vague)
                         + f" is wider than the value: excite the joint more, or leave out a term it does not have")
    negative = [k for k in checked if x[k] < 0]
    if negative:
        raise ValueError(f"{where}: fitted " + ", ".join(f"{k} = {x[k]:.4g}" for k in negative)
                         + f" is negative: {what}")


def filters_and_motion(log, window: float, order: int, min_speed: float):
    """The shared preprocessing of every joint fit: the θ'' kernel and the smoothing kernel
    (:func:`_filters`), θ'', the smoothed speed and the samples that move (:data:`MIN_SPEED`
    over a whole window, away from the ends). ``log`` has ``source``, ``time``, ``angle``
    and ``period``; refuses bad settings and a log that hardly moves."""
    where = log.source
    if order < 2 or order > 6:
        raise ValueError(f"{where}: filter order {order}: must be 2 to 6 (θ'' needs at least 2)")
    if not 0 < min_speed < math.inf:
        raise ValueError(f"{where}: min_speed {min_speed} rad/s: must be positive")
    period = log.period
    second, smooth = _filters(period, window, order)
    n = len(log.time)
    if len(second) <= order + 1 or 4 * len(second) > n:
        raise ValueError(f"{where}: filter window {window} s is {len(second)} samples at {1 / period:.6g} Hz: "
                         f"it must exceed order + 1 = {order + 1} and be at most a quarter of the log ({n})")
    acceleration = np.convolve(log.angle, second, mode="same")
    velocity = np.convolve(np.gradient(log.angle, period), smooth, mode="same")
    used = minimum_filter1d((np.abs(velocity) > min_speed).astype(np.uint8), len(second)).astype(bool)
    used[: len(second)] = used[-len(second):] = False
    if used.sum() < 10 * len(second):
        raise ValueError(f"{where}: the joint moved faster than {min_speed} rad/s for only "
                         f"{used.sum() * period:.3g} s: not identifiable, excite it (see excitation())")
    return second, smooth, acceleration, velocity, used


def _bare(joint: AntagonisticJoint, half_width: float = 0.0, stroke: float = 0.004) -> AntagonisticJoint:
    """``joint``'s pair and load with the hysteresis of both muscles replaced by ``half_width``
    (N at each muscle's rated pressure) over ``stroke`` (m)."""
    sides = [PairSide(s.muscle, s.pulley_radius, s.pre_contraction, half_width, stroke)
             for s in (joint.left, joint.right)]
    return AntagonisticJoint(*sides, joint.bias_pressure, joint.supply_pressure, inertia=joint.inertia)


def fit_joint(log: JointLog, joint: AntagonisticJoint, window: float = WINDOW, order: int = ORDER,
              min_speed: float = MIN_SPEED, without: tuple[str, ...] = (),
              hysteresis_stroke: float | None = None) -> JointFit:
    """Fits Eq. 2's J, G, φ, τ_c and b to ``log`` with ``joint``'s muscle torque (its load and
    hysteresis are not used), by least squares over the samples that move (:data:`MIN_SPEED`);
    ``without`` leaves out terms of :data:`TERMS` the joint does not have. With
    ``hysteresis_stroke`` (m, the muscles' Maxwell-slip saturation stroke) it also fits the
    loop's half-width (N at the rated pressure, the same in both muscles): the regressor is
    the torque of a unit loop run along the logged angles and pressures. Where the data
    cannot tell it apart (:func:`_hysteresis_verdict`) the fit without it is returned and
    ``hysteresis`` says why. Refuses (``ValueError``) a fit that cannot separate its
    parameters: a condition number above :data:`MAX_CONDITION`, or a fitted J, G, τ_c or b
    whose 95 % interval is wider than the value itself."""
    where = log.source
    unknown = [t for t in without if t not in TERMS]
    if unknown:
        raise ValueError(f"{where}: unknown term(s) {', '.join(unknown)} to leave out: valid are {', '.join(TERMS)}")
    second, smooth, acceleration, velocity, used = filters_and_motion(log, window, order, min_speed)

    def filtered(x: np.ndarray) -> np.ndarray:
        return np.convolve(x, smooth, mode="same")

    angle = log.angle
    pressures = (np.ascontiguousarray(log.pressure_left, dtype=float), np.ascontiguousarray(log.pressure_right, dtype=float))
    angles = np.ascontiguousarray(angle, dtype=float)
    bare = _bare(joint).torque_log(angles, *pressures)
    torque = filtered(bare + log.external_torque)
    columns = {"inertia": acceleration}
    if "gravity" not in without:
        columns["gravity_sin"] = filtered(np.sin(angle))
        columns["gravity_cos"] = filtered(np.cos(angle))
    if "coulomb" not in without:
        columns["coulomb_friction"] = np.sign(velocity)   # constant over each used window
    if "viscous" not in without:
        columns["viscous_friction"] = velocity
    lags = 2 * len(second)
    what = "J, gravity and friction"
    hysteresis = None
    if hysteresis_stroke is not None:
        unit = _bare(joint, 1.0, hysteresis_stroke).torque_log(angles, *pressures) - bare
        try:
            x, half, condition, predicted = _solve(where, {**columns, "hysteresis": -filtered(unit)}, torque, used,
                                                   lags, what + " and the muscles' hysteresis")
            hysteresis = _hysteresis_verdict(x["hysteresis"], half["hysteresis"], condition)
        except ValueError as exc:
            hysteresis = {"identified": False, "reason": str(exc).removeprefix(f"{where}: ")}
        if not hysteresis["identified"]:
            x = None
    if hysteresis is None or x is None:
        x, half, condition, predicted = _solve(where, columns, torque, used, lags, what)
    values = {k: float(x.get(k, 0.0)) for k in ("inertia", "gravity_torque", "gravity_angle",
                                                 "coulomb_friction", "viscous_friction")}
    confidence = {k: float(half.get(k, 0.0)) for k in values}
    _check_values(where, x, half, ("inertia", "gravity_torque", "coulomb_friction", "viscous_friction"),
                  "the muscle model or the logged pressures do not match this joint")
    fitted = AntagonisticJoint(joint.left, joint.right, joint.bias_pressure, joint.supply_pressure,
                               **values)
    gain = fitted.input_gain(0.0)
    confidence["input_gain"] = gain * confidence["inertia"] / values["inertia"]
    residual = np.where(used, torque, 0.0) - predicted
    nan = np.where(used, 1.0, math.nan)
    return JointFit(**values, confidence=confidence, input_gain=gain,
                    rms_residual=float(np.sqrt(np.mean(residual[used] ** 2))), condition_number=condition,
                    samples_used=int(used.sum()), joint=fitted, time=log.time, torque=torque * nan,
                    predicted=predicted * nan, hysteresis=hysteresis)


#: The loop's half-width counts as identified when its 95 % interval is at most this wide
#: (N at the rated pressure: a tenth of a percent of a 20 mm muscle's rated force) and the
#: fit with it is well conditioned; a narrow interval about zero is a finding (no loop).
HYSTERESIS_RESOLUTION = 2.0


def _hysteresis_verdict(value: float, half: float, condition: float) -> dict:
    """Whether a fitted hysteresis half-width is usable, as the report states it."""
    out = {"value_n": value, "ci95_n": half, "condition_number": condition}
    if half > HYSTERESIS_RESOLUTION:
        return {**out, "identified": False,
                "reason": f"hysteresis half-width {value:.3g} ± {half:.3g} N: the 95 % interval is wider than "
                          f"{HYSTERESIS_RESOLUTION:g} N, the log cannot tell the loop from Coulomb friction "
                          f"(regressor condition number {condition:.3g}); sweep the joint up and down over more "
                          f"than the loop's stroke"}
    if value < -max(half, HYSTERESIS_RESOLUTION):
        return {**out, "identified": False,
                "reason": f"hysteresis half-width {value:.3g} ± {half:.3g} N is negative: the muscle model does "
                          f"not match this joint (condition number {condition:.3g})"}
    return {**out, "identified": True, "value_n": max(value, 0.0)}


def _limits(desc: Description, joint_name: str) -> tuple[float, float]:
    desc.model.joint(joint_name)   # a joint, or a one-line error naming the joints
    return models.joint_limits(desc.model)[desc.model.names.index(joint_name)]


def excitation(desc: Description, joint_name: str, duration: float = 60.0, amplitude: float | None = None,
               seed: int = 0) -> np.ndarray:
    """A joint reference (N, 3: angle, velocity, acceleration at the control period) that
    excites ``joint_name`` safely: the multi-sine of :data:`EXCITATION_BAND` with phases from
    ``seed``, peaking at ``amplitude`` rad (default :data:`EXCITATION_FRACTION` of the half
    range, at most :data:`MAX_EXCITATION_FRACTION`) about the middle of the joint's limits,
    at rest for the first and last :data:`EXCITATION_REST` s."""
    lo, hi = _limits(desc, joint_name)
    centre, half_range = (lo + hi) / 2, (hi - lo) / 2
    amplitude = EXCITATION_FRACTION * half_range if amplitude is None else amplitude
    if not 0 < amplitude <= MAX_EXCITATION_FRACTION * half_range:
        raise ValueError(f"excitation of joint {joint_name!r}: amplitude {amplitude} rad must be in "
                         f"(0, {MAX_EXCITATION_FRACTION * half_range:.4g}] ({MAX_EXCITATION_FRACTION:.0%} of its "
                         f"half range), so the joint stays off its hard stops")
    shortest = 2 * (EXCITATION_REST + EXCITATION_RAMP) + 2
    if not shortest <= duration <= 3600:
        raise ValueError(f"excitation of joint {joint_name!r}: duration {duration} s must be in [{shortest:g}, 3600]")
    period = desc.control.period
    t = np.arange(int(round(duration / period))) * period
    phases = np.random.default_rng(seed).uniform(0, 2 * np.pi, EXCITATION_BAND.size)
    sines = np.sin(2 * np.pi * np.outer(t, EXCITATION_BAND) + phases).sum(axis=1)
    fade = np.clip(np.minimum(t - EXCITATION_REST, duration - EXCITATION_REST - t) / EXCITATION_RAMP, 0, 1)
    motion = np.sin(np.pi / 2 * fade) ** 2 * sines
    angle = centre + amplitude * motion / np.abs(motion).max()
    velocity = np.gradient(angle, period)
    return np.column_stack([angle, velocity, np.gradient(velocity, period)])


def simulate_log(desc: Description, joint_name: str, reference: np.ndarray, seed: int = 0,
                 external_torque: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The log a lab would record while the model's :data:`EXCITATION_CONTROLLER` tracks ``reference`` (N, 3) on
    ``joint_name`` of the description's plant (the simulated truth): :data:`COLUMNS` with
    ``external_torque_nm``, all sampled at the start of each period (the encoder's reading
    and the pressures there), the valves' commanded pressures ``command_left_pa`` and
    ``command_right_pa`` (for identifying the valves from the same run), and
    ``true_angle_rad``, the plant's true angle, which no lab has. For a motor joint the
    columns are those of :data:`pneumarm.identify.motor.COLUMNS` (the voltage applied over
    each period), ``current_a`` where the plant has a ``[current_sensor]`` (each period's mean
    armature current: :func:`pneumarm.plants.motor_current`), ``external_torque_nm`` and
    ``true_angle_rad``. The joint runs behind its
    safety supervisor; an excitation it holds or stops is refused (``ValueError``)."""
    reference = np.asarray(reference, dtype=float)
    if reference.ndim != 2 or reference.shape[1] != 3 or len(reference) < 2:
        raise ValueError(f"simulate_log of joint {joint_name!r}: reference must be (N, 3) (angle, velocity, "
                         f"acceleration); got shape {reference.shape}")
    n = len(reference)
    load = np.zeros(n) if external_torque is None else np.asarray(external_torque, dtype=float)
    if load.shape != (n,):
        raise ValueError(f"simulate_log of joint {joint_name!r}: external_torque must be ({n},); got {load.shape}")
    run = plants.simulate_joint(desc, joint_name, EXCITATION_CONTROLLER, reference, load, seed, float(reference[0, 0]))
    if run["safety"]["first_fault"] is not None:
        raise ValueError(f"the excitation of joint {joint_name!r} was stopped: {run['stopped']}; "
                         "lower its amplitude or frequency, or check [safety]")
    if desc.plant.joint(joint_name).is_motor:   # row k: the angle at period k's start, the voltage over it
        current = ({} if desc.plant.current_sensor is None else
                   {"current_a": plants.motor_current(desc, joint_name, run, seed)})
        return {"time_s": run["time"], "angle_rad": run["measured"], "voltage_v": run["voltage_left"], **current,
                "external_torque_nm": load, "true_angle_rad": run["angle"]}
    # The plant reports each period's pressures at its end: shift them to its start.
    p0 = desc.plant.pneumatics.bias_pressure
    j = desc.plant.joint(joint_name)
    commanded = {f"command_{side}_pa": run[f"voltage_{side}"] / v.max_voltage * v.full_scale_pressure
                 for side, v in (("left", j.left.valve), ("right", j.right.valve))}
    return {"time_s": run["time"], "angle_rad": run["measured"],
            "pressure_left_pa": np.concatenate([[p0], run["pressure_left"][:-1]]),
            "pressure_right_pa": np.concatenate([[p0], run["pressure_right"][:-1]]),
            "external_torque_nm": load, **commanded, "true_angle_rad": run["angle"]}


def write_csv(columns: dict[str, np.ndarray], path: str | Path) -> Path:
    """Writes equal-length ``columns`` as the CSV :func:`read_joint_csv` reads."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows(zip(*(np.asarray(c, dtype=float).tolist() for c in columns.values())))
    return path


def payload_equivalent(desc: Description, joint_name: str, fit: JointFit | models.JointLoad,
                       gravity: bool = True) -> dict[str, float | None]:
    """The payload mass (kg, at the tool point, every other mass as the model's) with which
    the model's MuJoCo load would equal the fitted J (of the link alone), and the one for
    the fitted gravity (both are linear in the payload mass); ``None`` where the payload does
    not move it, or for gravity when the fit left it out (not ``gravity``)."""
    i = desc.model.names.index(joint_name)
    base = desc.model.payload.mass
    loads = [models.joint_loads(d, d.model)[i]
             for d in (desc, description.apply_overrides(desc, [f"payload.mass={base + 1.0!r}"]))]

    def components(load: models.JointLoad) -> np.ndarray:
        return load.gravity_torque * np.array([math.cos(load.gravity_angle), math.sin(load.gravity_angle)])

    out: dict[str, float | None] = {}
    slope = loads[1].inertia - loads[0].inertia
    out["from_inertia"] = float(base + (fit.inertia - loads[0].inertia) / slope) if slope > 1e-9 else None
    g0, g1 = components(loads[0]), components(loads[1]) - components(loads[0])
    fitted = components(models.JointLoad(fit.inertia, fit.gravity_torque, fit.gravity_angle))
    out["from_gravity"] = base + float(g1 @ (fitted - g0) / (g1 @ g1)) if gravity and g1 @ g1 > 1e-12 else None
    return out


def run(log_path: str | Path, desc: Description, joint_name: str, out_dir: str | Path,
        without: tuple[str, ...] = ()) -> dict:
    """Identifies ``joint_name`` from the log ``log_path`` (a CSV file, or the runtime's MCAP
    log: :mod:`pneumarm.identify.logs`) with the description's model muscles, the muscles'
    hysteresis half-width included where both sides share a hysteresis stroke (reported
    unidentifiable where the log cannot tell it apart); a motor joint by
    :func:`pneumarm.identify.motor.run`. Writes ``joint_fit.json`` and ``joint_fit.png``
    (measured and predicted torque, residual) to ``out_dir`` and returns what the JSON holds,
    including ``description``: the friction keys of the joint's table, the muscle type's
    hysteresis half-width when identified and both sides are one type, and, when the two
    payload equivalents agree within 10 %, the payload mass that reproduces the fitted J and G."""
    from pneumarm.identify import logs, motor
    out_dir = Path(out_dir)
    log = logs.read_joint(log_path, desc, joint_name)
    if desc.model.joint(joint_name).is_motor:
        return motor.run(log, desc, joint_name, out_dir)
    joint = models.pma_joint(desc, joint_name, desc.model)
    j = desc.model.joint(joint_name)
    strokes = {j.left.muscle.hysteresis_stroke, j.right.muscle.hysteresis_stroke}
    fit = fit_joint(log, joint, without=without, hysteresis_stroke=strokes.pop() if len(strokes) == 1 else None)
    load = models.joint_loads(desc, desc.model)[desc.model.names.index(joint_name)]
    payload = payload_equivalent(desc, joint_name, fit)
    table = {"joints": {joint_name: {"coulomb_friction": fit.coulomb_friction,
                                     "viscous_friction": fit.viscous_friction}}}
    hysteresis = fit.hysteresis or {"identified": False, "reason": "the pair's two muscles have different "
                                                                   "hysteresis strokes: not fitted"}
    if hysteresis["identified"] and j.left.muscle.name == j.right.muscle.name:
        table["muscles"] = {j.left.muscle.name: {"hysteresis_half_width": hysteresis["value_n"]}}
    masses = [m for m in payload.values() if m is not None]
    if len(masses) == 2 and abs(masses[0] - masses[1]) <= 0.1 * max(abs(m) for m in masses) and min(masses) >= 0:
        table["payload"] = {"mass": sum(masses) / 2}
    result = {
        "joint": joint_name, "actuator": "pair", "log": log.source, "samples": len(log.time), "rate_hz": 1 / log.period,
        "identified": fit.parameters(), "hysteresis": hysteresis,
        "model": {"inertia": load.inertia, "gravity_torque": load.gravity_torque, "gravity_angle": load.gravity_angle,
                  "coulomb_friction": j.coulomb_friction, "viscous_friction": j.viscous_friction,
                  "input_gain": joint.input_gain(0.0), "hysteresis_half_width": j.left.muscle.hysteresis_half_width},
        "rms_residual_nm": fit.rms_residual, "condition_number": fit.condition_number,
        "samples_used": fit.samples_used, "left_out": list(without),
        "settings": {"window_s": WINDOW, "order": ORDER, "min_speed_rad_s": MIN_SPEED},
        "payload_equivalent_kg": payload, "description": table,
    }
    write_json(out_dir / "joint_fit.json", result)
    plots.joint_fit_figure(fit.time, fit.torque, fit.predicted, out_dir / "joint_fit.png",
                           f"Joint {joint_name}: identified from {Path(log.source.split(' (')[0]).name}")
    return result
