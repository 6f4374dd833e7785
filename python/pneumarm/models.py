"""Build the Rust models of the joints, the arm and its controllers from a robot description.

The decoupled joint model (Eq. 2) needs each joint's inertia ``J`` and gravity torque
amplitude ``G = (M + m/2) g L``. They come from MuJoCo's model of the same solids at the
operating pose (``links.operating_angles``), so that the decoupled model, the controllers'
``b0`` and the MuJoCo plant agree there; away from it the MuJoCo plant's true,
configuration-dependent values differ, as a real arm's do.

>>> from pneumarm.description import load
>>> [round(math.degrees(hi), 1) for lo, hi in joint_limits(load())]
[180.0, 107.4, 71.6, 71.6, 107.4, 107.4]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pneumarm._core import (AntagonisticJoint, ArmPlant, JointController, MotorJointPlant, Muscle,
                            PmaJointPlant)
from pneumarm.description import Description

CONTROLLERS = ("npsmc", "pid", "psmc", "adrc")
JOINT_NAMES = ("base", "shoulder", "elbow", "forearm", "wrist", "hand")


@dataclass(frozen=True)
class JointLoad:
    """Inertia (kg m²), gravity torque amplitude G (N m) and phase φ (rad) about one joint:
    gravity is ``-G sin(θ + φ)``. ``apparent_inertia`` is ``1 / (M⁻¹)_ii``, the inertia the
    joint feels when the other joints are free to move (the smallest it can feel)."""

    inertia: float
    gravity_torque: float
    gravity_angle: float
    apparent_inertia: float | None = None


def joint_load(desc: Description, name: str) -> JointLoad:
    """Inertia and gravity of joint ``name`` (one of ``JOINT_NAMES``) for the decoupled model,
    taken from MuJoCo's model of the exported arm at ``links.operating_angles``: the diagonal
    of the mass matrix (without the motor's armature, which the motor model adds), and the
    amplitude of the gravity torque as that joint alone turns."""
    return _loads(desc)[JOINT_NAMES.index(_known(name))]


def _known(name: str) -> str:
    if name not in JOINT_NAMES:
        raise ValueError(f"unknown joint {name!r}: expected one of {', '.join(JOINT_NAMES)}")
    return name


def _loads(desc: Description) -> list[JointLoad]:
    import mujoco

    from pneumarm.export import mjcf
    key = mjcf(desc)
    if key not in _LOADS:
        model = mujoco.MjModel.from_xml_string(key)
        data = mujoco.MjData(model)
        q_ref = np.array(desc["links"]["operating_angles"], dtype=float)
        out = []
        for i in range(6):
            data.qpos[:] = q_ref
            mujoco.mj_forward(model, data)
            full = np.zeros((6, 6))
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
    return _LOADS[key]


_LOADS: dict[str, list[JointLoad]] = {}


def pma_joint(desc: Description, name: str) -> AntagonisticJoint:
    """The antagonistic joint ``name`` with its muscles, pulley and load."""
    return _pma_joint(desc, name, joint_load(desc, _pma_name(desc, name)))


def _pma_name(desc: Description, name: str) -> str:
    spec = desc["joints"].get(name)
    if spec is None or spec.get("actuator") == "motor":
        pma = [n for n, j in desc["joints"].items() if j.get("actuator") != "motor"]
        raise ValueError(f"unknown PMA joint {name!r}: expected one of {', '.join(pma)}")
    return name


def _pma_joint(desc: Description, name: str, load: JointLoad) -> AntagonisticJoint:
    spec = desc["joints"][_pma_name(desc, name)]
    muscle_spec = desc["muscles"][spec["muscle"]]
    muscle = Muscle.festo_mas20(muscle_spec["nominal_length"])
    pn, fr = desc["pneumatics"], desc["friction"]
    return AntagonisticJoint(
        muscle,
        pulley_radius=spec["pulley_radius"],
        pre_contraction=pn["pre_contraction"],
        bias_pressure=pn["bias_pressure"],
        supply_pressure=pn["supply_pressure"],
        inertia=load.inertia,
        gravity_torque=load.gravity_torque,
        gravity_angle=load.gravity_angle,
        coulomb_friction=fr["coulomb"],
        viscous_friction=fr["viscous"],
        hysteresis_half_width=desc["hysteresis"]["half_width"],
        hysteresis_stroke=desc["hysteresis"]["stroke"],
    )


def motor_plant(desc: Description, name: str = "base") -> MotorJointPlant:
    """The motor joint ``name`` with its encoder, sampled at the control period."""
    spec, e, c, fr = desc["joints"][name], desc["encoder"], desc["control"], desc["friction"]
    load = joint_load(desc, name)
    return MotorJointPlant(
        load.inertia, spec["gear_ratio"], spec["torque_constant"], spec["resistance"],
        spec["rotor_inertia"], spec["voltage_limit"], e["counts_per_revolution"], e["noise_std"],
        c["period"], c["substeps"], gravity_torque=load.gravity_torque, gravity_angle=load.gravity_angle,
        coulomb_friction=fr["coulomb"], viscous_friction=fr["viscous"])


def is_motor(desc: Description, name: str) -> bool:
    """Whether joint ``name`` is driven by a motor (else by a PMA pair)."""
    return desc["joints"][name].get("actuator") == "motor"


def joint_plant(desc: Description, name: str) -> PmaJointPlant | MotorJointPlant:
    """Joint ``name``'s plant: the motor or the PMA pair with its valves and encoder."""
    return motor_plant(desc, name) if is_motor(desc, name) else pma_plant(desc, name)


def arm_plant(desc: Description) -> ArmPlant:
    """The six joint plants of the arm, in joint order (the decoupled model)."""
    return ArmPlant([joint_plant(desc, n) for n in JOINT_NAMES])


def joint_limits(desc: Description) -> list[tuple[float, float]]:
    """(min, max) per joint, rad: the motor's from the description, each PMA joint's where a
    muscle reaches zero or maximum contraction (its hard stop)."""
    out = []
    for n in JOINT_NAMES:
        if is_motor(desc, n):
            lo, hi = desc["joints"][n]["limits"]
            out.append((float(lo), float(hi)))
        else:
            lim = _pma_joint(desc, n, JointLoad(1.0, 0.0, 0.0)).angle_limit  # stroke only
            out.append((-lim, lim))
    return out


def pma_plant(desc: Description, name: str) -> PmaJointPlant:
    """Joint ``name`` with its two valves and encoder, sampled at the control period."""
    v, e, c = desc["valve"], desc["encoder"], desc["control"]
    lag = v["time_constant_" + desc["joints"][name]["valve_time_constant"]]
    return PmaJointPlant(
        pma_joint(desc, name),
        full_scale_pressure=v["full_scale_pressure"],
        max_voltage=v["max_voltage"],
        valve_time_constant=lag,
        transport_delay=v["transport_delay"],
        counts_per_revolution=e["counts_per_revolution"],
        noise_std=e["noise_std"],
        period=c["period"],
        substeps=c["substeps"],
    )


def gains(desc: Description, kind: str, joint_name: str) -> dict[str, float]:
    """Controller ``kind``'s gains for ``joint_name``: its table ``controllers.<kind>.gains``."""
    if kind not in CONTROLLERS:
        raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
    table = desc["controllers"][kind]["gains"]
    if joint_name not in table:
        raise ValueError(f"controllers.{kind}.gains has no entry for joint {joint_name!r}")
    return dict(table[joint_name])


def nominal_input_gain(desc: Description, joint_name: str, coupled: bool = False) -> float:
    """The joint's nominal input gain ``b`` (rad/s² per Pa, or per V for the motor) at the
    operating pose: with its own inertia for a single-joint plant, and with its apparent
    inertia ``1 / (M⁻¹)_ii`` on the coupled arm (``coupled``), where the other joints give
    way and the joint feels lighter (up to 6× at the elbow of the hanging arm; b0 below the
    true gain destabilises the LESO)."""
    load = joint_load(desc, joint_name)
    felt = load.apparent_inertia if coupled else load.inertia
    if is_motor(desc, joint_name):
        motor = motor_plant(desc, joint_name)
        rotor = motor.reflected_inertia
        return motor.input_gain * (load.inertia + rotor) / (felt + rotor)
    return pma_joint(desc, joint_name).input_gain(0.0) * load.inertia / felt


def spring_compensation(desc: Description, joint_name: str) -> float:
    """``g_s`` (Pa per rad) for a LESO-based controller of ``joint_name``: the muscle pair's
    stiffness at θ = 0 and ΔP = 0 (central difference of Eq. 2's muscle torque) over its
    torque per pascal, i.e. the ΔP that holds an angle against the pair's own spring; 0 for
    the motor or when ``controllers.spring_compensation`` is false (the paper's LESO)."""
    if not desc["controllers"]["spring_compensation"] or is_motor(desc, joint_name):
        return 0.0
    joint = pma_joint(desc, joint_name)
    p0, h = joint.bias_pressure, 1e-4
    stiffness = (joint.muscle_torque(-h, p0, p0) - joint.muscle_torque(h, p0, p0)) / (2 * h)
    return stiffness / (joint.input_gain(0.0) * joint.inertia)


def command_limit(desc: Description, joint_name: str) -> float:
    """The largest command magnitude: the motor's voltage or the pair's pressure difference."""
    if is_motor(desc, joint_name):
        return motor_plant(desc, joint_name).voltage_limit
    return pma_joint(desc, joint_name).max_pressure_difference


def controller(desc: Description, kind: str, joint_name: str, coupled: bool = False,
               joint_gains: dict[str, float] | None = None) -> JointController:
    """Controller ``kind`` for joint ``joint_name``, its gains from the description (or
    ``joint_gains``, the same keys, as the tuner proposes them).

    ``b0`` is ``input_gain_scale`` × [`nominal_input_gain`]. Every gain is normalised by the
    nominal gain ``b``: PID's and PSMC's pressure (or voltage) gains are ``kp / b``,
    ``kd / b`` and ``ki_over_kp · kp / b``, so with ``kp = K_p / s`` and
    ``kd = (K_d + λ_H) / s`` (``s`` = NPSMC's ``input_gain_scale``) they are NPSMC's linear
    loop while nothing saturates.
    """
    g = gains(desc, kind, joint_name) if joint_gains is None else joint_gains
    c = desc["controllers"]
    period = desc["control"]["period"]
    limit = command_limit(desc, joint_name)
    nominal = nominal_input_gain(desc, joint_name, coupled)
    motor = is_motor(desc, joint_name)
    lag, delay = input_model(desc, joint_name)
    if kind == "npsmc":
        b0 = (c["motor"] if motor else c["npsmc"])["input_gain_scale"] * nominal
        return JointController.npsmc(g["kp"], g["kd"], g["lambda_h"], g["coupling_limit"],
                                     g["observer_bandwidth"], b0, period, -limit, limit,
                                     input_lag=lag, input_delay=delay,
                                     spring_compensation=spring_compensation(desc, joint_name))
    if kind == "adrc":
        b0 = (c["motor"] if motor else c["adrc"])["input_gain_scale"] * nominal
        return JointController.adrc(g["closed_loop_bandwidth"], g["observer_bandwidth"], b0, period,
                                    -limit, limit, input_lag=lag, input_delay=delay,
                                    spring_compensation=spring_compensation(desc, joint_name))
    kp, kd, ki = g["kp"] / nominal, g["kd"] / nominal, g["ki_over_kp"] * g["kp"] / nominal
    if kind == "pid":
        return JointController.pid(kp, ki, kd, c["pid"]["derivative_filter"], period, -limit, limit)
    return JointController.psmc(kp, ki, kd, g["sliding_time_constant"], limit, period, -limit, limit)


def input_model(desc: Description, joint_name: str) -> tuple[float, float]:
    """The valve lag and delay (s) a LESO assumes for ``joint_name``: the datasheet values of
    ``[valve]``, or none when ``controllers.observer_input_model`` is false (the paper's LESO)."""
    if not desc["controllers"]["observer_input_model"] or is_motor(desc, joint_name):
        return 0.0, 0.0
    v = desc["valve"]
    return v["time_constant_" + desc["joints"][joint_name]["valve_time_constant"]], v["transport_delay"]
