"""Motor joint identification against a plant with hidden parameters.

The truth is what the plant was built with, never the fit: the link inertia MuJoCo computes
for the plant's arm (with the hidden payload), the reflected rotor inertia N² J_m and the
gains written out by hand from the reference arm's datasheet (N = 50, k_t = 0.03 N m/A,
R = 2 Ω, J_m = 1e-6 kg m²: stall gain N k_t / R = 0.75 N m/V, back-EMF damping
N² k_t² / R = 1.125 N m s/rad, N² J_m = 0.0025 kg m²) and the friction of the overrides. The
reference encoder (10 000 counts/rev, 2e-5 rad noise) is on throughout.
"""

import math

import numpy as np
import pytest

from pneumarm import description, models
from pneumarm.cli import main
from pneumarm.identify import joint as ij
from pneumarm.identify import motor as im

FRICTION = {"coulomb_friction": 0.2, "viscous_friction": 0.02}
PAYLOAD = 0.35
STALL_GAIN, BACK_EMF, ROTOR = 50 * 0.03 / 2.0, 50**2 * 0.03**2 / 2.0, 50**2 * 1e-6


def _desc(*extra: str) -> description.Description:
    return description.load(None, [f"plant.joints.base.{k}={v}" for k, v in FRICTION.items()]
                            + [f"plant.payload.mass={PAYLOAD}", *extra])


def _inertia(desc) -> float:
    """The plant's base inertia: MuJoCo's link side plus the reflected rotor."""
    return models.joint_loads(desc, desc.plant)[desc.plant.names.index("base")].inertia + ROTOR


def simulated_csv(desc, folder):
    """The base's 30 s excitation on the plant of ``desc`` (seed 2): the log's columns (with
    the true angle) and the CSV a lab would have (without it)."""
    columns = ij.simulate_log(desc, "base", ij.excitation(desc, "base", duration=30.0), seed=2)
    path = ij.write_csv({k: v for k, v in columns.items() if k != "true_angle_rad"}, folder / "joint_base.csv")
    return columns, path


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    desc = _desc()
    return (desc, *simulated_csv(desc, tmp_path_factory.mktemp("base")))


def test_datasheet_constants_written_out():
    desc = _desc()
    sheet = im.MotorDatasheet.of(desc, "base")
    assert (sheet.gain, sheet.back_emf_damping, sheet.reflected_inertia) == pytest.approx((STALL_GAIN, BACK_EMF, ROTOR))
    # The hidden payload changes the plant's base inertia, so the datasheet model is off.
    model = models.joint_loads(desc, desc.model)[0].inertia + ROTOR
    assert abs(model / _inertia(desc) - 1) > 0.03


def test_base_motor_identified_from_its_csv(base_run, tmp_path):
    desc, columns, path = base_run
    lo, hi = models.joint_limits(desc.plant)[0]
    true = columns["true_angle_rad"]
    assert min(true.min() - lo, hi - true.max()) / (hi - lo) > 0.1   # the excitation stays off the limits
    assert np.abs(columns["voltage_v"]).max() <= 24.0
    result = ij.run(path, desc, "base", tmp_path)
    assert (tmp_path / "joint_fit.json").is_file() and (tmp_path / "joint_fit.png").is_file()
    found = {k: v["value"] for k, v in result["identified"].items()}
    inertia = _inertia(desc)
    assert found["inertia"] == pytest.approx(inertia, rel=0.02)
    assert found["input_gain"] == pytest.approx(STALL_GAIN / inertia, rel=0.02)
    assert found["coulomb_friction"] == pytest.approx(FRICTION["coulomb_friction"], rel=0.02)
    assert found["total_damping"] == pytest.approx(BACK_EMF + FRICTION["viscous_friction"], rel=0.02)
    # The mechanical viscous friction is 2 % of the total: known only to the total's error.
    assert found["viscous_friction"] == pytest.approx(FRICTION["viscous_friction"], abs=0.02 * BACK_EMF)
    assert result["left_out"] == ["gravity"] and result["condition_number"] < ij.MAX_CONDITION
    # The hidden payload, recovered from the fitted inertia.
    assert result["payload_equivalent_kg"]["from_inertia"] == pytest.approx(PAYLOAD, rel=0.05)
    assert result["description"]["payload"]["mass"] == pytest.approx(PAYLOAD, rel=0.05)


def test_input_gain_holds_when_the_datasheet_gain_is_wrong():
    """A motor 10 % stronger than its datasheet: voltage and angle cannot tell that from a
    10 % lighter joint, so J comes out 10 % low, but b0 = K / J, what the LESO uses, is the
    plant's."""
    desc = _desc("plant.joints.base.torque_constant=0.033")
    columns = ij.simulate_log(desc, "base", ij.excitation(desc, "base", duration=30.0), seed=2)
    log = im.MotorLog("base", columns["time_s"], columns["angle_rad"], columns["voltage_v"], np.zeros(len(columns["time_s"])))
    fit = im.fit_motor(log, im.MotorDatasheet.of(desc, "base"), without=("gravity",))
    inertia = _inertia(desc)
    assert fit.input_gain == pytest.approx(50 * 0.033 / 2.0 / inertia, rel=0.02)
    assert fit.inertia == pytest.approx(inertia / 1.1, rel=0.02)


def _write(path, header: str, rows: list[str]) -> str:
    path.write_text("\n".join([header, *rows]) + "\n")
    return str(path)


def _rows(n: int = 1500, voltage: float = 3.0) -> list[str]:
    t = np.arange(n) * 1e-3
    return [f"{a!r},{0.3 * math.sin(2 * math.pi * a)!r},{voltage * math.cos(2 * math.pi * a)!r}" for a in t.tolist()]


@pytest.mark.parametrize("header, edit, message", [
    ("time_s,angle_rad", lambda r: [x.rsplit(",", 1)[0] for x in r], "missing column 'voltage_v'"),
    ("time_s,angle_rad,voltage_v", lambda r: r[:10] + [r[11], r[10]] + r[12:], "time must increase"),
    ("time_s,angle_rad,voltage_v", lambda r: r[:500], "at least 1 s"),
    ("time_s,angle_rad,voltage_v", lambda r: r[:7] + [r[7].rsplit(",", 1)[0] + ",12 V"] + r[8:], ":9: voltage_v = '12 V'"),
    ("time_s,angle_rad,voltage_v", lambda r: [x.rsplit(",", 1)[0] + ",0.0" for x in r], "the motor was not driven"),
    ("time_s,angle_rad,voltage_v", lambda r: [x.split(",")[0] + ",0.1,3.0" for x in r], "not excited"),
])
def test_bad_motor_logs_one_line_exit_2(tmp_path, capsys, header, edit, message):
    path = _write(tmp_path / "bad.csv", header, edit(_rows()))
    assert main(["identify", "joint", path, "--joint", "base", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err and "Traceback" not in err, err


def test_flat_motion_refused_with_its_reason(tmp_path, capsys):
    """A log that barely moves: the fit says so instead of writing anything."""
    t = np.arange(5000) * 1e-3
    rows = [f"{a!r},{1e-2 * math.sin(0.2 * math.pi * a)!r},{0.5 * math.sin(0.2 * math.pi * a)!r}" for a in t.tolist()]
    path = _write(tmp_path / "slow.csv", "time_s,angle_rad,voltage_v", rows)
    assert main(["identify", "joint", path, "--joint", "base", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "not identifiable" in capsys.readouterr().err
    assert not (tmp_path / "o" / "joint_fit.json").exists()


def test_excite_a_motor_joint_writes_its_log(tmp_path):
    assert main(["identify", "excite", "--joint", "base", "--duration", "12", "--out", str(tmp_path), "--quiet",
                 *[a for s in [f"plant.joints.base.{k}={v}" for k, v in FRICTION.items()] for a in ("--set", s)]]) == 0
    header = (tmp_path / "joint_base.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == list(im.COLUMNS) and not list(tmp_path.glob("valve_*.csv"))
    log = im.read_motor_csv(tmp_path / "joint_base.csv")
    assert len(log.time) == 12_000 and np.ptp(log.angle) > 0.9 * ij.EXCITATION_FRACTION * math.pi   # the peak, half of π
