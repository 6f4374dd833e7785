"""The whole identification loop on a plant with hidden parameters: excite, log, fit, write
``model.toml``; the model it writes carries the plant's values (the truth is the overrides
the plant was built with, not anything the fits compute)."""


import numpy as np
import pytest

from pneumarm import description, models
from pneumarm.cli import main
from pneumarm.identify import joint as joint_id

HIDDEN = ["plant.valve.time_constant=0.042", "plant.valve.transport_delay=0.007",
          "plant.joints.elbow.coulomb_friction=0.45", "plant.payload.mass=0.35",
          "plant.muscles.mas20_300.force_scale=1.1", "plant.muscles.mas20_300.hysteresis_half_width=0.0",
          "plant.joints.base.coulomb_friction=0.2"]


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    logs, out = tmp_path_factory.mktemp("logs"), tmp_path_factory.mktemp("identified")
    sets = [a for s in HIDDEN for a in ("--set", s)]
    assert main(["identify", "excite", "--joint", "elbow", "--duration", "30", "--out", str(logs), "--quiet", *sets]) == 0
    assert main(["identify", "excite", "--joint", "base", "--duration", "30", "--out", str(logs), "--quiet", *sets]) == 0
    assert main(["identify", "excite", "--muscle", "mas20_300", "--out", str(logs), "--quiet", *sets]) == 0
    assert main(["identify", "all", "--quiet", "--muscle", f"mas20_300={logs / 'muscle_mas20_300.csv'}",
                 "--valve", f"default={logs / 'valve_elbow_left.csv'}", "--joint", f"elbow={logs / 'joint_elbow.csv'}",
                 "--joint", f"base={logs / 'joint_base.csv'}", "--out", str(out)]) == 0
    return description.load(out / "model.toml"), description.load(None, HIDDEN)


def test_the_written_model_carries_the_hidden_plant(identified):
    model, truth = identified[0].model, identified[1]
    elbow = model.joint("elbow")
    assert elbow.left.valve.time_constant == pytest.approx(0.042, rel=0.02)
    assert elbow.left.valve.transport_delay == pytest.approx(0.007, abs=1e-9)
    assert elbow.coulomb_friction == pytest.approx(0.45, rel=0.05)
    assert model.payload.mass == pytest.approx(0.35, rel=0.02)   # the elbow's J and G and the base's J agree
    # The motor joint: its friction, and b0 from the identified model is the plant's.
    assert model.joint("base").coulomb_friction == pytest.approx(0.2, rel=0.02)
    b_motor = models.nominal_input_gain(identified[0], "base")
    assert b_motor == pytest.approx(models.motor_plant(truth, "base").input_gain, rel=0.02)
    # The plant's muscles have no loop; the elbow's fit found none and wrote so.
    assert elbow.left.muscle.hysteresis_half_width == pytest.approx(0.0, abs=joint_id.HYSTERESIS_RESOLUTION)
    fitted, real = models.muscle(elbow.left.muscle), models.muscle(truth.plant.joint("elbow").left.muscle)
    for eps in np.linspace(0.0, 0.2, 9):
        for p in (2e5, 4e5, 6e5):
            assert fitted.force(eps, p) == pytest.approx(real.force(eps, p), rel=0.02, abs=5.0)
    # The controllers' input gain b0 from the identified model is the plant's (datasheet: 10 % off).
    b_identified = models.pma_joint(identified[0], "elbow", model).input_gain(0.0)
    b_true = models.pma_joint(truth, "elbow", truth.plant).input_gain(0.0)
    b_datasheet = models.pma_joint(truth, "elbow", truth.model).input_gain(0.0)
    assert b_identified == pytest.approx(b_true, rel=0.02) and abs(b_datasheet / b_true - 1) > 0.05


def test_identify_all_refuses_what_it_cannot_use(tmp_path):
    with pytest.raises(ValueError, match="needs at least one"):
        from pneumarm.identify import loop
        loop.identify_all([], [], [], [], tmp_path)
    with pytest.raises(ValueError, match="muscle types mas20_600, mas20_300"):
        loop.identify_all([], ["mas40=x.csv"], [], [], tmp_path)
    with pytest.raises(ValueError, match="must look like NAME=FILE"):
        loop.identify_all([], [], ["default"], [], tmp_path)


def test_npsmc_from_the_identified_model_does_no_worse_on_the_hidden_plant(identified, tmp_path):
    """The set-point test on the hidden plant (the same plant for both: the identified model
    replaces only what the controllers believe)."""
    import dataclasses

    from pneumarm.experiments import setpoint
    model, truth = identified
    built = dataclasses.replace(model, plant=truth.plant)
    models.check(built)
    before = setpoint.run(truth, ["npsmc"], tmp_path / "datasheet", progress=False)["controllers"]["npsmc"]
    after = setpoint.run(built, ["npsmc"], tmp_path / "identified", progress=False)["controllers"]["npsmc"]
    assert after["overshoot_percent"] <= before["overshoot_percent"]
    assert after["steady_state_error_deg"] <= before["steady_state_error_deg"]


@pytest.mark.parametrize("argv", [
    ["identify", "muscle", "/no/such.csv"], ["identify", "valve", "/no/such.csv"],
    ["identify", "joint", "/no/such.csv", "--joint", "elbow"], ["identify", "excite", "--joint", "knee"],
    ["identify", "excite", "--joint", "elbow", "--duration", "0"], ["identify", "excite", "--muscle", "mas40"],
    ["identify", "all", "--joint", "elbow"], ["identify", "all"],
])
def test_identify_bad_input_is_one_line_exit_2(argv, tmp_path):
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", *argv, "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
