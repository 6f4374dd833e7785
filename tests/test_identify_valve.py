"""Valve identification against known truth: logs of a simulated joint whose plant valves have
a hidden lag and delay, set through the description, with measurement noise on the pressure."""

import json

import numpy as np
import pytest

from pneumarm import JointController, description, models
from pneumarm.identify import valve as iv

TAU, DELAY = 0.042, 0.007


@pytest.fixture(scope="module")
def hidden():
    """The plant's valves have τ = 42 ms and d = 7 ms; the model keeps the datasheet's."""
    return description.load(None, [f"plant.valve.time_constant={TAU}", f"plant.valve.transport_delay={DELAY}"])


def steps_run(desc, seconds=3.0, half_period=0.25, dp=1.5e5):
    """The elbow driven by commands stepping between -dp and +dp: a PID with zero gains but a
    huge proportional one, saturated, following a ±10 rad square wave it can never reach."""
    plant = models.pma_plant(desc, "elbow")
    period = desc.control.period
    n = int(round(seconds / period))
    t = np.arange(n) * period
    target = np.where((t // half_period) % 2 == 0, 10.0, -10.0)
    bang = JointController.pid(1e9, 0.0, 0.0, 0.0, period, -dp, dp)
    run = plant.simulate(bang, np.column_stack([target, np.zeros(n), np.zeros(n)]), np.zeros(n))
    assert set(np.unique(run["command"])) == {-dp, dp}
    return run


def noisy_log(desc, side, noise=200.0, seed=0):
    log = iv.log_from_simulation(steps_run(desc), desc.plant.joint("elbow").left.valve, side)
    log["pressure_pa"] = log["pressure_pa"] + np.random.default_rng(seed).normal(0.0, noise, log["pressure_pa"].size)
    return log


@pytest.mark.parametrize("side", ["left", "right"])
def test_lag_and_delay_recovered_from_a_noisy_log(hidden, tmp_path, side):
    path = iv.write_valve_csv(tmp_path / f"{side}.csv", noisy_log(hidden, side))
    fit = iv.fit_valve(iv.read_valve_csv(path))
    assert fit.time_constant == pytest.approx(TAU, rel=0.02)
    assert fit.delay_samples == 7 and fit.transport_delay == DELAY
    assert abs(fit.time_constant - TAU) < 2 * fit.time_constant_interval + 1e-9
    assert fit.rms_residual == pytest.approx(200.0, rel=0.1)
    assert fit.delay_cost_ratio > 10.0


def test_without_noise_the_model_is_the_simulator(hidden, tmp_path):
    log = iv.log_from_simulation(steps_run(hidden), hidden.plant.joint("elbow").left.valve)
    fit = iv.fit_valve(iv.ValveLog("exact", log["time_s"], log["command_pa"], log["pressure_pa"]))
    assert fit.time_constant == pytest.approx(TAU, rel=1e-9) and fit.transport_delay == DELAY
    assert fit.rms_residual < 1e-6


def test_run_writes_a_valve_type_of_a_description(hidden, tmp_path):
    path = iv.write_valve_csv(tmp_path / "log.csv", noisy_log(hidden, "left", seed=1))
    summary = iv.run(path, tmp_path / "out", name="bench")
    for name in ("valve_fit.json", "valve.toml", "valve_fit.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    assert json.loads((tmp_path / "out" / "valve_fit.json").read_text())["time_constant_s"] == summary["time_constant_s"]
    d = description.load([tmp_path / "out" / "valve.toml"], ['joints.elbow.valve="bench"'])
    v = d.model.joint("elbow").left.valve
    assert v.name == "bench" and v.time_constant == summary["time_constant_s"] and v.transport_delay == DELAY
    assert v.full_scale_pressure == 6e5   # from [valve]
    models.pma_plant(d, "elbow")           # the Rust valve accepts it


def write_rows(path, header, rows):
    path.write_text("\n".join([",".join(header)] + [",".join(map(str, r)) for r in rows]) + "\n")
    return path


def step_rows(n=200, at=0.05):
    t = np.arange(n) * 1e-3
    command = np.where(t >= at, 4e5, 3e5)
    return [[ti, ci, 3e5] for ti, ci in zip(t, command)]


HEADER = ["time_s", "command_pa", "pressure_pa"]


@pytest.mark.parametrize("header, edit, message", [
    (["time_s", "pressure_pa"], None, r"missing column 'command_pa'"),
    (["time", "command_pa", "pressure_pa"], None, r"missing column 'time_s'"),
    (HEADER, lambda r: r[:40], r"40 samples: the fit needs at least 50"),
    (HEADER, lambda r: [[x[0], 3e5, x[2]] for x in r], r"command_pa moves by 0 Pa only: the log needs steps"),
    (HEADER, lambda r: r[:10] + [r[11], r[10]] + r[12:], r":13: time_s = 0.01 after 0.011: time must increase"),
    (HEADER, lambda r: r[:10] + r[11:], r":12: time_s steps by 0.002 s .* evenly sampled"),
    (HEADER, lambda r: r[:3] + [[r[3][0], "x", r[3][2]]] + r[4:], r":5: command_pa = 'x' is not a number"),
    (HEADER, lambda r: r[:3] + [[r[3][0], r[3][1], "nan"]] + r[4:], r":5: pressure_pa = nan: must be finite"),
])
def test_bad_logs_are_one_line_naming_the_file(tmp_path, header, edit, message):
    rows = step_rows()
    path = write_rows(tmp_path / "bad.csv", header, edit(rows) if edit else rows)
    with pytest.raises(ValueError, match=message) as err:
        iv.read_valve_csv(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


def test_a_pressure_that_does_not_follow_is_refused(tmp_path):
    """A step in the command but a flat pressure: τ runs to its bound."""
    path = write_rows(tmp_path / "stuck.csv", HEADER, step_rows(400, at=0.2))
    with pytest.raises(ValueError, match=r"stuck.csv: the time constant ends on its bound \(10 s.*follow the command"):
        iv.fit_valve(iv.read_valve_csv(path))


def test_a_delay_beyond_the_scan_is_refused(hidden):
    log = iv.log_from_simulation(steps_run(hidden), hidden.plant.joint("elbow").left.valve)
    with pytest.raises(ValueError, match=r"the best delay is the scan's limit \(4 samples"):
        iv.fit_valve(iv.ValveLog("short scan", log["time_s"], log["command_pa"], log["pressure_pa"]), max_delay=0.004)
