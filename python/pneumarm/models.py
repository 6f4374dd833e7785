"""The Rust models of the joints, the arm and its controllers, built from the typed description.

Plants are built from ``desc.plant`` (the simulated truth), controllers from ``desc.model``
(what they believe). The decoupled joint model (Eq. 2) needs each joint's inertia ``J`` and
gravity torque amplitude ``G``; they come from MuJoCo's model of the same solids at the
operating pose (``dynamics.operating_angles``, else the tracking start pose), so that the
decoupled model, the controllers' ``b0`` and the MuJoCo plant agree there; away from it the
MuJoCo plant's true, configuration-dependent values differ, as a real arm's do.

>>> from pneumarm.description import load
>>> d = load()
>>> [round(math.degrees(hi), 1) for lo, hi in joint_limits(d.model)]
[180.0, 107.4, 71.6, 71.6, 107.4, 107.4]
"""

from __future__ import annotations

import math
import re
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from pneumarm._core import (AntagonisticJoint, ArmPlant, JointController, MotorJointPlant, Muscle,
                            PairSide, PmaJointPlant, PressureCheck, PressureLoop, PressureSensor, Supervisor,
                            Valve)
from pneumarm.description import (CONTROLLERS, Description, DescriptionError, MotorJoint, MuscleType,
                                  PhysicalArm, PmaJoint, ValveType, _error)

__all__ = ["CONTROLLERS"]


@dataclass(frozen=True)
class JointLoad:
    """Inertia (kg m²), gravity torque amplitude G (N m) and phase φ (rad) about one joint:
    gravity is ``-G sin(θ + φ)``. ``apparent_inertia`` is ``1 / (M⁻¹)_ii``, the inertia the
    joint feels when the other joints are free to move (the smallest it can feel)."""

    inertia: float
    gravity_torque: float
    gravity_angle: float
    apparent_inertia: float | None = None


@contextmanager
def located(desc: Description, key: str, *also: str, plant: bool = False):
    """Turns a Rust constructor's ``ValueError`` ("invalid NAME = V: valid range ...") into a
    :class:`DescriptionError` naming the description file and the table: the first of
    ``key, *also`` that sets NAME (for the ``plant``, its ``[plant.*]`` override first),
    else ``key``."""
    try:
        yield
    except DescriptionError:
        raise
    except ValueError as exc:
        text = str(exc)
        match = re.match(r"invalid (\w+)", text)
        if match is None:   # not a constructor's range error: its own message says what it is
            raise
        prefixes = ("plant.", "") if plant else ("",)
        tables = [f"{p}{t}" for t in (key, *also) for p in prefixes]
        found = [t for t in tables if f"{t}.{match.group(1)}" in desc.layers.sources]
        table = found[0] if found else key
        source = desc.layers.source(f"{table}.{match.group(1)}")
        raise DescriptionError(f"{source}: [{table}] {text}") from None


def operating_angles(desc: Description, arm: PhysicalArm) -> np.ndarray:
    """The pose at which the decoupled model and the controllers' b0 are taken."""
    return np.array(arm.operating_angles or desc.experiments.tracking.start_angles, dtype=float)


def joint_loads(desc: Description, arm: PhysicalArm) -> list[JointLoad]:
    """Per joint of ``arm``: the diagonal of MuJoCo's mass matrix at the operating pose
    (without the motor's armature, which the motor model adds), the apparent inertia, and
    the amplitude and phase of the gravity torque as that joint alone turns."""
    import mujoco

    from pneumarm.export import mjcf
    seen = _LOADS_SEEN.get(id(arm))
    if seen is not None and seen[0] is arm and seen[1] is desc:
        return seen[2]
    key = mjcf(desc, arm)
    if key not in _LOADS:
        try:
            model = mujoco.MjModel.from_xml_string(key)
        except ValueError as exc:   # MuJoCo's compiler: one line, and where it stands in the description
            first = " ".join(str(exc).split())
            raise DescriptionError(f"the arm's bodies (joints.*.link, payload): MuJoCo refuses them: {first}") from None
        data = mujoco.MjData(model)
        q_ref = operating_angles(desc, arm)
        n = model.nv
        out = []
        for i in range(n):
            data.qpos[:] = q_ref
            mujoco.mj_forward(model, data)
            full = np.zeros((n, n))
            mujoco.mj_fullM(model, data, full)
            apparent = 1.0 / np.linalg.inv(full)[i, i] - model.dof_armature[i]
            gravity = []
            for angle in (0.0, math.pi / 2):
                data.qpos[:] = q_ref
                data.qpos[i] = angle
                mujoco.mj_forward(model, data)
                gravity.append(-data.qfrc_bias[i])
            out.append(JointLoad(full[i, i] - model.dof_armature[i], math.hypot(*gravity),
                                 math.atan2(-gravity[0], -gravity[1]), apparent))
        _LOADS[key] = out
    if len(_LOADS_SEEN) >= 64:
        _LOADS_SEEN.pop(next(iter(_LOADS_SEEN)))
    _LOADS_SEEN[id(arm)] = (arm, desc, _LOADS[key])
    return _LOADS[key]


#: Loads by the arm's MJCF text (the arm's whole physical content).
_LOADS: dict[str, list[JointLoad]] = {}
#: The same by the identity of the (immutable) arm and description objects, so that building a
#: controller or plant of an already seen description does not rebuild its MJCF (about 15 ms,
#: half of a 15 s single-joint trial); the entries hold both objects, so an id is never reused
#: while it is cached.
_LOADS_SEEN: dict[int, tuple[PhysicalArm, Description, list[JointLoad]]] = {}


def muscle(m: MuscleType) -> Muscle:
    """The Rust muscle of a muscle type, its force law scaled by ``force_scale``."""
    s = m.force_scale
    if m.sarosi is not None:
        a, b, c, d, e, f = m.sarosi
        return Muscle.from_sarosi(a * s, b * s, c, d * s, e * s, f * s, m.nominal_length,
                                  m.max_contraction, m.max_pressure)
    k11, k21, k31, mu, k12, k22, k32 = m.coefficients
    return Muscle(k11 * s, k21 * s, k31 * s, mu, k12 * s, k22 * s, k32 * s, m.nominal_length,
                  m.max_contraction, m.max_pressure)


def valve(v: ValveType) -> Valve:
    """The core's proportional pressure regulator for valve type ``v``."""
    return Valve(v.full_scale_pressure, v.max_voltage, v.time_constant, v.transport_delay)


def _side(desc: Description, arm: PhysicalArm, joint: PmaJoint, which: str) -> PairSide:
    s = getattr(joint, which)
    plant = arm is desc.plant
    with located(desc, f"muscles.{s.muscle.name}", plant=plant):
        rust_muscle = muscle(s.muscle)
    with located(desc, f"{joint.where}.{which}", joint.where, "pneumatics", plant=plant):
        return PairSide(rust_muscle, s.pulley_radius, s.pre_contraction, s.muscle.hysteresis_half_width,
                        s.muscle.hysteresis_stroke)


def _pma_joint(desc: Description, arm: PhysicalArm, joint: PmaJoint, load: JointLoad) -> AntagonisticJoint:
    left, right = _side(desc, arm, joint, "left"), _side(desc, arm, joint, "right")
    with located(desc, joint.where, "pneumatics", "friction", plant=arm is desc.plant):
        return AntagonisticJoint(left, right, arm.pneumatics.bias_pressure, arm.pneumatics.supply_pressure,
                                 inertia=load.inertia, gravity_torque=load.gravity_torque,
                                 gravity_angle=load.gravity_angle, coulomb_friction=joint.coulomb_friction,
                                 viscous_friction=joint.viscous_friction)


_UNIT = JointLoad(1.0, 0.0, 0.0)


def _index(arm: PhysicalArm, name: str) -> int:
    return arm.names.index(arm.joint(name).name)


def pma_joint(desc: Description, name: str, arm: PhysicalArm | None = None) -> AntagonisticJoint:
    """The antagonistic joint ``name`` of ``arm`` (default: the plant) with its load."""
    arm = arm or desc.plant
    joint = arm.joint(name)
    if joint.is_motor:
        pma = [j.name for j in arm.joints if not j.is_motor]
        raise DescriptionError(f"unknown PMA joint {name!r}: expected one of {', '.join(pma)}")
    return _pma_joint(desc, arm, joint, joint_loads(desc, arm)[_index(arm, name)])


def motor_plant(desc: Description, name: str, arm: PhysicalArm | None = None) -> MotorJointPlant:
    """The motor joint ``name`` of ``arm`` (default: the plant) with its encoder."""
    arm = arm or desc.plant
    j: MotorJoint = arm.joint(name)
    load = joint_loads(desc, arm)[_index(arm, name)]
    e, c = arm.encoder, desc.control
    with located(desc, j.where, "friction", "encoder", "control", plant=arm is desc.plant):
        return MotorJointPlant(
            load.inertia, j.gear_ratio, j.torque_constant, j.resistance, j.rotor_inertia, j.voltage_limit,
            e.counts_per_revolution, e.noise_std, c.period, c.substeps, gravity_torque=load.gravity_torque,
            gravity_angle=load.gravity_angle, coulomb_friction=j.coulomb_friction,
            viscous_friction=j.viscous_friction)


def pma_plant(desc: Description, name: str, arm: PhysicalArm | None = None) -> PmaJointPlant:
    """Joint ``name`` of ``arm`` (default: the plant) with its two valves and encoder."""
    arm = arm or desc.plant
    joint = pma_joint(desc, name, arm)
    j: PmaJoint = arm.joint(name)
    e, c = arm.encoder, desc.control
    valves = []
    for side in (j.left, j.right):
        with located(desc, f"valves.{side.valve.name}", "valve", plant=arm is desc.plant):
            valves.append(valve(side.valve))
    with located(desc, "encoder", "control", "valve", *(f"valves.{s.valve.name}" for s in (j.left, j.right)),
                 plant=arm is desc.plant):
        plant = PmaJointPlant(joint, *valves, e.counts_per_revolution, e.noise_std, c.period, c.substeps)
    if arm.pressure_sensor is None:
        return plant
    g = arm.pressure_sensor
    with located(desc, "pressure_sensor", "control", plant=arm is desc.plant):
        gauge = PressureSensor(g.range, g.noise_std, g.resolution, g.time_constant)
        return PmaJointPlant(joint, *valves, e.counts_per_revolution, e.noise_std, c.period, c.substeps,
                             pressure_sensors=(gauge, gauge))


def joint_plant(desc: Description, name: str, arm: PhysicalArm | None = None) -> PmaJointPlant | MotorJointPlant:
    """Joint ``name``'s plant: the motor or the PMA pair with its valves and encoder."""
    arm = arm or desc.plant
    return motor_plant(desc, name, arm) if arm.joint(name).is_motor else pma_plant(desc, name, arm)


def arm_plant(desc: Description, arm: PhysicalArm | None = None, names: list[str] | None = None) -> ArmPlant:
    """The joint plants ``names`` (default: every joint) of ``arm`` (default: the plant), in
    joint order (the decoupled model), with each pair's inner pressure loops when
    ``controllers.pressure_loop`` is on (:func:`pressure_loops`)."""
    arm = arm or desc.plant
    names = list(arm.names if names is None else names)
    return ArmPlant([joint_plant(desc, n, arm) for n in names], pressure_loops=pressure_loops(desc, names),
                    pressure_checks=pressure_checks(desc, names) if arm.pressure_sensor is not None else None)


def pressure_checks(desc: Description, names: list[str]) -> list | None:
    """Per joint of ``names``, the supervisor's pressure-plausibility check of a pair
    (:class:`PressureCheck`, from the *model*'s valves and ``[safety]`` pressure_tolerance and
    pressure_persistence), or None (a motor); None when the model has no gauges."""
    if desc.model.pressure_sensor is None:
        return None
    s = desc.safety
    out = []
    for n in names:
        if desc.model.joint(n).is_motor:
            out.append(None)
            continue
        with located(desc, "safety", "control"):
            out.append(PressureCheck(pma_plant(desc, n, desc.model), s.pressure_tolerance, s.pressure_persistence))
    return out


def pressure_loops(desc: Description, names: list[str]) -> list | None:
    """Per joint of ``names``, the (left, right) :class:`PressureLoop` of a pair, designed from
    the *model*'s valves for ``controllers.pressure_loop.time_constant``, or None (a motor);
    None when the loop is off."""
    pl = desc.controllers.pressure_loop
    if not pl.enabled:
        return None
    out = []
    for n in names:
        j = desc.model.joint(n)
        with located(desc, "controllers.pressure_loop", "control"):
            out.append(None if j.is_motor else tuple(PressureLoop(valve(s.valve), pl.time_constant, desc.control.period)
                                                     for s in (j.left, j.right)))
    return out


def joint_limits(arm: PhysicalArm) -> list[tuple[float, float]]:
    """(min, max) per joint, rad: the motor's from the description; each pair's where a muscle
    reaches zero or maximum contraction (its hard stop), or the narrower ``limits`` given."""
    out = [j.limits if j.is_motor or j.limits is not None else _stroke_limits(arm, j) for j in arm.joints]
    # A URDF's own limits narrow them further.
    for i, (lo, hi) in enumerate(arm.kinematics.urdf_limits):
        out[i] = (max(out[i][0], lo), min(out[i][1], hi))
    return out


def _bare_pair(arm: PhysicalArm, j: PmaJoint) -> AntagonisticJoint:
    """The pair alone (unit inertia, no load): its stroke and pressure range."""
    sides = [PairSide(muscle(s.muscle), s.pulley_radius, s.pre_contraction) for s in (j.left, j.right)]
    return AntagonisticJoint(*sides, arm.pneumatics.bias_pressure, arm.pneumatics.supply_pressure, inertia=1.0)


def _stroke_limits(arm: PhysicalArm, j: PmaJoint) -> tuple[float, float]:
    return tuple(_bare_pair(arm, j).angle_limits)


def nominal_input_gain(desc: Description, joint_name: str, coupled: bool = False) -> float:
    """The joint's nominal input gain ``b`` of the model (rad/s² per Pa, or per V for the
    motor) at the operating pose: with its own inertia for a single-joint plant, and with its
    apparent inertia ``1 / (M⁻¹)_ii`` on the coupled arm (``coupled``), where the other joints
    give way and the joint feels lighter (up to 6× at the elbow of the hanging arm; b0 below
    the true gain destabilises the LESO)."""
    arm = desc.model
    load = joint_loads(desc, arm)[_index(arm, joint_name)]
    felt = load.apparent_inertia if coupled else load.inertia
    if arm.joint(joint_name).is_motor:
        motor = motor_plant(desc, joint_name, arm)
        rotor = motor.reflected_inertia
        return motor.input_gain * (load.inertia + rotor) / (felt + rotor)
    return pma_joint(desc, joint_name, arm).input_gain(0.0) * load.inertia / felt


def _anti_windup(desc: Description) -> dict:
    """``observer_anti_windup=True`` when ``controllers.observer_anti_windup`` is on, else
    nothing: off is the bindings' default, so the arguments (and the runtime's spec) stay the
    paper's."""
    return {"observer_anti_windup": True} if desc.controllers.observer_anti_windup else {}


def spring_compensation(desc: Description, joint_name: str) -> float:
    """``g_s`` (Pa per rad) for a LESO-based controller of ``joint_name``: the model pair's
    stiffness at θ = 0 and ΔP = 0 (central difference of Eq. 2's muscle torque) over its
    torque per pascal, i.e. the ΔP that holds an angle against the pair's own spring, times
    ``controllers.spring_compensation_scale``; 0 for the motor or when
    ``controllers.spring_compensation`` is false (the paper's LESO)."""
    if not desc.controllers.spring_compensation or desc.model.joint(joint_name).is_motor:
        return 0.0
    return desc.controllers.spring_compensation_scale * pair_spring(desc, joint_name)


def pair_spring(desc: Description, joint_name: str) -> float:
    """The model pair's stiffness at θ = 0 and ΔP = 0 (central difference of Eq. 2's muscle
    torque) over its torque per pascal (Pa per rad): the ΔP that holds an angle against the
    pair's own spring; 0 for a motor."""
    if desc.model.joint(joint_name).is_motor:
        return 0.0
    joint = pma_joint(desc, joint_name, desc.model)
    p0, h = joint.bias_pressure, 1e-4
    stiffness = (joint.muscle_torque(-h, p0, p0) - joint.muscle_torque(h, p0, p0)) / (2 * h)
    return stiffness / (joint.input_gain(0.0) * joint.inertia)


def command_limits(desc: Description, joint_name: str) -> tuple[float, float]:
    """The command range ``(lo, hi)`` of the model's joint: the motor's voltage, or the
    pressure differences ΔP that keep both muscles within their pressure range."""
    if desc.model.joint(joint_name).is_motor:
        limit = motor_plant(desc, joint_name, desc.model).voltage_limit
        return -limit, limit
    return pma_joint(desc, joint_name, desc.model).pressure_difference_range


def input_model(desc: Description, joint_name: str) -> tuple[float, float]:
    """The valve lag and delay (s) a LESO assumes for ``joint_name``: :func:`valve_model`, or
    none when ``controllers.observer_input_model`` is false (the paper's LESO)."""
    return valve_model(desc, joint_name) if desc.controllers.observer_input_model else (0.0, 0.0)


def valve_model(desc: Description, joint_name: str) -> tuple[float, float]:
    """The lag and delay (s) between a command and the muscles of ``joint_name`` in the model:
    its valves (the mean of the pair's two, which are usually one type; with
    ``controllers.pressure_loop`` the loop's time constant for the lag), none for a motor."""
    j = desc.model.joint(joint_name)
    if j.is_motor:
        return 0.0, 0.0
    valves = (j.left.valve, j.right.valve)
    if desc.controllers.pressure_loop.enabled:   # the closed pressure loop: its time constant after the delay
        return desc.controllers.pressure_loop.time_constant, sum(v.transport_delay for v in valves) / 2
    return (sum(v.time_constant for v in valves) / 2, sum(v.transport_delay for v in valves) / 2)


def controller_args(desc: Description, kind: str, joint_name: str, coupled: bool = False,
                    joint_gains=None) -> dict:
    """The keyword arguments of ``JointController.<kind>`` for joint ``joint_name`` (see
    :func:`controller`); the runtime's spec carries exactly these."""
    if kind not in CONTROLLERS:
        raise DescriptionError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
    g = desc.controllers.gains[kind][joint_name] if joint_gains is None else joint_gains
    c = desc.controllers
    period = desc.control.period
    lo, hi = command_limits(desc, joint_name)
    nominal = nominal_input_gain(desc, joint_name, coupled)
    motor = desc.model.joint(joint_name).is_motor
    lag, delay = input_model(desc, joint_name)
    if kind == "npsmc":
        return dict(kp=g.kp, kd=g.kd, lambda_h=g.lambda_h, coupling_limit=g.coupling_limit,
                    observer_bandwidth=g.observer_bandwidth, input_gain=c.input_gain_scale(kind, motor) * nominal,
                    period=period, output_min=lo, output_max=hi, input_lag=lag, input_delay=delay,
                    spring_compensation=spring_compensation(desc, joint_name), **_anti_windup(desc))
    if kind == "adrc":
        return dict(closed_loop_bandwidth=g.closed_loop_bandwidth, observer_bandwidth=g.observer_bandwidth,
                    input_gain=c.input_gain_scale(kind, motor) * nominal, period=period, output_min=lo,
                    output_max=hi, input_lag=lag, input_delay=delay,
                    spring_compensation=spring_compensation(desc, joint_name), **_anti_windup(desc))
    kp, kd, ki = g.kp / nominal, g.kd / nominal, g.ki_over_kp * g.kp / nominal
    if kind == "pid":
        return dict(kp=kp, ki=ki, kd=kd, derivative_filter=c.pid_derivative_filter, period=period,
                    output_min=lo, output_max=hi)
    # Kikuuwe's force limit F bounds the coupling both ways: the smaller side's reach.
    return dict(kp=kp, ki=ki, kd=kd, sliding_time_constant=g.sliding_time_constant, force_limit=min(-lo, hi),
                period=period, output_min=lo, output_max=hi)


def controller(desc: Description, kind: str, joint_name: str, coupled: bool = False,
               joint_gains=None) -> JointController:
    """Controller ``kind`` for joint ``joint_name``, designed from the model, its gains from
    the description (or ``joint_gains``, a gains object of the kind, as the tuner proposes).

    ``b0`` is ``input_gain_scale`` × [`nominal_input_gain`]. Every gain is normalised by the
    nominal gain ``b``: PID's and PSMC's pressure (or voltage) gains are ``kp / b``,
    ``kd / b`` and ``ki_over_kp · kp / b``, so with ``kp = K_p / s`` and
    ``kd = (K_d + λ_H) / s`` (``s`` = NPSMC's ``input_gain_scale``) they are NPSMC's linear
    loop while nothing saturates.
    """
    args = controller_args(desc, kind, joint_name, coupled, joint_gains)
    with located(desc, desc.controllers.where.get(f"{kind}.{joint_name}", f"controllers.{kind}")):
        built = getattr(JointController, kind)(**args)
    options = control_options(desc, kind, joint_name)
    if options is None:
        return built
    with located(desc, "controllers.options"):
        return built.with_options(**options)


def control_options(desc: Description, kind: str, joint_name: str) -> dict | None:
    """The keyword arguments of ``JointController.with_options`` for ``kind`` on
    ``joint_name`` from ``[controllers.options]`` (docs/options.md), or None where none
    apply: all off, PID or PSMC (no observer to leave the residual to), or a motor joint
    (the options are muscle-pair and valve models)."""
    o = desc.controllers.options
    if not o.any or kind not in ("npsmc", "adrc") or desc.model.joint(joint_name).is_motor:
        return None
    j = desc.model.joint(joint_name)
    valves = (j.left.valve, j.right.valve)
    out = dict(model=pma_joint(desc, joint_name, desc.model), feedforward=o.feedforward,
               b0_schedule=o.b0_schedule, friction_velocity=o.friction_velocity,
               valve_lag=sum(v.time_constant for v in valves) / 2)
    if o.valve_preview:
        out.update(valve_time_constant=sum(v.time_constant for v in valves) / 2,
                   valve_transport_delay=sum(v.transport_delay for v in valves) / 2, lead_ratio=o.lead_ratio)
    return out


def supervisor(desc: Description, joint_name: str) -> Supervisor:
    """The safety supervisor of joint ``joint_name`` from ``[safety]``: part of the control
    software, so built on the model (its pressure caps, ΔP range, P0, voltage limit and joint
    limits, see :func:`joint_limits`), as the controllers are."""
    s = desc.safety
    i = _index(desc.model, joint_name)
    j = desc.model.joint(joint_name)
    # The stop's valve model: the model's valve lag (the pair's two valves' mean).
    lag = (j.left.valve.time_constant + j.right.valve.time_constant) / 2 if s.stop_from_valve_model and not j.is_motor else None
    with located(desc, "safety", "control"):
        return Supervisor(joint_plant(desc, joint_name, desc.model), tuple(joint_limits(desc.model)[i]), valve_lag=lag,
                          velocity_limit=s.velocity_limit, angle_margin=s.angle_margin,
                          pressure_slew_rate=s.pressure_slew_rate, voltage_slew_rate=s.voltage_slew_rate,
                          watchdog_timeout=s.watchdog_factor * desc.control.period, action=s.action,
                          vent_rate=s.vent_rate, safe_pressure=s.safe_pressure, soft_start_time=s.soft_start_time,
                          jump_limit=s.jump_limit, frozen_periods=s.frozen_periods,
                          frozen_velocity=s.frozen_velocity, hold_periods=s.hold_periods,
                          encoder_range=s.encoder_range, contact=contact_reaction(desc),
                          consistency=consistency_monitor(desc, joint_name), controlled_stop=s.controlled_stop_time)


def consistency_monitor(desc: Description, joint_name: str) -> tuple[float, ...] | None:
    """``[safety] consistency_*`` as the core's monitor of joint ``joint_name`` (the model's
    input gain b at the reference pose in the arm, :func:`nominal_input_gain`, rad/s² per Pa or
    V; threshold, a fraction of b U; persistence s; baseline time constant s; the supervisor's
    observer's bandwidth rad/s; the model's valve lag and delay s, :func:`valve_model`; the
    model's spring, b times :func:`pair_spring`, rad/s² per rad; its damping, a motor's
    back-EMF and viscous friction over the apparent inertia, ``b (N k_t + c_v R / (N k_t))``,
    1/s), or None when off."""
    s = desc.safety
    if not s.consistency_monitor:
        return None
    b = float(nominal_input_gain(desc, joint_name, coupled=True))
    j = desc.model.joint(joint_name)
    nk = j.gear_ratio * j.torque_constant if j.is_motor else 0.0
    damping = b * (nk + j.viscous_friction * j.resistance / nk) if j.is_motor else 0.0
    return (b, s.consistency_threshold, s.consistency_persistence, s.consistency_time_constant,
            s.consistency_bandwidth, *valve_model(desc, joint_name), b * pair_spring(desc, joint_name), damping)


def contact_reaction(desc: Description) -> tuple[float, float, float, float, float, float] | None:
    """``[safety] contact_*`` as the core's contact reaction (error threshold rad,
    persistence s, still band rad, lead rad, rejoin rate rad/s, release time s), or None when
    off."""
    s = desc.safety
    if not s.contact_reaction:
        return None
    return (s.contact_error_threshold, s.contact_persistence, s.contact_still_band,
            s.contact_lead, s.contact_rejoin_rate, s.contact_release_time)


def supervisors(desc: Description) -> list[Supervisor]:
    """Every joint's :func:`supervisor`, in joint order."""
    return [supervisor(desc, n) for n in desc.names]


def check_arm(desc: Description, arm: PhysicalArm, label: str) -> None:
    """Builds every Rust model of ``arm`` once, so that a bad value fails here, located;
    checks the joints' given limits against the muscle stroke and that every valve reaches
    the pressures its muscle may see."""
    plant = arm is desc.plant

    def key_of(key: str) -> str:
        """``key``, or its ``[plant]`` override when this is the plant and it has one."""
        return f"plant.{key}" if plant and f"plant.{key}" in desc.layers.sources else key

    for name, v in arm.canonical["valves"].items():   # every valve type, used or not
        with located(desc, f"valves.{name}", "valve", plant=plant):
            valve(ValveType(name, **v))
    for j in arm.joints:   # the motors' own ranges before anything computes with them
        if j.is_motor:
            e = arm.encoder
            with located(desc, j.where, "friction", "encoder", "control", plant=plant):
                MotorJointPlant(1.0, j.gear_ratio, j.torque_constant, j.resistance, j.rotor_inertia, j.voltage_limit,
                                e.counts_per_revolution, e.noise_std, desc.control.period, desc.control.substeps,
                                coulomb_friction=j.coulomb_friction, viscous_friction=j.viscous_friction)
    for j in arm.joints:
        if j.is_motor:
            continue
        for side in (j.left, j.right):   # P0 must leave each muscle room to rise
            if side.muscle.max_pressure <= arm.pneumatics.bias_pressure:
                key = f"muscles.{side.muscle.name}.max_pressure"
                raise _error(desc.layers, key_of(key),
                             side.muscle.max_pressure, f"must exceed the bias pressure P0 = "
                             f"{arm.pneumatics.bias_pressure:g} Pa of the pair of joint {j.name!r} ({label})")
        pair = _pma_joint(desc, arm, j, _UNIT)
        for side, e0 in zip((j.left, j.right), (s.pre_contraction for s in (j.left, j.right))):
            if muscle(side.muscle).pressure_gain(e0) <= 0.0:   # pressure must pull, or Eq. 3's b is not > 0
                form = "sarosi" if side.muscle.sarosi is not None else "coefficients"
                law = side.muscle.sarosi or side.muscle.coefficients
                raise _error(desc.layers, key_of(f"muscles.{side.muscle.name}.{form}"), list(law),
                             f"its force law gives no force per pascal at joint {j.name!r}'s pre-contraction "
                             f"{e0:g}: check its coefficients ({label})")
        lo, hi = pair.angle_limits
        if hi - lo < 1e-6:
            own = [k for k in (f"{j.where}.left.pre_contraction", f"{j.where}.right.pre_contraction",
                               f"{j.where}.pre_contraction") if k in desc.layers.sources]
            raise _error(desc.layers, key_of(own[0] if own else "pneumatics.pre_contraction"), j.left.pre_contraction,
                         f"joint {j.name!r} has no range: with its pre-contraction and stroke the muscles "
                         f"reach only [{lo:g}, {hi:g}] rad ({label})")
        for side, cap in zip((j.left, j.right), pair.pressure_caps):
            if side.valve.full_scale_pressure < cap:
                tables = ([f"valves.{side.valve.name}"] if side.valve.name != "default" else []) + ["valve"]
                keys = [f"{p}{t}.full_scale_pressure" for t in tables for p in (("plant.", "") if plant else ("",))]
                key = next((k for k in keys if k in desc.layers.sources), keys[-1])
                raise _error(desc.layers, key, side.valve.full_scale_pressure,
                             f"the valves of joint {j.name!r} must reach their muscles' pressure cap {cap:g} Pa "
                             f"(the supply or the muscle's max_pressure) ({label})")
    with located(desc, "control", plant=plant):
        arm_plant(desc, arm)
    for j, (lo, hi) in zip(arm.joints, joint_limits(arm)):
        if lo > hi:
            raise _error(desc.layers, "kinematics.urdf", str(arm.kinematics.urdf),
                         f"its limits of joint {j.name!r} leave nothing of the description's ({label})")
    for j in arm.joints:
        if j.is_motor or j.limits is None:
            continue
        lo, hi = _stroke_limits(arm, j)
        if j.limits[0] < lo - 1e-12 or j.limits[1] > hi + 1e-12:
            raise _error(desc.layers, key_of(f"{j.where}.limits"), list(j.limits),
                         f"the muscle stroke only reaches [{lo:.4f}, {hi:.4f}] rad ({label})")


def check(desc: Description) -> None:
    """Builds both arms, every controller and supervisor of the model; checks the experiments' angles
    against the joint limits."""
    check_arm(desc, desc.model, "model")
    check_arm(desc, desc.plant, "plant")
    supervisors(desc)
    for kind in CONTROLLERS:
        for name in desc.names:
            controller(desc, kind, name)
    limits = dict(zip(desc.names, joint_limits(desc.model)))
    sp = desc.experiments.setpoint
    lo, hi = limits[sp.joint] if sp.joint is not None else (-math.inf, math.inf)
    for key in ("high", "low"):
        v = getattr(sp, key)
        if not lo <= v <= hi:
            raise _error(desc.layers, f"experiments.setpoint.{key}", v,
                         f"outside joint {sp.joint!r}'s limits [{lo:.4f}, {hi:.4f}] rad")
    plant_ops = "plant.dynamics.operating_angles" if "plant.dynamics.operating_angles" in desc.layers.sources \
        else "dynamics.operating_angles"
    for key, angles in (("experiments.tracking.start_angles", desc.experiments.tracking.start_angles),
                        ("dynamics.operating_angles", desc.model.operating_angles),
                        (plant_ops, desc.plant.operating_angles)):
        for (name, (lo, hi)), v in zip(limits.items(), angles):
            if not lo <= v <= hi:
                raise _error(desc.layers, key, list(angles),
                             f"joint {name!r} angle {v:.4f} rad is outside its limits [{lo:.4f}, {hi:.4f}]")
