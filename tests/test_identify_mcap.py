"""Identification straight from the runtime's MCAP log: the elbow's designed excitation run
through the real-time runtime (``pneumarm identify excite --io sim``: pneumarm-rt on the
simulated arm in-process, 12 s in real time), then ``pneumarm identify joint|valve LOG.mcap``.

The truth is what the plant was built with (the overrides, and the plant pair's MuJoCo load
with the hidden payload), never the fit.
"""

import math
import subprocess
import sys

import pytest

from pneumarm import description, models
from pneumarm.cli import main
from pneumarm.identify import joint as ij
from pneumarm.identify import logs

# The valves are left as the datasheet's: with [valve] 40 % slower the holding wrist's NPSMC
# is stopped by its supervisor in the runtime (though not in plants.simulate_joint).
HIDDEN = ["plant.joints.elbow.coulomb_friction=0.45", "plant.payload.mass=0.35",
          "plant.muscles.mas20_300.hysteresis_half_width=12.0"]
SETS = [a for s in HIDDEN for a in ("--set", s)]


def excite_through_runtime(out, joint: str, hidden: list[str]):
    """``pneumarm identify excite --joint JOINT --io sim`` for 12 s on the plant ``hidden``
    overrides into ``out``; returns ``out``, which holds its log and spec."""
    assert main(["identify", "excite", "--joint", joint, "--duration", "12", "--io", "sim", "--out", str(out),
                 "--quiet", *[a for s in hidden for a in ("--set", s)]]) == 0
    assert (out / "log.mcap").is_file() and (out / "spec.json").is_file()
    return out


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    return excite_through_runtime(tmp_path_factory.mktemp("excite_rt"), "elbow", HIDDEN)


def _truth() -> dict[str, float]:
    desc = description.load(None, HIDDEN)
    pair = models.pma_joint(desc, "elbow")   # the plant's
    g0, g90 = pair.gravity(0.0), pair.gravity(math.pi / 2)
    return {"inertia": pair.inertia, "gravity_torque": math.hypot(g0, g90), "gravity_angle": math.atan2(-g0, -g90),
            "input_gain": pair.input_gain(0.0), "coulomb_friction": 0.45}


def test_joint_identified_from_the_runtime_log(run_folder, tmp_path):
    assert main(["identify", "joint", str(run_folder / "log.mcap"), "--joint", "elbow", "--out", str(tmp_path),
                 "--quiet", *SETS]) == 0
    import json
    result = json.loads((tmp_path / "joint_fit.json").read_text())
    found = {k: v["value"] for k, v in result["identified"].items()}
    for key, value in _truth().items():
        assert found[key] == pytest.approx(value, rel=0.05 if "friction" in key else 0.02), key
    assert result["hysteresis"]["identified"] and result["hysteresis"]["value_n"] == pytest.approx(12.0, rel=0.02)
    assert result["samples"] == 12_000 and "log.mcap (joint elbow)" in result["log"]


def test_the_mcap_and_its_csv_export_give_the_same_fit(run_folder, tmp_path):
    """``pneumarm log export RUN --joint`` writes the columns the MCAP reader takes: the
    same log, the same numbers (the CSV holds every float exactly)."""
    desc = description.load(None, HIDDEN)
    assert main(["log", "export", str(run_folder), "--joint", "elbow", "--out", str(tmp_path), "--quiet"]) == 0
    from_csv = ij.read_joint_csv(tmp_path / "joint_elbow.csv")
    from_mcap = logs.read_joint(run_folder, desc, "elbow")
    for field in ("time", "angle", "pressure_left", "pressure_right"):
        assert (getattr(from_csv, field) == getattr(from_mcap, field)).all(), field
    pair = models.pma_joint(desc, "elbow", desc.model)
    a, b = (ij.fit_joint(log, pair, hysteresis_stroke=0.004) for log in (from_csv, from_mcap))
    assert (a.inertia, a.coulomb_friction, a.hysteresis["value_n"]) == (b.inertia, b.coulomb_friction, b.hysteresis["value_n"])


def test_valve_identified_from_the_runtime_log(run_folder, tmp_path):
    """The elbow's valves are the plant's ``[valve]``: 30 ms lag, 5 ms delay (the valve fit
    sees only the logged command and pressure)."""
    assert main(["identify", "valve", str(run_folder), "--joint", "elbow", "--side", "right", "--out", str(tmp_path),
                 "--quiet"]) == 0
    import json
    fit = json.loads((tmp_path / "valve_fit.json").read_text())
    assert fit["time_constant_s"] == pytest.approx(0.030, rel=0.02)
    assert fit["transport_delay_s"] == pytest.approx(0.005, abs=1e-9)


def _cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pneumarm.cli", *argv, "--quiet"], capture_output=True, text=True)


def test_bad_runtime_logs_one_line_exit_2(run_folder, tmp_path):
    not_mcap = tmp_path / "x.mcap"
    not_mcap.write_text("time_s,angle_rad\n")
    cases = [
        (["identify", "joint", str(not_mcap), "--joint", "elbow"], "no /pneumarm/cycle message"),
        (["identify", "joint", str(run_folder), "--joint", "knee"], "unknown joint 'knee'"),
        # The base held still while the elbow was excited: nothing to identify from.
        (["identify", "joint", str(run_folder), "--joint", "base"], "not excited"),
        # The model's motors have a current sensor, the log (run without one) no current.
        (["identify", "joint", str(run_folder), "--joint", "base", "--set", "current_sensor.present=true"],
         "no armature current in the log"),
        (["identify", "valve", str(run_folder / "log.mcap")], "name the pair with --joint"),
        (["identify", "valve", str(run_folder), "--joint", "base"], "is not a finite number"),
        (["identify", "excite", "--muscle", "mas20_300", "--io", "sim"], "only for --joint"),
        (["identify", "excite", "--joint", "elbow", "--io", "tcp://x"], "unknown I/O"),
    ]
    for argv, message in cases:
        p = _cli(*argv, "--out", str(tmp_path / "o"))
        err = p.stderr.strip()
        assert p.returncode == 2 and "\n" not in err and message in err and "Traceback" not in err, (argv, err)
