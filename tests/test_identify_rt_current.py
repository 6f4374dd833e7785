"""A motor's torque constant and resistance from the runtime's own log: the base's designed
excitation run through the real-time runtime (``pneumarm identify excite --joint base --io
sim``: pneumarm-rt on the simulated arm in-process, 12 s in real time) on an arm whose plant
has the reference current sensor (``defaults.toml``: 10 mA noise, 9.8 mA steps) and a base
motor whose hidden torque constant (0.033 N m/A) and resistance (2.3 Ω) are not the
datasheet's (0.03, 2 Ω); then ``pneumarm identify joint log.mcap``.

The truth is what the plant was built with (the overrides, by hand: N k_t = 50 × 0.033 =
1.65 N m/A, stall gain 1.65 / 2.3 N m/V), never the fit.
"""

import json

import pytest
from mcap.writer import CompressionType, Writer

from pneumarm import description, models, runtime
from pneumarm.cli import main
from pneumarm.identify import loop
from test_identify_mcap import _cli, excite_through_runtime

HIDDEN = ["plant.joints.base.torque_constant=0.033", "plant.joints.base.resistance=2.3",
          "plant.joints.base.coulomb_friction=0.2", "plant.joints.base.viscous_friction=0.05",
          "plant.payload.mass=0.35", "plant.current_sensor.present=true"]
SETS = [a for s in HIDDEN for a in ("--set", s)]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    return excite_through_runtime(tmp_path_factory.mktemp("excite_rt_base"), "base", HIDDEN)


def test_the_runtime_logs_the_current(run_folder):
    """The spec carries the plant's sensor (the model has none); the log has the base's current
    every cycle, within the sensor's ±20 A and on its 9.8 mA steps, and none for the pairs."""
    spec = json.loads((run_folder / "spec.json").read_text())
    assert spec["plant"][0]["current_sensor"] == {"range": 20.0, "noise_std": 0.01, "resolution": 0.0098}
    assert "current_sensor" not in spec["joints"][0]["model"]
    log = runtime.read_log(run_folder / "log.mcap")
    current = log["current"][:, 0]
    assert log["cycles"] == 12_000 and abs(current).max() <= 20.0 and abs(current).max() > 1.0
    steps = current / 0.0098
    assert abs(steps - steps.round()).max() < 1e-6
    assert (log["current"][:, 1:] != log["current"][:, 1:]).all()   # NaN: the pairs have no current


def test_torque_constant_and_resistance_from_the_runtime_log(run_folder, tmp_path):
    assert main(["identify", "joint", str(run_folder / "log.mcap"), "--joint", "base", "--out", str(tmp_path),
                 "--quiet", *SETS]) == 0
    result = json.loads((tmp_path / "joint_fit.json").read_text())
    e = result["electrical"]
    assert result["stall_gain_from"] == "current"
    assert e["resistance_ohm"]["value"] == pytest.approx(2.3, rel=0.02)
    assert e["torque_constant_nm_per_a"]["value"] == pytest.approx(0.033, rel=0.02)
    assert e["stall_gain_nm_per_v"]["value"] == pytest.approx(50 * 0.033 / 2.3, rel=0.02)
    truth = models.motor_plant(description.load(None, HIDDEN), "base")   # the plant's motor
    assert result["identified"]["input_gain"]["value"] == pytest.approx(truth.input_gain, rel=0.02)
    # Cycle k logs period k-1's mean current: the last cycle has no period's reading after it.
    assert result["samples"] == 11_999 and "log.mcap (joint base)" in result["log"]


def test_a_motor_excitation_through_the_runtime_stays_within_half_its_voltage():
    """The datasheet's base at the default amplitude needs more than its 24 V (it would fall
    30 degrees behind and the runtime stop it): the runtime's excitation is the same multi-sine,
    scaled; a pair's is left as it is."""
    from pneumarm.identify import joint as ij
    desc = description.load(None, HIDDEN)
    full, scaled = ij.excitation(desc, "base", 12.0), loop.runtime_excitation(desc, "base", 12.0)
    centre = full[0, 0]
    ratio = abs(scaled[:, 0] - centre).max() / abs(full[:, 0] - centre).max()
    assert 0 < ratio < 1 and abs((scaled[:, 0] - centre) - ratio * (full[:, 0] - centre)).max() < 1e-12
    j = desc.model.joint("base")
    load = models.joint_loads(desc, desc.model)[0]
    k = j.gear_ratio * j.torque_constant / j.resistance
    volts = (((load.inertia + j.gear_ratio ** 2 * j.rotor_inertia) * scaled[:, 2]
              + (j.viscous_friction + j.gear_ratio * j.torque_constant * k) * scaled[:, 1]) / k
             + (j.coulomb_friction + load.gravity_torque) / k)
    assert abs(volts).max() == pytest.approx(loop.RUNTIME_VOLTAGE_MARGIN * j.voltage_limit, rel=1e-9)
    assert (loop.runtime_excitation(desc, "elbow", 12.0) == ij.excitation(desc, "elbow", 12.0)).all()


def _with_null_current(source, target, cycle: int) -> None:
    """A copy of the runtime log ``source`` whose cycle ``cycle`` has no base current."""
    log = runtime.read_log(source)
    from mcap.reader import make_reader
    with open(source, "rb") as f, open(target, "wb") as g:
        w = Writer(g, compression=CompressionType.NONE)
        w.start(profile="pneumarm", library="test")
        reader = make_reader(f)
        channels = {}
        for schema, channel, message in reader.iter_messages():
            if channel.id not in channels:
                sid = w.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, sid)
            data = message.data
            if channel.topic == runtime.CYCLE_TOPIC:
                m = json.loads(data)
                if m["k"] == cycle:
                    m["current"][0] = None
                data = json.dumps(m).encode()
            w.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        w.add_metadata("pneumarm", log["metadata"])
        w.finish()


def test_bad_current_logs_one_line_exit_2(run_folder, tmp_path):
    holed = tmp_path / "holed.mcap"
    _with_null_current(run_folder / "log.mcap", holed, 100)
    cases = [   # cycle 100's reading is period 99's: the 100th sample of the fit
        (["identify", "joint", str(holed), "--joint", "base", *SETS], "current_a is not a finite number at sample 100"),
    ]
    for argv, message in cases:
        p = _cli(*argv, "--out", str(tmp_path / "o"))
        err = p.stderr.strip()
        assert p.returncode == 2 and "\n" not in err and message in err and "Traceback" not in err, (argv, err)
