"""The robot description: model and plant layers on the built objects, muscles as data, any
arm, and one clear line for every bad input."""

import math
import subprocess
import sys

import numpy as np
import pytest

from pneumarm import JointController, description, models
from pneumarm.description import DescriptionError, apply_overrides, load

SAROSI_DMSP20 = dict(a=-4.00180705, b=292.4620246, c=-0.32930845, d=-9.33564098, e=294.0538256, f=-280.498151)


def hold(dp):
    """A "controller" that always outputs ``dp``: a PID with zero gains saturated to it."""
    return JointController.pid(0.0, 0.0, 0.0, 0.0, 1e-3, dp, dp + 1e-6)


def first_move(run, p0=3e5):
    """The first period at which the left muscle's pressure leaves P0."""
    return int(np.argmax(np.abs(run["pressure_left"] - p0) > 1.0))


def test_a_plant_override_changes_the_plant_and_not_the_controller(desc):
    slow = apply_overrides(desc, ["plant.valve.transport_delay=0.012"])
    n = 100
    runs = {}
    for label, d in (("nominal", desc), ("slow", slow)):
        plant = models.pma_plant(d, "elbow")
        runs[label] = plant.simulate(hold(1e5), np.zeros((n, 3)), np.zeros(n))
    # The valve's transport delay shows in the built plant: the pressure starts 7 ms later.
    assert first_move(runs["slow"]) - first_move(runs["nominal"]) == 7
    assert slow.model.joint("elbow").left.valve.transport_delay == 0.005
    # The controllers, built from the model, are the same: same commands for the same inputs.
    both = [models.controller(d, "npsmc", "elbow") for d in (desc, slow)]
    measured = 0.01 * np.sin(np.arange(200) / 20.0)
    commands = [[c.step(0.1, y) for y in measured] for c in both]
    assert commands[0] == commands[1]
    # A model change (the hardware changed and the controller knows it) changes both.
    known = apply_overrides(desc, ["valve.transport_delay=0.012"])
    told = models.controller(known, "npsmc", "elbow")
    assert [told.step(0.1, y) for y in measured] != commands[0]
    plant = models.pma_plant(known, "elbow")
    assert first_move(plant.simulate(hold(1e5), np.zeros((n, 3)), np.zeros(n))) == first_move(runs["slow"])


def test_the_reference_plant_keeps_its_mismatch_visible(desc):
    diff = description.differences(desc)
    assert diff == {f"muscles.{m}.hysteresis_half_width": {"model": 0.0, "plant": 15.0}
                    for m in ("mas20_300", "mas20_600")}
    shown = desc.as_dict()
    assert shown["plant_differs_from_model"] == diff and set(shown) >= {"model", "plant", "controllers"}


def test_a_muscle_of_ones_own_by_coefficients_equals_the_same_published_fit(tmp_path):
    """Eq. 1's SI coefficients from Sárosi's form by hand: k11 = e, k21 = -d, k31 = a, μ = c
    (per bar and per percent converted), k12 = f, k22 = 0, k32 = b."""
    s = SAROSI_DMSP20
    eq1 = dict(k11=s["e"] / 1e5, k21=-s["d"] * 100 / 1e5, k31=s["a"] / 1e5, mu=s["c"] * 100,
               k12=s["f"], k22=0.0, k32=s["b"])
    coeffs = ", ".join(f"{k} = {v!r}" for k, v in eq1.items())
    cfg = tmp_path / "mine.toml"
    cfg.write_text(f"[muscles.mas20_300]\npreset = \"festo_mas20\"\ncoefficients = {{ {coeffs} }}\n"
                   "source = \"by hand\"\n")
    mine = load(cfg)
    ours, theirs = (models.muscle(d.model.joint("elbow").left.muscle) for d in (mine, load()))
    assert mine.model.joint("elbow").left.muscle.sarosi is None
    for eps in np.linspace(0.0, 0.25, 11):
        for p in (1e5, 3e5, 6e5):
            assert ours.force(eps, p) == pytest.approx(theirs.force(eps, p), rel=1e-12)


def test_force_scale_scales_the_force_law(desc):
    strong = apply_overrides(desc, ["plant.muscles.mas20_300.force_scale=1.2"])
    a, b = (models.muscle(d.plant.joint("elbow").left.muscle) for d in (desc, strong))
    assert b.force(0.1, 4e5) == pytest.approx(1.2 * a.force(0.1, 4e5), rel=1e-12)
    assert models.muscle(strong.model.joint("elbow").left.muscle).force(0.1, 4e5) == a.force(0.1, 4e5)


def test_configs_apply_in_order_and_a_config_with_joints_is_an_arm_of_its_own(tmp_path):
    over = tmp_path / "over.toml"
    over.write_text("[joints.elbow]\npulley_radius = 0.025\n")
    d = load(["examples/planar_2dof.toml", over])
    assert d.names == ("shoulder", "elbow") and d.model.joint("elbow").left.pulley_radius == 0.025
    alone = load(over)   # joints but no kinematics: an adjustment of the reference arm
    assert alone.names == description.load().names and alone.model.joint("elbow").left.pulley_radius == 0.025


def test_unequal_sides_and_own_limits(tmp_path):
    cfg = tmp_path / "sides.toml"
    cfg.write_text("[joints.elbow]\nleft = { pulley_radius = 0.02 }\nright = { muscle = \"mas20_600\" }\n"
                   "limits = [-0.5, 0.8]\n")
    d = load(cfg)
    j = d.model.joint("elbow")
    assert (j.left.pulley_radius, j.right.pulley_radius) == (0.02, 0.03)
    assert (j.left.muscle.nominal_length, j.right.muscle.nominal_length) == (0.3, 0.6)
    assert models.joint_limits(d.model)[2] == (-0.5, 0.8)


# Each: (overrides, config text or None, what the one line must name).
BAD = [
    (["control.substeps=0"], None, "[control] substeps = 0: must be an integer in [1, 1000]"),
    (["control.substeps=2.5"], None, "[control] substeps = 2.5"),
    (["control.substeps=-1"], None, "substeps = -1"),
    (['joints.elbow.muscle="mas40"'], None, '[joints.elbow] muscle = "mas40": no such muscle type'),
    (['experiments.setpoint.joint="base"'], None, "must be an antagonistic joint"),
    (["controllers.spring_compensation=False"], None, 'spring_compensation = "False": must be true or false'),
    (["muscles.mas20_300.max_contraction=5.0"], None, "[muscles.mas20_300] invalid max_contraction = 5"),
    (["valve.full_scale_pressure=1.0"], None, "[valve] full_scale_pressure = 1.0: the valves of joint 'shoulder' must reach"),
    (["experiments.setpoint.high=1e308"], None, "[experiments.setpoint] high = 1e+308"),
    (["experiments.setpoint.high=2.0"], None, "outside joint 'elbow''s limits"),
    (["control.period=1e-300"], None, "[control] period = 1e-300"),
    (["plant.valve.nope=1"], None, "[valve] nope = 1: unknown key"),
    (["plant.joints.knee.pulley_radius=0.03"], None, "the model has no such joint"),
    (["plant.control.period=0.002"], None, "the plant overrides physical tables only"),
    (["plant.joints.elbow.pulley_radius=-0.03"], None, "[plant.joints.elbow] invalid pulley_radius = -0.03"),
    (["pneumatics.supply_pressure=1.0e5"], None, "[pneumatics] invalid supply_pressure = 100000"),
    (["kinematics.dh=[[0, 0, 0, 0]]"], None, "[kinematics] dh = [[0, 0, 0, 0]]: must be a list of 6 rows"),
    (["joints.elbow.limits=[-2.0, 1.0]"], None, "the muscle stroke only reaches"),
    (["controllers.npsmc.gains.elbow.kp=-1"], None, "[controllers.npsmc.gains.elbow] kp = -1: must be finite, in [0, 1e+09]"),
    (["no_such.key=1"], None, "[no_such]: unknown table"),
    (["pneumatics.bias_pressure"], None, "must look like table.key=value"),
    (['joints.elbow.left.pre_contraction="x"'], None, '[joints.elbow.left] pre_contraction = "x": must be a number'),
    (["muscles.mas20_300.max_pressure=2.5e5"], None, "[muscles.mas20_300] max_pressure = 250000.0: must exceed the bias pressure"),
    (['muscles.spare.nominal_length=0.3'], None, "[muscles.spare] sarosi = (missing): a muscle needs a force law"),
    (["control.period=1" + "0" * 400], None, "[control] period = (an integer of 401 digits): must be finite"),
    (['joints.elbow.valve=["long"]'], None, "[joints.elbow] valve = ['long']: no such valve type"),
    (["muscles.mas20_300.sarosi={a=0,b=0,c=0,d=0,e=0,f=0}"], None, "its force law gives no force per pascal"),
    (["joints.base.gear_ratio=1e308"], None, "[joints.base] invalid gear_ratio = 1e308: valid range is (0, 10000]"),
    (["joints.base.rotor_inertia=-1"], None, "[joints.base] invalid rotor_inertia = -1"),
    (["joints.elbow.link.mass=1e-300"], None, "[joints.elbow.link] mass = 1e-300"),
    (["control.period={x=1}"], None, "[control] period = {'x': 1}: must be a value, not a table"),
    (["friction.coulomb=-1"], None, "[friction] coulomb = -1"),
    (["muscles.mas20_300.hysteresis_half_width=-1"], None, "[muscles.mas20_300] hysteresis_half_width = -1"),
    (["plant.joints.elbow.limits=[-3, 3]"], None, "[plant.joints.elbow] limits = [-3.0, 3.0]: the muscle stroke only reaches"),
    (["pneumatics.pre_contraction=0"], None, "[pneumatics] pre_contraction = 0.0: joint 'shoulder' has no range"),
    (['controllers.npsmc.defaults.pma.kp="abc"'], None, '[controllers.npsmc.defaults.pma] kp = "abc"'),
    (["controllers.pid.gains.elbow.kp=1e308"], None, "[controllers.pid.gains.elbow] kp = 1e+308: must be finite, in [0, 1e+09]"),
    (["valves.unused.time_constant=-1"], None, "[valves.unused] invalid time_constant = -1"),
    (["plant.dynamics.operating_angles=[0, 0, 3, 0, 0, 0]"], None, "[plant.dynamics] operating_angles"),
    (["joints.base.limits=[0, 0]"], None, "[joints.base] limits = [0, 0]: must be [min, max] with min < max"),
    (["experiments.tracking.laps=1000"], None, "a path lasts at most 3600 s"),
    (['experiments.tracking.path="waypoints"', 'experiments.tracking.waypoints="/no/such.csv"'], None,
     "[experiments.tracking] waypoints"),
    (['experiments.setpoint.joint="el\nbow"'], None, "--set experiments.setpoint.joint: '\"el\\nbow\"' is not a TOML value"),
    (['experiments.setpoint.joint="el\\nbow"'], None, 'joint = "el\\nbow": must be an antagonistic joint'),
    ([], "[control]\nperiod = \"fast\"\n", '[control] period = "fast": must be a number'),
    ([], "[valve]\nmax_voltage = true\n", "[valve] max_voltage = true: must be a number"),
    ([], "[muscles.mine]\nnominal_length = 0.3\n[joints.elbow]\nmuscle = \"mine\"\n", "needs a force law"),
    ([], "[joints.a]\nmuscle = \"m\"\npulley_radius = 0.03\nlink = { mass = 1.0 }\n[muscles.m]\npreset = \"festo_dmsp20\"\n"
         "nominal_length = 0.3\n[kinematics]\ndh = [[0, 0, 0, 0], [0, 0.3, 0, 0]]\n", "must be a list of 1 rows"),
    ([], "[joints.elbow]\nmuscle = \"m\"\n[muscles.m]\npreset = \"nope\"\nnominal_length = 0.3\n",
     '[muscles.m] preset = "nope": unknown muscle preset'),
    ([], "x = [" + "[" * 50000 + "]" * 50000 + "]\n", "nested too deeply"),
    ([], "[control\n", "not valid TOML"),
]


@pytest.mark.parametrize("overrides, text, message", BAD)
def test_every_description_error_is_one_located_line(tmp_path, overrides, text, message):
    config = None
    if text is not None:
        config = tmp_path / "bad.toml"
        config.write_text(text)
    with pytest.raises(DescriptionError) as e:
        load(config, overrides)
    line = str(e.value)
    assert message in line and "\n" not in line
    where = str(config) if text is not None else "--set"
    assert line.startswith(where) or line.startswith("--set")


@pytest.mark.parametrize("argv", [
    ["describe", "--set", "control.substeps=0"], ["export", "urdf", "--set", "control.substeps=2.5"],
    ["track", "--set", "control.substeps=0", "--out", "/tmp/never"],
    ["robustness", "--seed", "18446744073709551616"], ["robustness", "--workers", "0"],
    ["ik", "1e308", "0", "0"], ["ik", "2.0", "0", "0"], ["fk", "0", "0"],
    ["setpoint", "--out", "/dev/null"], ["setpoint", "--out", "/proc/no_such/x"], ["workspace", "--out", ""],
    ["workspace", "--out", "x" * 300], ["describe", "--config", "y" * 300 + ".toml"],
])
def test_the_command_line_gives_one_line_and_exit_2(argv):
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", *argv, "--quiet"], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_seven_joints_load_export_and_run(tmp_path):
    """A redundant 7R of pairs (the largest arm the core takes) through the whole front."""
    rows = [[0.0, 0.0, 0.0, 0.0]] + [[(-1) ** i * math.pi / 2, 0.0, 0.1 if i % 2 else 0.0, 0.0] for i in range(6)]
    joints = "".join(f"[joints.j{i}]\nmuscle = \"m\"\npulley_radius = 0.02\nlink = {{ mass = 0.3 }}\n" for i in range(7))
    cfg = tmp_path / "seven.toml"
    cfg.write_text(f"[kinematics]\ndh = {rows}\n[muscles.m]\npreset = \"festo_dmsp20\"\nnominal_length = 0.3\n"
                   f"{joints}[experiments.tracking]\nstart_angles = [0.1, 0.3, 0.2, 0.4, 0.1, 0.3, 0.2]\n")
    d = load(cfg)
    assert len(d.names) == 7
    from pneumarm import export, plants
    import mujoco
    m = mujoco.MjModel.from_xml_string(export.mjcf(d))
    assert m.nq == 7
    ref = np.zeros((300, 7, 3))
    r = plants.simulate(d, "decoupled", "npsmc", ref, progress=False)
    assert r["angle"].shape == (300, 7) and r["stable"]
    with pytest.raises(DescriptionError, match="an arm has 1 to 7 joints"):
        cfg.write_text(cfg.read_text() + "[joints.j7]\nmuscle = \"m\"\npulley_radius = 0.02\nlink = { mass = 0.3 }\n")
        load(cfg)


def test_kinematics_from_a_urdf_equal_the_dh_chain_it_was_exported_from(tmp_path, desc):
    """Export the reference arm's URDF (its tool on a fixed joint), describe the same arm
    with ``convention = "urdf"`` and no tool of its own: the same FK to 1e-12."""
    from pneumarm import export, kinematics
    (tmp_path / "arm.urdf").write_text(export.urdf(desc))
    cfg = tmp_path / "urdf.toml"
    cfg.write_text('[kinematics]\nconvention = "urdf"\nurdf = "arm.urdf"\n[tool]\nposition = [0.0, 0.0, 0.0]\n')
    d = load(cfg)
    assert d.model.kinematics.urdf == tmp_path / "arm.urdf"
    ours, theirs = kinematics.chain(desc.model), kinematics.chain(d.model)
    for q in np.random.default_rng(3).uniform(-1.0, 1.0, size=(200, 6)):
        np.testing.assert_allclose(np.array(theirs.forward(q.tolist())), np.array(ours.forward(q.tolist())), atol=1e-12)
    import mujoco
    m = mujoco.MjModel.from_xml_string(export.mjcf(d))   # the URDF's fixed tip joint is the flange
    data = mujoco.MjData(m)
    for q in np.random.default_rng(4).uniform(-1.0, 1.0, size=(50, 6)):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        np.testing.assert_allclose(data.site_xpos[m.site("tool").id], np.array(ours.forward(q.tolist()))[:3, 3], atol=1e-12)
    cfg.write_text('[kinematics]\nconvention = "urdf"\nurdf = "missing.urdf"\n')
    with pytest.raises(DescriptionError, match=r"\[kinematics\] urdf = \"missing.urdf\""):
        load(cfg)


def test_an_arm_of_motors_only_loads_and_has_no_setpoint_joint(tmp_path):
    cfg = tmp_path / "motors.toml"
    motor = ("actuator = \"motor\"\ngear_ratio = 50.0\ntorque_constant = 0.03\nresistance = 2.0\n"
             "rotor_inertia = 1e-6\nvoltage_limit = 24.0\nlink = { mass = 0.5 }\n")
    cfg.write_text(f"[kinematics]\ndh = [[0, 0, 0, 0], [1.5707963267948966, 0.2, 0, 0]]\n"
                   f"[joints.yaw]\n{motor}[joints.pitch]\n{motor}")
    d = load(cfg)
    assert d.experiments.setpoint.joint is None and all(j.is_motor for j in d.model.joints)
    from pneumarm.experiments import setpoint
    with pytest.raises(ValueError, match="needs an antagonistic joint"):
        setpoint.run(d, ["npsmc"], tmp_path)


def test_a_weaker_muscle_limits_only_its_own_direction(tmp_path):
    """Left rated 6 bar, right 4 bar, P0 = 3 bar: ΔP from -min(3, 4 - 3) = -1 bar to
    +min(3, 6 - 3) = +3 bar, and the controllers get that range."""
    cfg = tmp_path / "weak.toml"
    cfg.write_text("[muscles.weak]\npreset = \"festo_mas20\"\nnominal_length = 0.3\nmax_pressure = 4e5\n"
                   "[joints.elbow]\nright = { muscle = \"weak\" }\n")
    d = load(cfg)
    assert models.command_limits(d, "elbow") == pytest.approx((-1e5, 3e5))
    assert models.controller(d, "pid", "elbow").output_limits == pytest.approx((-1e5, 3e5))


def test_ik_refuses_an_orientation_for_a_small_arm():
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "ik", "0.3", "0", "-0.2", "0", "0", "0",
                        "--config", "examples/planar_2dof.toml"], capture_output=True, text=True)
    assert p.returncode == 2 and "fewer than an orientation needs" in p.stderr


def test_negative_numbers_in_exponent_form_are_numbers(capsys):
    from pneumarm.cli import main
    assert main(["fk", "-1e-1", "0", "0", "0", "0", "0"]) == 0
    assert main(["fk", "0", "0", "200", "0", "0", "0"]) == 0
    assert "[outside joint limits: elbow]" in capsys.readouterr().out
