"""What models.py builds from the description, against the written-out laws: the muscle's
force scale, the coupled arm's gain, the controllers' switches and limits."""

import dataclasses
import math

import numpy as np
import pytest

from pneumarm import models

EPS = np.array([0.0, 0.03, 0.07, 0.1])
P = np.array([3.0e5, 4.5e5, 6.0e5])


def test_force_scale_multiplies_eq1_with_si_coefficients(desc):
    base = desc.model.joint("elbow").left.muscle
    k11, k21, k31, mu, k12, k22, k32 = 3.0e-3, 5.0e-3, -5.0e-4, -10.0, -250.0, 300.0, -10.0
    scaled = dataclasses.replace(base, sarosi=None, coefficients=(k11, k21, k31, mu, k12, k22, k32), force_scale=1.5)
    m = models.muscle(scaled)
    for e in EPS:
        for p in P:   # Eq. 1: F = (k11 - k21 ε + k31 e^{με}) P + k12 - k22 ε + k32 e^{με}, times the scale
            x = math.exp(mu * e)
            want = 1.5 * ((k11 - k21 * e + k31 * x) * p + k12 - k22 * e + k32 * x)
            assert m.force(e, p) == pytest.approx(want, rel=1e-12)


def test_force_scale_multiplies_sarosis_published_form(desc):
    base = desc.model.joint("elbow").left.muscle
    a, b, c, d, e_, f = base.sarosi
    m = models.muscle(dataclasses.replace(base, force_scale=0.8))
    for e in EPS:
        for p in P:   # Sárosi: F = (a p + b) e^{c κ} + d p κ + e p + f, p in bar, κ in percent
            pb, k = p / 1e5, 100 * e
            want = 0.8 * ((a * pb + b) * math.exp(c * k) + d * pb * k + e_ * pb + f)
            assert m.force(e, p) == pytest.approx(max(want, 0.0), rel=1e-9)


def test_each_joints_gravity_is_mujocos_at_any_angle(desc):
    """G and φ come from two angles; -G sin(θ + φ) must then be MuJoCo's gravity torque at every
    other angle of that joint too (zero velocity, the others at the operating pose)."""
    import mujoco

    from pneumarm.export import mjcf
    model = mujoco.MjModel.from_xml_string(mjcf(desc, desc.model))
    data = mujoco.MjData(model)
    q0 = models.operating_angles(desc, desc.model)
    loads = models.joint_loads(desc, desc.model)
    assert max(load.gravity_torque for load in loads) > 1.0
    for i, load in enumerate(loads):
        for angle in (-0.9, -0.3, 0.4, 1.2):
            data.qpos[:] = q0
            data.qpos[i] = angle
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            assert -load.gravity_torque * math.sin(angle + load.gravity_angle) == pytest.approx(
                -data.qfrc_bias[i], abs=1e-9 * max(1.0, load.gravity_torque))


def test_loads_follow_the_description_they_are_asked_for_after_others_are_cached(desc):
    """Loads are cached per arm object; a perturbed plant asked after the nominal one (and the
    nominal one again) gets its own arm's gravity, which MuJoCo gives for that arm's MJCF."""
    import mujoco

    from pneumarm.description import perturbed
    from pneumarm.export import mjcf
    heavy = perturbed(desc, {"payload.mass": 3.0})
    for d, arm in ((desc, desc.plant), (heavy, heavy.plant), (desc, desc.plant), (heavy, heavy.model)):
        model = mujoco.MjModel.from_xml_string(mjcf(d, arm))
        data = mujoco.MjData(model)
        loads = models.joint_loads(d, arm)
        i = len(loads) - 1
        data.qpos[:] = models.operating_angles(d, arm)
        for angle in (0.0, math.pi / 2):
            data.qpos[i] = angle
            mujoco.mj_forward(model, data)
            assert -loads[i].gravity_torque * math.sin(angle + loads[i].gravity_angle) == pytest.approx(
                -data.qfrc_bias[i], abs=1e-12)
    # Joint 6's axis carries no gravity torque at the operating angles (both arms give round-off,
    # ~1e-17, whose order flips with the last bit of the link frames): the payload's own weight
    # is checked on joint 5, which it loads (0.16 -> 0.47 N m with 3 kg).
    assert models.joint_loads(heavy, heavy.plant)[-2].gravity_torque > 2 * models.joint_loads(desc, desc.plant)[-2].gravity_torque


def test_the_coupled_gain_uses_the_apparent_inertia(desc):
    for name, load in zip(desc.names, models.joint_loads(desc, desc.model)):
        assert 0 < load.apparent_inertia <= load.inertia * (1 + 1e-12)   # 1/(M⁻¹)_ii ≤ M_ii for an SPD M
        if not desc.model.joint(name).is_motor:
            ratio = models.nominal_input_gain(desc, name, coupled=True) / models.nominal_input_gain(desc, name)
            assert ratio == pytest.approx(load.inertia / load.apparent_inertia, rel=1e-12)


def test_the_spring_compensation_holds_an_angle_against_the_pairs_spring(desc):
    for name in desc.names:
        if desc.model.joint(name).is_motor:
            assert models.spring_compensation(desc, name) == 0.0
            continue
        joint = models.pma_joint(desc, name, desc.model)
        p0, theta = joint.bias_pressure, 0.01
        g = models.spring_compensation(desc, name)
        spring = joint.muscle_torque(theta, p0, p0)
        held = joint.muscle_torque(theta, p0 + g * theta, p0 - g * theta)
        assert g > 0 and spring < 0   # the pair's own spring pulls back; pressure holds it
        assert abs(held) < 0.05 * abs(spring)


def test_the_controllers_switches_are_obeyed(desc):
    from pneumarm.description import apply_overrides
    pma = [n for n in desc.names if not desc.model.joint(n).is_motor]
    # reference_arm.toml: the shoulder's valves are [valves.long] (lag 0.05 s), the others
    # defaults.toml's [valve] (0.03 s); every delay 0.005 s. One elbow side on a long valve:
    # the LESO assumes the mean of the two.
    mixed = apply_overrides(desc, ['joints.elbow.left.valve="long"'])
    want = {"shoulder": (0.05, 0.005), "elbow": (0.04, 0.005)}
    assert all(models.input_model(mixed, n) == pytest.approx(want.get(n, (0.03, 0.005)), rel=1e-12) for n in pma)
    off = apply_overrides(desc, ["controllers.observer_input_model=false", "controllers.spring_compensation=false"])
    assert all(models.input_model(off, n) == (0.0, 0.0) and models.spring_compensation(off, n) == 0.0 for n in pma)


def test_pid_gains_are_the_description_gains_over_the_nominal_gain(desc):
    """models.controller's docstring: PID's gains are kp / b and ki_over_kp · kp / b. Under a
    constant error e the law gives u₁ = kp e + ki T e, then u₂ = kp e + 2 ki T e (backward Euler,
    no derivative of a constant error once primed)."""
    period = desc.control.period
    for name in ("shoulder", "elbow"):
        g = desc.controllers.gains["pid"][name]
        b = models.nominal_input_gain(desc, name)
        assert g.ki_over_kp > 0
        c = models.controller(desc, "pid", name)
        e = 1e-4
        u1, u2 = c.step(e, 0.0), c.step(e, 0.0)
        ki = (u2 - u1) / (period * e)
        assert ki == pytest.approx(g.ki_over_kp * g.kp / b, rel=1e-6)
        assert (u1 - ki * period * e) / e == pytest.approx(g.kp / b, rel=1e-6)


def test_a_urdfs_limits_narrow_the_joints_and_never_widen_them(tmp_path, desc):
    import xml.etree.ElementTree as ET

    from pneumarm import export
    from pneumarm.description import load
    stroke = dict(zip(desc.names, models.joint_limits(desc.model)))
    robot = ET.fromstring(export.urdf(desc, desc.model))
    for joint in robot.iter("joint"):
        limit = joint.find("limit")
        if joint.get("name") == "elbow":
            limit.set("lower", "-0.5")
            limit.set("upper", "0.8")   # the reference arm's poses have the elbow at 0.698 rad
        elif joint.get("name") == "hand" and limit is not None:
            limit.set("lower", "-3.0")
            limit.set("upper", "3.0")
    (tmp_path / "arm.urdf").write_text(ET.tostring(robot, encoding="unicode"))
    cfg = tmp_path / "urdf.toml"
    cfg.write_text('[kinematics]\nconvention = "urdf"\nurdf = "arm.urdf"\n[tool]\nposition = [0.0, 0.0, 0.0]\n')
    d = load(cfg)
    limits = dict(zip(d.names, models.joint_limits(d.model)))
    assert limits["elbow"] == pytest.approx((-0.5, 0.8), abs=1e-12)
    assert limits["hand"] == pytest.approx(stroke["hand"], abs=1e-12)


@pytest.mark.parametrize("limits", ["[-0.5, 5.0]", "[-5.0, 0.5]"])
def test_limits_past_the_muscle_stroke_are_refused(limits):
    from pneumarm.description import DescriptionError, load
    with pytest.raises(DescriptionError, match=r"\[joints.elbow\] limits = .*the muscle stroke only reaches"):
        load(overrides=[f"joints.elbow.limits={limits}"])


def test_the_inertias_are_pinocchios_and_the_apparent_one_leaves_out_the_joints_own_armature(desc):
    """J = M_ii of pinocchio's CRBA on the URDF export (no rotor); the apparent inertia is
    1/(M⁻¹)_ii with every joint's rotor armature in M (the others' rotors give way too), less
    the joint's own, which the motor model adds."""
    import mujoco
    import pinocchio as pin

    from pneumarm import export
    armature = mujoco.MjModel.from_xml_string(export.mjcf(desc, desc.model)).dof_armature
    assert armature.max() > 0   # the motor base has a reflected rotor inertia
    model = pin.buildModelFromXML(export.urdf(desc, desc.model))
    m = pin.crba(model, model.createData(), models.operating_angles(desc, desc.model))
    m = np.triu(m) + np.triu(m, 1).T
    inverse = np.linalg.inv(m + np.diag(armature))
    for i, load in enumerate(models.joint_loads(desc, desc.model)):
        assert load.inertia == pytest.approx(m[i, i], rel=1e-9)
        assert load.apparent_inertia == pytest.approx(1 / inverse[i, i] - armature[i], rel=1e-9)
