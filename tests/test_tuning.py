"""Gain tuning and perturbed plants: the tuner never reports worse than the description's
gains, its gains file loads back, and perturbations scale exactly what they name."""

import numpy as np
import pytest

from pneumarm import description, kinematics, models, trajectory, tuning


def test_perturb_scales_only_the_named_parameters(desc):
    d = tuning.perturb(desc, {"friction.coulomb": 1.5, "joints.hand.pulley_radius": 0.5})
    assert d["friction"]["coulomb"] == pytest.approx(1.5 * desc["friction"]["coulomb"])
    assert d["joints"]["hand"]["pulley_radius"] == pytest.approx(0.5 * desc["joints"]["hand"]["pulley_radius"])
    assert d["friction"]["viscous"] == desc["friction"]["viscous"] and desc["friction"]["coulomb"] == 0.3
    with pytest.raises(ValueError, match="friction.nope"):
        tuning.perturb(desc, {"friction.nope": 1.1})
    with pytest.raises(ValueError, match="must be finite and > 0"):
        tuning.perturb(desc, {"friction.coulomb": float("nan")})


def test_every_physical_parameter_exists(desc):
    tuning.perturb(desc, {k: 1.01 for k in tuning.PHYSICAL})


def test_tuning_is_never_worse_than_the_description_and_writes_a_config(desc, tmp_path):
    result = tuning.tune(desc, "pid", 3, tmp_path, progress=False)
    ref = trajectory.from_description(desc, kinematics.arm(desc))
    default = np.max([tuning.joint_errors(desc, "pid", ref.reference, p, seed=k, start=ref.path_start, plant=name)
                      for k, (_, name, p, _) in enumerate(tuning.spread(desc))], axis=0)
    joints = result["joints"]
    for i, n in enumerate(models.JOINT_NAMES):
        assert result["description_score_deg"][n] == pytest.approx(default[i], rel=1e-12)
        assert joints[n]["best_alone_deg"] <= default[i] + 1e-12
        assert max(joints[n]["per_plant_deg"]) == pytest.approx(joints[n]["score_deg"])
    assert sum(j["score_deg"] for j in joints.values()) <= default.sum() + 1e-9
    tuned = description.load(tmp_path / "gains.toml")
    for n in models.JOINT_NAMES:
        assert tuned["controllers"]["pid"]["gains"][n] == pytest.approx(result["joints"][n]["gains"], rel=1e-5)
    with pytest.raises(ValueError, match="trials = 0"):
        tuning.tune(desc, "pid", 0)


def test_accurate_preset_loads_by_name_and_changes_only_gains(desc):
    robust = description.load("accurate")
    assert robust["controllers"]["npsmc"]["gains"] != desc["controllers"]["npsmc"]["gains"]
    assert {k: v for k, v in robust.items() if k != "controllers"} == {k: v for k, v in desc.items() if k != "controllers"}
    with pytest.raises(ValueError, match="presets: accurate"):
        description.load("no-such-preset")
    robust_spread = tuning.spread(desc, robust=True)
    assert len(robust_spread) == len(tuning.spread(desc)) + 3
    assert [w for *_, w in robust_spread] == [1.0] * 5 + [tuning.ROBUST_WEIGHT] * 3
