"""Gain tuning and perturbed plants: the tuner never reports worse than the description's
gains, its gains file loads back, and perturbations scale exactly what they name, in the
plant only."""

from dataclasses import asdict

import numpy as np
import pytest

from pneumarm import description, kinematics, trajectory, tuning
from pneumarm.description import perturbed, physical_parameters


def test_perturb_scales_only_the_named_parameters_of_the_plant(desc):
    d = perturbed(desc, {"joints.*.coulomb_friction": 1.5, "joints.hand.left.pulley_radius": 0.5})
    for j in desc.names:
        assert d.plant.joint(j).coulomb_friction == pytest.approx(1.5 * 0.3)
        assert d.model.joint(j).coulomb_friction == 0.3 and d.plant.joint(j).viscous_friction == 0.05
    assert d.plant.joint("hand").left.pulley_radius == pytest.approx(0.5 * 0.02)
    assert d.plant.joint("hand").right.pulley_radius == 0.02 and d.model.joint("hand").left.pulley_radius == 0.02
    assert desc.plant.joint("elbow").coulomb_friction == 0.3, "the original is not changed"
    with pytest.raises(ValueError, match="friction.nope"):
        perturbed(desc, {"friction.nope": 1.1})
    with pytest.raises(ValueError, match="must be finite and > 0"):
        perturbed(desc, {"joints.*.coulomb_friction": float("nan")})
    with pytest.raises(ValueError, match="not a number"):
        perturbed(desc, {"joints.base.actuator": 1.1})


def test_every_physical_parameter_exists_and_scales(desc):
    keys = physical_parameters(desc)
    assert "valves.long.time_constant" in keys and "joints.elbow.left.pre_contraction" in keys
    assert not any(k.startswith(("kinematics", "pneumatics")) for k in keys)
    d = perturbed(desc, {k: 1.01 for k in keys})
    model, plant = description.leaves(desc.plant.canonical), description.leaves(d.plant.canonical)
    for k in keys:
        assert plant[k] == pytest.approx(1.01 * model[k], rel=1e-12, abs=0.0)


def test_tuning_is_never_worse_than_the_description_and_writes_a_config(desc, tmp_path):
    result = tuning.tune(desc, "pid", 3, tmp_path, progress=False)
    ref = trajectory.from_description(desc, kinematics.tracked(desc))
    default = np.max([tuning.joint_errors(p, "pid", ref.reference, seed=k, start=ref.path_start, plant=name)
                      for k, (_, name, p, _) in enumerate(tuning.spread(desc))], axis=0)
    joints = result["joints"]
    for i, n in enumerate(desc.names):
        assert result["description_score_deg"][n] == pytest.approx(default[i], rel=1e-12)
        assert joints[n]["best_alone_deg"] <= default[i] + 1e-12
        assert max(joints[n]["per_plant_deg"]) == pytest.approx(joints[n]["score_deg"])
    assert sum(j["score_deg"] for j in joints.values()) <= default.sum() + 1e-9
    tuned = description.load(tmp_path / "gains.toml")
    for n in desc.names:
        assert asdict(tuned.controllers.gains["pid"][n]) == pytest.approx(result["joints"][n]["gains"], rel=1e-5)
    with pytest.raises(ValueError, match="trials = 0"):
        tuning.tune(desc, "pid", 0)


def test_accurate_preset_loads_by_name_and_changes_only_gains(desc):
    accurate = description.load("accurate")
    assert accurate.controllers.gains["npsmc"] != desc.controllers.gains["npsmc"]
    assert accurate.model.canonical == desc.model.canonical and accurate.plant.canonical == desc.plant.canonical
    assert accurate.experiments == desc.experiments and accurate.control == desc.control
    with pytest.raises(ValueError, match="presets: accurate"):
        description.load("no-such-preset")
    robust_spread = tuning.spread(desc, robust=True)
    assert len(robust_spread) == len(tuning.spread(desc)) + 3
    assert [w for *_, w in robust_spread] == [1.0] * 5 + [tuning.ROBUST_WEIGHT] * 3
    assert all(p.model is desc.model for _, _, p, _ in robust_spread), "the spread perturbs the plant only"
