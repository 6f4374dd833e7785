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


def controller(desc: Description, kind: str, joint_name: str, coupled: bool = False) -> JointController:
    """Controller ``kind`` for joint ``joint_name``, its gains from the description.

    ``b0`` is the joint's nominal input gain at the operating pose: with the joint's own
    inertia for a single-joint plant, and with its apparent inertia ``1 / (M⁻¹)_ii`` on the
    coupled arm (``coupled``), where the other joints give way and the joint feels lighter
    (up to 6× at the elbow of the hanging arm; b0 below the true gain destabilises the LESO).

    PID and PSMC get NPSMC's proportional-derivative gains in pressure units,
    ``kp = K_p / b0`` and ``kd = (K_d + λ_H) / b0``, so that all three are the same linear
    loop while nothing saturates.
    """
    if kind not in CONTROLLERS:
        raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
    c = desc["controllers"]
    period = desc["control"]["period"]
    load = joint_load(desc, joint_name)
    if is_motor(desc, joint_name):
        motor = motor_plant(desc, joint_name)
        rotor = motor.reflected_inertia
        limit = motor.voltage_limit
        felt = load.apparent_inertia if coupled else load.inertia
        nominal = motor.input_gain * (load.inertia + rotor) / (felt + rotor)
        scale = c["motor"]["input_gain_scale"]
    else:
        joint = pma_joint(desc, joint_name)
        limit = joint.max_pressure_difference
        nominal = joint.input_gain(0.0) * load.inertia / (load.apparent_inertia if coupled else load.inertia)
        scale = c["npsmc"]["input_gain_scale"]
    n = c["npsmc"]
    b0 = scale * nominal
    kp = n["kp"] / b0
    kd = (n["kd"] + n["lambda_h"]) / b0
    ki = c["pid"]["ki_over_kp"] * kp
    lag, delay = input_model(desc, joint_name)
    if kind == "npsmc":
        return JointController.npsmc(n["kp"], n["kd"], n["lambda_h"], n["coupling_limit"],
                                     n["observer_bandwidth"], b0, period, -limit, limit,
                                     input_lag=lag, input_delay=delay)
    if kind == "pid":
        return JointController.pid(kp, ki, kd, c["pid"]["derivative_filter"], period, -limit, limit)
    if kind == "psmc":
        return JointController.psmc(kp, ki, kd, c["psmc"]["sliding_time_constant"], limit,
                                    period, -limit, limit)
    a = c["adrc"]
    adrc_scale = c["motor"]["input_gain_scale"] if is_motor(desc, joint_name) else a["input_gain_scale"]
    return JointController.adrc(a["closed_loop_bandwidth"], a["observer_bandwidth"],
                                adrc_scale * nominal, period, -limit, limit,
                                input_lag=lag, input_delay=delay)


def input_model(desc: Description, joint_name: str) -> tuple[float, float]:
    """The valve lag and delay (s) a LESO assumes for ``joint_name``: the datasheet values of
    ``[valve]``, or none when ``controllers.observer_input_model`` is false (the paper's LESO)."""
    if not desc["controllers"]["observer_input_model"] or is_motor(desc, joint_name):
        return 0.0, 0.0
    v = desc["valve"]
    return v["time_constant_" + desc["joints"][joint_name]["valve_time_constant"]], v["transport_delay"]
