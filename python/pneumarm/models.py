"""Build the Rust models of one joint from a robot description.

The decoupled joint model (Eq. 2) needs each joint's inertia ``J`` and gravity torque
amplitude ``G = (M + m/2) g L``. They are computed here from the link masses and lengths of
the description, treating each link as a uniform rod and the wrist, payload and more distal
links as point masses at the link's end, with the arm stretched out (the worst case).
"""

from __future__ import annotations

from dataclasses import dataclass

from pneumarm._core import AntagonisticJoint, JointController, Muscle, PmaJointPlant
from pneumarm.description import Description

CONTROLLERS = ("npsmc", "pid", "psmc", "adrc")


@dataclass(frozen=True)
class JointLoad:
    """Inertia (kg m²) and gravity torque amplitude (N m) about one joint."""

    inertia: float
    gravity_torque: float


def joint_load(desc: Description, name: str) -> JointLoad:
    """Load on the shoulder, elbow or wrist joint of the stretched-out arm."""
    k, m = desc["kinematics"], desc["links"]
    g = m["gravity"]
    tip = m["wrist_mass"] + m["payload_mass"]
    if name == "elbow":
        length = k["d4"]
        inertia = m["forearm_mass"] * length**2 / 3 + tip * length**2
        moment = m["forearm_mass"] * length / 2 + tip * length
    elif name == "shoulder":
        a2, d4 = k["a2"], k["d4"]
        inertia = (m["upper_arm_mass"] * a2**2 / 3
                   + m["forearm_mass"] * ((a2 + d4 / 2) ** 2 + d4**2 / 12)
                   + tip * (a2 + d4) ** 2)
        moment = m["upper_arm_mass"] * a2 / 2 + m["forearm_mass"] * (a2 + d4 / 2) + tip * (a2 + d4)
    elif name == "wrist":
        length = m["wrist_length"]
        inertia = m["wrist_mass"] * length**2 / 3 + m["payload_mass"] * length**2
        moment = m["wrist_mass"] * length / 2 + m["payload_mass"] * length
    else:
        raise ValueError(f"unknown joint {name!r}: expected shoulder, elbow or wrist")
    return JointLoad(inertia, g * moment)


def pma_joint(desc: Description, name: str) -> AntagonisticJoint:
    """The antagonistic joint ``name`` with its muscles, pulley and load."""
    spec = desc["joints"].get(name)
    if spec is None:
        raise ValueError(f"unknown joint {name!r}: expected one of {sorted(desc['joints'])}")
    muscle_spec = desc["muscles"][spec["muscle"]]
    muscle = Muscle.festo_mas20(muscle_spec["nominal_length"])
    pn, fr = desc["pneumatics"], desc["friction"]
    load = joint_load(desc, name)
    return AntagonisticJoint(
        muscle,
        pulley_radius=spec["pulley_radius"],
        pre_contraction=pn["pre_contraction"],
        bias_pressure=pn["bias_pressure"],
        supply_pressure=pn["supply_pressure"],
        inertia=load.inertia,
        gravity_torque=load.gravity_torque,
        gravity_angle=spec.get("gravity_angle", 0.0),
        coulomb_friction=fr["coulomb"],
        viscous_friction=fr["viscous"],
    )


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


def controller(desc: Description, kind: str, joint_name: str) -> JointController:
    """Controller ``kind`` for joint ``joint_name``, its gains from the description.

    PID and PSMC get NPSMC's proportional-derivative gains in pressure units,
    ``kp = K_p / b0`` and ``kd = (K_d + λ_H) / b0``, so that all three are the same linear
    loop while nothing saturates.
    """
    if kind not in CONTROLLERS:
        raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
    joint = pma_joint(desc, joint_name)
    c = desc["controllers"]
    period = desc["control"]["period"]
    limit = joint.max_pressure_difference
    nominal = joint.input_gain(0.0)
    n = c["npsmc"]
    b0 = n["input_gain_scale"] * nominal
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
    return JointController.adrc(a["closed_loop_bandwidth"], a["observer_bandwidth"],
                                a["input_gain_scale"] * nominal, period, -limit, limit,
                                input_lag=lag, input_delay=delay)


def input_model(desc: Description, joint_name: str) -> tuple[float, float]:
    """The valve lag and delay (s) a LESO assumes for ``joint_name``: the datasheet values of
    ``[valve]``, or none when ``controllers.observer_input_model`` is false (the paper's LESO)."""
    if not desc["controllers"]["observer_input_model"]:
        return 0.0, 0.0
    v = desc["valve"]
    return v["time_constant_" + desc["joints"][joint_name]["valve_time_constant"]], v["transport_delay"]
