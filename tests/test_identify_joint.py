"""Joint identification against plants with known hidden parameters.

The truth is what the plant was built with, never the fit: the plant pair's own inertia and
gravity torque (``models.pma_joint(desc, name)``, built from MuJoCo with the hidden payload)
and the friction values of the overrides. The reference encoder (10 000 counts/rev plus
2e-5 rad noise) is on throughout. Accuracy asserted: J, G, φ and b0 within 2 %, Coulomb and
viscous friction within 5 % (the plant applies each sub-step's pressure a quarter period
after the sample, which biases the viscous term by 2-4 %).
"""

import math

import numpy as np
import pytest

from pneumarm import description, models
from pneumarm.identify import joint as ij

HIDDEN = {
    "elbow": {"coulomb_friction": 0.45, "viscous_friction": 0.08},
    "wrist": {"coulomb_friction": 0.2, "viscous_friction": 0.03},
}
PAYLOAD = 0.35


def _desc(name: str, hysteresis: float = 0.0) -> description.Description:
    friction = [f"plant.joints.{name}.{k}={v}" for k, v in HIDDEN[name].items()]
    return description.load(None, friction + [f"plant.payload.mass={PAYLOAD}",
                                              f"plant.muscles.mas20_300.hysteresis_half_width={hysteresis}"])


def _truth(desc, name: str) -> dict[str, float]:
    pair = models.pma_joint(desc, name)   # the plant's
    g0, g90 = pair.gravity(0.0), pair.gravity(math.pi / 2)   # -G sin φ, -G cos φ
    return {"inertia": pair.inertia, "gravity_torque": math.hypot(g0, g90), "gravity_angle": math.atan2(-g0, -g90),
            "input_gain": pair.input_gain(0.0), **HIDDEN[name]}


def _errors(fit, truth) -> dict[str, float]:
    return {k: getattr(fit, k) / v - 1 for k, v in truth.items()}


@pytest.fixture(scope="module")
def elbow_run(tmp_path_factory):
    desc = _desc("elbow")
    columns = ij.simulate_log(desc, "elbow", ij.excitation(desc, "elbow"), seed=3)
    path = ij.write_csv(columns, tmp_path_factory.mktemp("elbow") / "elbow.csv")
    return desc, columns, path


def _margin(desc, name: str, angle: np.ndarray) -> float:
    lo, hi = models.joint_limits(desc.plant)[desc.plant.names.index(name)]
    return min(angle.min() - lo, hi - angle.max()) / (hi - lo)


def test_elbow_identified_from_its_csv(elbow_run, tmp_path):
    desc, columns, path = elbow_run
    assert _margin(desc, "elbow", columns["true_angle_rad"]) > 0.1
    result = ij.run(path, desc, "elbow", tmp_path)
    assert (tmp_path / "joint_fit.json").is_file() and (tmp_path / "joint_fit.png").is_file()
    truth = _truth(desc, "elbow")
    found = {k: v["value"] for k, v in result["identified"].items()}
    for key, value in truth.items():
        tolerance = 0.05 if "friction" in key else 0.02
        assert found[key] == pytest.approx(value, rel=tolerance), key
    assert result["description"]["joints"]["elbow"]["coulomb_friction"] == found["coulomb_friction"]
    # The hidden payload, recovered from J and from G separately.
    for mass in result["payload_equivalent_kg"].values():
        assert mass == pytest.approx(PAYLOAD, rel=0.02)
    assert result["description"]["payload"]["mass"] == pytest.approx(PAYLOAD, rel=0.02)
    assert result["condition_number"] < ij.MAX_CONDITION


def test_wrist_identified():
    desc = _desc("wrist")
    columns = ij.simulate_log(desc, "wrist", ij.excitation(desc, "wrist", seed=1), seed=1)
    assert _margin(desc, "wrist", columns["true_angle_rad"]) > 0.1
    log = ij.JointLog("wrist", *(columns[c] for c in (*ij.COLUMNS, "external_torque_nm")))
    fit = ij.fit_joint(log, models.pma_joint(desc, "wrist", desc.model))
    for key, error in _errors(fit, _truth(desc, "wrist")).items():
        assert abs(error) < (0.05 if "friction" in key else 0.02), (key, error)


def test_muscle_hysteresis_degrades_the_fit():
    """The reference plant's 15 N Maxwell-slip loop, unmodelled, looks like extra friction:
    on the elbow J and b0 come out about 6 % off, G 8 %, φ 11 %, the Coulomb friction about
    20 % and the viscous about 120 % high (the wrist's fit is refused: its J comes out
    negative). Asserted loosely: J within 10 %, G within 15 %, both frictions high."""
    desc = _desc("elbow", hysteresis=15.0)
    columns = ij.simulate_log(desc, "elbow", ij.excitation(desc, "elbow"), seed=3)
    log = ij.JointLog("elbow", *(columns[c] for c in (*ij.COLUMNS, "external_torque_nm")))
    fit = ij.fit_joint(log, models.pma_joint(desc, "elbow", desc.model))
    errors = _errors(fit, _truth(desc, "elbow"))
    assert abs(errors["inertia"]) < 0.1 and abs(errors["gravity_torque"]) < 0.15
    assert errors["coulomb_friction"] > 0.05 and errors["viscous_friction"] > 0.3


def test_hysteresis_width_identified_with_the_joint(tmp_path):
    """The same plant with the loop in the fit (its stroke known, 4 mm): the half-width
    comes out as the plant's 15 N and J, G, φ, b0 and both frictions as without a loop."""
    desc = _desc("elbow", hysteresis=15.0)
    columns = ij.simulate_log(desc, "elbow", ij.excitation(desc, "elbow"), seed=3)
    path = ij.write_csv(columns, tmp_path / "elbow.csv")
    result = ij.run(path, desc, "elbow", tmp_path / "fit")
    assert result["hysteresis"]["identified"]
    assert result["hysteresis"]["value_n"] == pytest.approx(15.0, rel=0.02)
    assert result["description"]["muscles"]["mas20_300"]["hysteresis_half_width"] == result["hysteresis"]["value_n"]
    found = {k: v["value"] for k, v in result["identified"].items()}
    for key, value in _truth(desc, "elbow").items():
        assert found[key] == pytest.approx(value, rel=0.05 if "friction" in key else 0.02), key


def test_no_hysteresis_found_where_the_plant_has_none(elbow_run, tmp_path):
    """A plant without a loop: the fitted half-width is zero within its interval (and
    written as zero: not refused as unidentifiable)."""
    desc, _, path = elbow_run
    assert desc.plant.joint("elbow").left.muscle.hysteresis_half_width == 0.0
    result = ij.run(path, desc, "elbow", tmp_path)
    h = result["hysteresis"]
    assert h["identified"] and abs(h["value_n"]) <= h["ci95_n"] + 0.5 and h["ci95_n"] < ij.HYSTERESIS_RESOLUTION


def test_hysteresis_unidentifiable_within_its_stroke():
    """Swinging by ±0.02 rad (±0.6 mm of muscle travel, inside the loop's 4 mm) the elements
    never slip: the loop is a spring there, which the gravity terms also span. Reported as
    not separable with its condition number; the fit without it is still returned."""
    desc = _desc("elbow", hysteresis=15.0)
    columns = ij.simulate_log(desc, "elbow", ij.excitation(desc, "elbow", duration=30.0, amplitude=0.02), seed=3)
    log = ij.JointLog("small", *(columns[c] for c in (*ij.COLUMNS, "external_torque_nm")))
    fit = ij.fit_joint(log, models.pma_joint(desc, "elbow", desc.model), hysteresis_stroke=0.004)
    assert not fit.hysteresis["identified"]
    assert "condition number" in fit.hysteresis["reason"] and "not separable" in fit.hysteresis["reason"]
    assert fit.inertia == pytest.approx(_truth(desc, "elbow")["inertia"], rel=0.05)


def _write(path, rows: list[str]) -> str:
    path.write_text("\n".join(rows) + "\n")
    return str(path)


def _good_rows(n: int = 1500) -> list[str]:
    t = np.arange(n) * 1e-3
    angle = 0.3 * np.sin(2 * np.pi * t)
    return ["time_s,angle_rad,pressure_left_pa,pressure_right_pa"] + [
        f"{a!r},{b!r},350000.0,250000.0" for a, b in zip(t.tolist(), angle.tolist())]


@pytest.mark.parametrize("edit, message", [
    (lambda r: [r[0].replace(",pressure_right_pa", "")] + [x.rsplit(",", 1)[0] for x in r[1:]],
     ":1: missing column(s) pressure_right_pa"),
    (lambda r: r[:5] + [r[5].replace("350000.0", "nan")] + r[6:], ":6: pressure_left_pa = 'nan'"),
    (lambda r: r[:7] + [r[7].replace("350000.0", "3.5 bar")] + r[8:], ":8: pressure_left_pa = '3.5 bar'"),
    (lambda r: r[:10] + [r[11], r[10]] + r[12:], ":12: time_s"),
    (lambda r: r[:100] + r[101:], ":101: time step"),
    (lambda r: r[:500], "at least 1 s"),
    (lambda r: [x.replace("350000.0", "3.5").replace("250000.0", "2.5") for x in r], "in Pa"),
    (lambda r: [r[0]] + [",".join([x.split(",")[0], "0.1", "350000.0", "250000.0"]) for x in r[1:]],
     "not excited"),
])
def test_bad_logs_refused_in_one_line(tmp_path, edit, message):
    path = _write(tmp_path / "log.csv", edit(_good_rows()))
    with pytest.raises(ValueError) as err:
        ij.read_joint_csv(path)
    text = str(err.value)
    assert "\n" not in text and text.startswith(path) and message in text, text


def test_the_fast_reader_reads_what_the_cell_by_cell_one_does(elbow_run, tmp_path):
    """A clean log goes through numpy's parser; the same log with a blank line (which only
    the cell-by-cell reading accepts) must give the same arrays."""
    _, _, path = elbow_run
    lines = path.read_text().splitlines()
    blank = tmp_path / "blank.csv"
    blank.write_text("\n".join(lines[:100] + [""] + lines[100:]) + "\n")
    fast, slow = ij.read_joint_csv(path), ij.read_joint_csv(blank)
    for field in ("time", "angle", "pressure_left", "pressure_right", "external_torque"):
        assert (getattr(fast, field) == getattr(slow, field)).all(), field
    assert len(fast.time) == len(lines) - 1


def test_a_joint_at_rest_is_refused(desc, tmp_path):
    # Held still (after the controller's first second of catching it), the encoder moves by
    # a count or so: refused at reading.
    held = ij.simulate_log(desc, "elbow", np.tile([0.1, 0.0, 0.0], (5000, 1)))
    path = ij.write_csv({k: v[1000:] for k, v in held.items()}, tmp_path / "still.csv")
    with pytest.raises(ValueError, match="not excited"):
        ij.read_joint_csv(path)


def test_quasi_static_motion_is_unidentifiable(desc):
    # A slow swing moves the joint but hardly accelerates it: J is not identifiable.
    t = np.arange(20000) * desc.control.period
    angle = 0.3 * np.sin(2 * np.pi * 0.05 * t)
    reference = np.column_stack([angle, np.gradient(angle, t), np.zeros_like(t)])
    columns = ij.simulate_log(desc, "elbow", reference)
    log = ij.JointLog("slow", *(columns[c] for c in (*ij.COLUMNS, "external_torque_nm")))
    with pytest.raises(ValueError, match="not identifiable") as err:
        ij.fit_joint(log, models.pma_joint(desc, "elbow", desc.model))
    assert "\n" not in str(err.value)


def test_excitation_stays_off_the_stops(desc):
    lo, hi = models.joint_limits(desc.model)[desc.names.index("shoulder")]
    reference = ij.excitation(desc, "shoulder", duration=20.0, seed=5)
    assert reference.shape == (20000, 3)
    assert (reference[0] == reference[1]).all() and reference[-1, 1] == 0.0   # at rest at both ends
    peak = np.abs(reference[:, 0] - (lo + hi) / 2).max()
    assert peak == pytest.approx(ij.EXCITATION_FRACTION * (hi - lo) / 2, rel=1e-9)
    with pytest.raises(ValueError, match="half range"):
        ij.excitation(desc, "shoulder", amplitude=0.9 * (hi - lo) / 2)
    with pytest.raises(ValueError, match="unknown joint 'nope'"):
        ij.excitation(desc, "nope")
    # A motor joint's excitation spans its own limits the same way.
    lo, hi = models.joint_limits(desc.model)[desc.names.index("base")]
    base = ij.excitation(desc, "base", duration=20.0)
    assert np.abs(base[:, 0] - (lo + hi) / 2).max() == pytest.approx(ij.EXCITATION_FRACTION * (hi - lo) / 2, rel=1e-9)
