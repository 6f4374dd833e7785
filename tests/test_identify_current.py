"""A motor joint's torque constant and winding resistance from a log with its armature current.

The truth is what the plant was built with, never the fit: a base motor whose hidden torque
constant (0.033 N m/A) and resistance (2.3 Ω) are not the datasheet's (0.03, 2 Ω), the
gear ratio 50 and rotor inertia 1e-6 kg m² the datasheet's, so by hand: N k_t = 1.65 N m/A,
stall gain N k_t / R = 1.65 / 2.3 N m/V, back-EMF damping (N k_t)² / R = 1.65² / 2.3
N m s/rad; the link inertia is MuJoCo's for the plant's arm plus N² J_m = 0.0025 kg m². The
reference encoder and the reference current sensor of ``defaults.toml`` (10 mA noise, 9.8 mA
steps) are on throughout. The sensor's reading itself is checked against readings worked out
by hand.
"""

import math

import numpy as np
import pytest

from pneumarm import description, plants
from pneumarm.cli import main
from pneumarm.identify import joint as ij
from pneumarm.identify import loop
from pneumarm.identify import motor as im
from test_identify_motor import _inertia, simulated_csv

HIDDEN = {"torque_constant": 0.033, "resistance": 2.3, "coulomb_friction": 0.2, "viscous_friction": 0.05}
KE = 50 * 0.033


def _desc(*extra: str) -> description.Description:
    return description.load(None, [f"plant.joints.base.{k}={v}" for k, v in HIDDEN.items()]
                            + ["plant.payload.mass=0.35", "plant.current_sensor.present=true", *extra])


@pytest.fixture(scope="module")
def base_log(tmp_path_factory):
    desc = _desc()
    return (desc, *simulated_csv(desc, tmp_path_factory.mktemp("current")))


def test_no_current_sensor_by_default():
    desc = description.load()
    assert desc.model.current_sensor is None and desc.plant.current_sensor is None
    sensor = _desc().plant.current_sensor
    assert (sensor.range, sensor.noise_std, sensor.resolution) == (20.0, 0.01, 0.0098)
    assert _desc().model.current_sensor is None   # only the simulated truth has it


def test_sensor_reading_worked_by_hand():
    """Period 0: 6 V while the angle rises 1 mrad (1 rad/s): (6 - 1.65 * 1) / 2.3 A; period 1:
    -3 V while it falls 2 mrad: (-3 + 1.65 * 2) / 2.3; the last period from its start velocity
    (0.5 rad/s): (12 - 1.65 * 0.5) / 2.3. Noise off, 0.1 A steps, a ±5 A range."""
    desc = _desc("plant.current_sensor.noise_std=0", "plant.current_sensor.resolution=0.1",
                 "plant.current_sensor.range=5")
    run = {"angle": np.array([0.0, 1e-3, -1e-3]), "velocity": np.array([1.0, 0.0, 0.5]),
           "voltage_left": np.array([6.0, -3.0, 12.0])}
    exact = np.array([(6 - 1.65) / 2.3, (-3 + 3.3) / 2.3, (12 - 0.825) / 2.3])   # 1.891, 0.130, 4.859 A
    assert plants.motor_current(desc, "base", run) == pytest.approx([1.9, 0.1, 4.9])
    assert np.abs(np.round(exact, 1) - [1.9, 0.1, 4.9]).max() < 1e-12
    run["voltage_left"] = np.array([24.0, -24.0, 0.0])   # 9.7 A, -11.9 A: clamped to the range
    assert plants.motor_current(desc, "base", run)[:2] == pytest.approx([5.0, -5.0])
    noisy = _desc("plant.current_sensor.resolution=0")
    n = 20000
    quiet = {"angle": np.zeros(n), "velocity": np.zeros(n), "voltage_left": np.full(n, 2.3)}   # 1 A at rest
    reading = plants.motor_current(noisy, "base", quiet, seed=4)
    assert reading.mean() == pytest.approx(1.0, abs=5 * 0.01 / math.sqrt(n)) and reading.std() == pytest.approx(
        0.01, rel=0.05)
    with pytest.raises(ValueError, match="no current sensor"):
        plants.motor_current(description.load(), "base", quiet)


def test_torque_constant_and_resistance_from_the_current(base_log, tmp_path):
    desc, columns, path = base_log
    assert "current_a" in columns and np.abs(columns["current_a"]).max() < 20.0
    result = ij.run(path, desc, "base", tmp_path)
    e = result["electrical"]
    assert result["stall_gain_from"] == "current"
    assert e["resistance_ohm"]["value"] == pytest.approx(2.3, rel=0.02)
    assert e["torque_constant_nm_per_a"]["value"] == pytest.approx(0.033, rel=0.02)
    assert e["stall_gain_nm_per_v"]["value"] == pytest.approx(KE / 2.3, rel=0.02)
    assert e["condition_number"] < ij.MAX_CONDITION
    # The scale is the plant's now: J itself (not J scaled by the datasheet's error) and b0.
    found = {k: v["value"] for k, v in result["identified"].items()}
    inertia = _inertia(desc)
    assert found["inertia"] == pytest.approx(inertia, rel=0.02)
    assert found["input_gain"] == pytest.approx(KE / 2.3 / inertia, rel=0.02)
    assert found["coulomb_friction"] == pytest.approx(HIDDEN["coulomb_friction"], rel=0.02)
    assert found["total_damping"] == pytest.approx(KE**2 / 2.3 + HIDDEN["viscous_friction"], rel=0.02)
    table = result["description"]["joints"]["base"]
    assert table["torque_constant"] == pytest.approx(0.033, rel=0.02) and table["resistance"] == pytest.approx(
        2.3, rel=0.02)


def test_without_the_current_the_scale_is_the_datasheets(base_log):
    """The same log less its current column: the datasheet's stall gain (0.75 N m/V, 4.3 %
    above the plant's 0.717) scales J by as much, b0 stays the plant's."""
    desc, columns, _ = base_log
    log = im.MotorLog("base", columns["time_s"], columns["angle_rad"], columns["voltage_v"],
                      np.zeros(len(columns["time_s"])))
    fit = im.fit_motor(log, im.MotorDatasheet.of(desc, "base"), without=("gravity",))
    inertia = _inertia(desc)
    assert fit.inertia == pytest.approx(inertia * 0.75 / (KE / 2.3), rel=0.02)
    assert abs(fit.inertia / inertia - 1) > 0.03
    assert fit.input_gain == pytest.approx(KE / 2.3 / inertia, rel=0.02)


def test_identify_all_writes_the_motor_constants(base_log, tmp_path):
    _, _, path = base_log
    loop.identify_all([], [], [], [f"base={path}"], tmp_path)
    text = (tmp_path / "model.toml").read_text()
    assert "torque_constant = " in text and "resistance = " in text and "from the current log" in text
    model = description.load(tmp_path / "model.toml").model.joint("base")
    assert model.torque_constant == pytest.approx(0.033, rel=0.02) and model.resistance == pytest.approx(2.3, rel=0.02)
    assert model.gear_ratio == 50


def _write(path, header: str, rows: list[str]) -> str:
    path.write_text("\n".join([header, *rows]) + "\n")
    return str(path)


def _rows(current) -> list[str]:
    """θ = 0.3 sin 2πt (θ' = 1.885 cos 2πt) under V = 3 cos 2πt + 2 sin 2πt: a 2.3 Ω motor with
    N k_t = 1.65 would draw (V - 1.65 θ') / 2.3 = -0.048 cos 2πt + 0.870 sin 2πt A."""
    t = np.arange(3000) * 1e-3
    return [f"{a!r},{0.3 * math.sin(2 * math.pi * a)!r},"
            f"{3.0 * math.cos(2 * math.pi * a) + 2.0 * math.sin(2 * math.pi * a)!r},{current(a)!r}"
            for a in t.tolist()]


@pytest.mark.parametrize("header, current, extra, message", [
    ("time_s,angle_rad,voltage_v", None, ["--set", "current_sensor.present=true"], "missing column 'current_a'"),
    ("time_s,angle_rad,voltage_v,current_a", lambda t: 0.0, [], "current_a spans 0 A"),
    ("time_s,angle_rad,voltage_v,current_a", lambda t: 0.4 + 0.01 * math.sin(2 * math.pi * t), [],
     "saw no excitation"),
    # in phase with the speed (to the forward difference's half sample): N k_e has to carry V's sin part alone
    ("time_s,angle_rad,voltage_v,current_a", lambda t: 0.5 * math.cos(2 * math.pi * t), [],
     "back_emf_constant = -"),
    ("time_s,angle_rad,voltage_v,current_a",
     lambda t: 0.048 * math.cos(2 * math.pi * t) - 0.870 * math.sin(2 * math.pi * t), [], "negative"),
])
def test_bad_current_logs_one_line_exit_2(tmp_path, capsys, header, current, extra, message):
    """A model whose motors have a current sensor needs the column; a flat current (a sensor
    not connected), one that only follows the speed (R and k_t not told apart) and one of the
    wrong sign are refused, nothing written."""
    rows = _rows(current or (lambda t: 0.0))
    if current is None:
        rows = [r.rsplit(",", 1)[0] for r in rows]
    path = _write(tmp_path / "bad.csv", header, rows)
    out = tmp_path / "o"
    assert main(["identify", "joint", path, "--joint", "base", "--out", str(out), "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err and "Traceback" not in err, err
    assert not (out / "joint_fit.json").exists()


@pytest.mark.parametrize("key, value", [("range", "0"), ("noise_std", "-0.01"), ("resolution", "30")])
def test_bad_sensor_settings_one_line_exit_2(tmp_path, capsys, key, value):
    argv = ["describe", "--set", "plant.current_sensor.present=true", "--set", f"plant.current_sensor.{key}={value}"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"current_sensor" in err and key in err and value in err, err
