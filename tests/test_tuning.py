"""Gain tuning and perturbed plants: the tuner never reports worse than the description's
gains, its gains file loads back, and perturbations scale exactly what they name, in the
plant only."""

import math
import signal
import subprocess
import sys
import time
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


def test_score_adds_saturation_and_chattering_to_the_error_as_documented():
    """A hand-made run of two joints, T = 1 ms, 1000 samples, command range [-2, 2]."""
    k, t = 1000, 1e-3
    ref = trajectory.JointReference(path=None, reference=np.zeros((k, 2, 3)), orientation=np.eye(3), path_start=500)
    angle = np.zeros((k, 2))
    angle[100, 0] = np.radians(5.0)     # before the path: the approach, at its weight
    angle[700, 0] = np.radians(0.3)     # on the path: the error
    angle[800, 1] = np.radians(-0.2)
    command = np.zeros((k, 2))
    command[:250, 0] = 2.0              # a quarter of the time at the upper limit
    command[::2, 1] = 1.0               # 0 -> 1 -> 0 ...: 999 unit steps in 1 s, a quarter range each
    run = {"stable": True, "angle": angle, "reference": np.zeros((k, 2)), "command": command}
    limits = np.array([[-2.0, 2.0], [-2.0, 2.0]])
    got = tuning.joint_scores(run, ref, limits, t, abort_error=np.radians(30))
    chatter0 = (2.0 / 4.0) / (k * t)    # one step of 2 at the end of the saturated quarter
    chatter1 = (999 / 4.0) / (k * t)
    assert got[0] == pytest.approx(0.3 + 5.0 * tuning.APPROACH_WEIGHT + 0.25 * tuning.SATURATION_WEIGHT
                                   + chatter0 * tuning.CHATTER_WEIGHT)
    assert got[1] == pytest.approx(0.2 + chatter1 * tuning.CHATTER_WEIGHT)
    # Joint 0 passes a 4 deg abort error at sample 100 of 1000: 1000 x (2 - 0.1).
    assert list(tuning.joint_scores(run, ref, limits, t, abort_error=np.radians(4))) == [1900.0, got[1]]
    # A run that did not finish: the joint that ended it takes the whole score, the other a tenth.
    bystander = tuning.UNSTABLE_SCORE * tuning.BYSTANDER_FRACTION
    unfinished = {**run, "stable": False, "completed": k}
    assert list(tuning.joint_scores(unfinished, ref, limits, t, 1.0)) == [tuning.UNSTABLE_SCORE, bystander], \
        "no fault named: the largest error (joint 0's 5 deg) ended it"
    stopped = {**unfinished, "safety": {"first_fault": {"joint": "b", "reason": "velocity_limit"}}}
    assert list(tuning.joint_scores(stopped, ref, limits, t, 1.0, ["a", "b"])) == [bystander, tuning.UNSTABLE_SCORE]
    # Stopped a quarter of the way: 1000 x 1.75, the bystander 175.
    early = {**stopped, "completed": k // 4}
    assert list(tuning.joint_scores(early, ref, limits, t, 1.0, ["a", "b"])) == [175.0, 1750.0]
    assert tuning.BYSTANDER_FRACTION < 1


def test_a_gain_sets_score_is_its_worst_finished_case_plus_every_failure_at_full_weight():
    """Three cases of two joints, weights 1, 1 and 0.02: joint 0 finishes two (3 and 7 deg) and
    fails the light one late (1100); joint 1 finishes all three (the light one's 40 deg counts
    0.8) and is the bystander of none."""
    cases = [tuning.Case(str(i), "decoupled", None, None, w, i) for i, w in enumerate((1.0, 1.0, 0.02))]
    table = np.array([[3.0, 2.0], [7.0, 5.0], [1100.0, 40.0]])
    assert list(tuning.worst(cases, table)) == [7.0 + 1100.0, 5.0]
    twice = np.array([[3.0, 2.0], [1500.0, 150.0], [1100.0, 40.0]])
    assert list(tuning.worst(cases, twice)) == [3.0 + 1500.0 + 1100.0, 2.0 + 150.0], "each failure adds"


def test_validation_cases_share_no_path_plant_or_seed_with_training(desc):
    training = tuning.training_set(desc)
    validation, skipped = tuning.validation_set(desc)
    assert skipped == [] and len(validation) == 6
    train_refs = {c.reference.reference.tobytes() for c in training}
    assert all(c.reference.reference.tobytes() not in train_refs for c in validation), "other paths"
    assert not {c.seed for c in training} & {c.seed for c in validation}, "other noise seeds"
    train_plants = [c.desc.plant.canonical for c in training]
    assert all(c.desc.plant.canonical not in train_plants for c in validation), "other plants"
    assert all(c.desc.model.canonical == desc.model.canonical for c in training + validation), "plant only"
    lemniscate = description.apply_overrides(desc, ["experiments.tracking.path=lemniscate"])
    assert validation[0].reference.reference == pytest.approx(
        trajectory.from_description(lemniscate, kinematics.tracked(lemniscate)).reference)


@pytest.fixture(scope="module")
def planar():
    return description.load("examples/planar_2dof.toml")


def test_tune_chooses_on_validation_and_records_its_study_and_provenance(planar, tmp_path):
    import optuna
    result = tuning.tune(planar, "pid", 3, tmp_path, progress=False, provenance={"command": ["test"]})
    storage = tuning.open_storage(str(tmp_path / "study.log"), None)
    for n in planar.names:
        trials = optuna.load_study(study_name=tuning.study_name("pid", n), storage=storage).trials
        assert [t.state.name for t in trials] == ["COMPLETE"] * 3
        assert trials[0].params == asdict(planar.controllers.gains["pid"][n]), "the description's gains first"
        assert result["joints"][n]["best_trial_deg"] == min(t.value for t in trials)
    labels = [c["label"] for c in result["candidates"]]
    assert "the description's gains" in labels
    totals = {c["label"]: c["validation_total_deg"] for c in result["candidates"]}
    assert result["chosen"] == min(totals, key=totals.get)
    assert sum(j["validation_deg"] for j in result["joints"].values()) == pytest.approx(totals[result["chosen"]])
    assert result["provenance"] == {"command": ["test"], "seed": 0, "budget": 3, "robust": False, "workers": 1,
                                    "storage": "study.log (journal file in --out)", "battery": False,
                                    "around": None, "combine": tuning.COMBINE_CANDIDATES}
    assert len(result["training"]) == 5 and len(result["validation"]) == 3
    assert [p.split(":")[0] for p in result["validation_paths_left_out"]] == ["lemniscate"], "beyond a 2R's reach"
    tuned = description.load(["examples/planar_2dof.toml", tmp_path / "gains.toml"])
    for n in planar.names:
        assert asdict(tuned.controllers.gains["pid"][n]) == pytest.approx(result["joints"][n]["gains"], rel=1e-5)
    with pytest.raises(ValueError, match="trials = 0"):
        tuning.tune(planar, "pid", 0, tmp_path)
    with pytest.raises(ValueError, match="another description"):
        tuning.create_studies(description.apply_overrides(planar, ["friction.coulomb=0.2"]), "pid",
                              storage, 3, False)


@pytest.mark.parametrize("backend", ["journal file", "postgresql"])
def test_two_workers_share_a_study_and_a_killed_one_loses_only_its_trial(planar, tmp_path, backend, request):
    import optuna
    url = str(tmp_path / "study.log") if backend == "journal file" else request.getfixturevalue("postgres_url")
    storage = tuning.open_storage(url, None)
    budget = 8
    tuning.create_studies(planar, "pid", storage, budget, False)
    cmd = [sys.executable, "-m", "pneumarm.cli", "tune-worker", "--controller", "pid", "--storage", url,
           "--config", "examples/planar_2dof.toml", "--quiet"]
    survivor = subprocess.Popen([*cmd, "--seed", "1"], stdout=subprocess.DEVNULL)
    victim = subprocess.Popen([*cmd, "--seed", "2"], stdout=subprocess.DEVNULL)
    study = optuna.load_study(study_name=tuning.study_name("pid", "shoulder"), storage=storage)
    deadline = time.monotonic() + 120
    while len([t for t in study.get_trials() if t.state.name == "COMPLETE"]) < 3 and time.monotonic() < deadline:
        time.sleep(0.2)
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    assert survivor.wait(timeout=300) == 0
    for n in planar.names:
        trials = optuna.load_study(study_name=tuning.study_name("pid", n), storage=storage).trials
        states = [t.state.name for t in trials]
        assert states.count("COMPLETE") >= budget, "the survivor finished the budget"
        assert states.count("RUNNING") <= 1 and states.count("COMPLETE") + states.count("RUNNING") == len(trials)
        assert len({t.number for t in trials}) == len(trials)
        points = [tuple(sorted(t.params.items())) for t in trials if t.state.name == "COMPLETE"]
        assert len(set(points)) == len(points), "no point tried twice"
        assert all(math.isfinite(t.value) for t in trials if t.state.name == "COMPLETE")


def test_storage_that_cannot_be_opened_is_one_line(tmp_path):
    with pytest.raises(ValueError, match="--storage = 'sqlite:////no/such/dir/x.db' cannot be opened"):
        tuning.open_storage("sqlite:////no/such/dir/x.db", None)
    with pytest.raises(ValueError, match="does not exist"):
        tuning.open_storage(str(tmp_path / "nope" / "study.log"), None)
    with pytest.raises(ValueError, match="no study 'pneumarm-pid-shoulder'"):
        tuning.load_studies(description.load("examples/planar_2dof.toml"), "pid",
                            tuning.open_storage(str(tmp_path / "empty.log"), None))


def test_accurate_preset_loads_by_name_and_changes_only_gains(desc):
    accurate = description.load("accurate")
    assert accurate.controllers.gains["npsmc"] != desc.controllers.gains["npsmc"]
    assert accurate.model.canonical == desc.model.canonical and accurate.plant.canonical == desc.plant.canonical
    assert accurate.experiments == desc.experiments and accurate.control == desc.control
    with pytest.raises(ValueError, match="presets: accurate"):
        description.load("no-such-preset")
    robust_spread = tuning.training_set(desc, robust=True)
    assert len(robust_spread) == len(tuning.training_set(desc)) + 3
    assert [c.weight for c in robust_spread] == [1.0] * 5 + [tuning.ROBUST_WEIGHT] * 3
    assert all(c.desc.model is desc.model for c in robust_spread), "the spread perturbs the plant only"


def test_battery_spread_trains_on_every_scorecard_plant_axis_at_both_ends(desc):
    """Independent truth: the scorecard's own plants (experiments.evaluate.plant_case)."""
    from pneumarm.experiments import evaluate
    training = tuning.training_set(desc, battery=True)
    plants = {c.plant: [] for c in training}
    for c in training:
        plants[c.plant].append(c.desc.plant.canonical)
    for name in evaluate.PLANT_FACTORS:
        assert evaluate.plant_case(desc, name).plant.canonical in plants["decoupled"], name
    for name in ("nominal", "lag_0.5", "delay_2", "payload_3"):
        assert evaluate.plant_case(desc, name).plant.canonical in plants["mujoco"], name
    assert evaluate.plant_case(desc, "payload_3").plant.payload.mass == pytest.approx(3 * desc.plant.payload.mass)
    assert all(c.desc.model.canonical == desc.model.canonical for c in training), "the plant only"
    step = training[-1]
    assert step.weight == tuning.STEP_WEIGHT and step.plant == "mujoco"
    assert step.reference.reference == pytest.approx(evaluate.reference(desc, "step_60").reference)
    assert len(step.reference.reference) - step.reference.path_start == 2000, "scored on the last 2 s"
    assert len({c.seed for c in training}) == len(training)


def test_battery_validation_shares_no_path_plant_or_seed_with_training_or_the_scorecard(desc):
    from pneumarm.experiments import evaluate
    training = tuning.training_set(desc, battery=True)
    validation, skipped = tuning.validation_set(desc, battery=True)
    assert skipped == [] and len(validation) == 8
    assert not {c.seed for c in training} & {c.seed for c in validation}
    train_refs = {c.reference.reference.tobytes() for c in training}
    assert all(c.reference.reference.tobytes() not in train_refs for c in validation)
    scorecard = [evaluate.plant_case(desc, p).plant.canonical for p in evaluate.PLANTS]
    train_plants = [c.desc.plant.canonical for c in training]
    for c in validation:
        assert c.desc.plant.canonical not in train_plants and c.desc.plant.canonical not in scorecard, c.label
    assert not set(tuning.BATTERY_RANDOM_SEEDS + tuning.BATTERY_VALIDATION_SEEDS) & set(evaluate.RANDOM_SEEDS.values())


def test_search_around_the_gains_is_a_factor_each_way_within_the_global_ranges(desc):
    own = asdict(desc.controllers.gains["npsmc"]["wrist"])
    got = tuning.search_ranges(desc, "npsmc", "wrist", 4.0)
    assert got["kp"] == pytest.approx((own["kp"] / 4, own["kp"] * 4))
    assert got["kd"] == pytest.approx((own["kd"] / 4, tuning.SEARCH["npsmc"]["kd"][1])), "clipped at the range"
    assert tuning.search_ranges(desc, "npsmc", "wrist", None) == tuning.SEARCH["npsmc"]
    with pytest.raises(ValueError, match="around = 1.0"):
        tuning.search_ranges(desc, "npsmc", "wrist", 1.0)


def _ship_gains():
    """scripts/ship_gains.py loaded from its file (scripts/ never goes on sys.path: its
    numbers.py would shadow the standard library's)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("ship_gains", tuning.__file__.rsplit("python", 1)[0]
                                                  + "scripts/ship_gains.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_ship_gains_replaces_one_table_in_place_and_refuses_bad_arguments(tmp_path):
    ship = _ship_gains()
    text = ("# head\n[controllers.pid.gains]   # comment kept\nbase = { kp = 1.0 }\nelbow = { kp = 2.0 }\n"
            "[controllers.psmc.gains]\nbase = { kp = 3.0 }\n")
    got = ship.replace_gains(text, "pid", {"base": {"kp": 10.0, "kd": 0.5}})
    assert got == ("# head\n[controllers.pid.gains]   # comment kept\nbase = { kp = 10.0, kd = 0.5 }\n"
                   "[controllers.psmc.gains]\nbase = { kp = 3.0 }\n")
    assert ship.replace_gains(got, "psmc", {"hand": {"kp": 4.0}}).endswith("[controllers.psmc.gains]\nhand = { kp = 4.0 }\n")
    with pytest.raises(ValueError, match="no \\[controllers.adrc.gains\\] table"):
        ship.replace_gains(text, "adrc", {})
    for bad, says in ((["--trials", "0"], "--trials = 0: must be >= 1"), (["--around", "1"], "--around = 1.0: must be > 1")):
        p = subprocess.run([sys.executable, "scripts/ship_gains.py", *bad, "--out", str(tmp_path)],
                           capture_output=True, text=True, cwd=tuning.__file__.rsplit("python", 1)[0])
        assert p.returncode == 2 and p.stderr.strip() == f"ship_gains: {says}"


def test_a_validation_tie_goes_to_the_lower_training_total():
    """Two candidates unstable on the same validation case score the same there: the one
    with fewer training failures wins (hand-made score tables, weights 1)."""
    case = tuning.Case("c", "decoupled", None, None, 1.0, 0)
    a = {"training": np.array([[1000.0, 100.0]]), "validation": np.array([[1000.0, 0.2]])}
    b = {"training": np.array([[100.0, 100.0]]), "validation": np.array([[1000.0, 0.2]])}
    c = {"training": np.array([[1000.0, 1000.0]]), "validation": np.array([[0.3, 0.2]])}
    assert min([a, b], key=lambda r: tuning.choice_key([case], [case], r)) is b
    assert min([a, b, c], key=lambda r: tuning.choice_key([case], [case], r)) is c, "validation first"


def test_the_battery_preset_is_its_provenance_and_one_budget_served_every_controller(desc):
    import json
    from importlib import resources
    preset = description.load("battery")
    prov = json.loads(resources.files("pneumarm").joinpath("data/gains_battery.json").read_text())
    assert set(prov) == set(description.GAINS)
    for kind, r in prov.items():
        for n in desc.names:
            assert asdict(preset.controllers.gains[kind][n]) == pytest.approx(r["joints"][n]["gains"], rel=1e-5)
        assert r["provenance"]["battery"] and r["provenance"]["command"][:2] == ["python", "scripts/ship_gains.py"]
        assert min(r["finished_trials"].values()) >= r["budget"]
        totals = {c["label"]: (c["validation_total_deg"], c["training_total_deg"]) for c in r["candidates"]}
        assert r["chosen"] == min(totals, key=totals.get), "the lowest validation total, ties by training"
    assert len({r["budget"] for r in prov.values()}) == 1 and len({r["provenance"]["around"] for r in prov.values()}) == 1
    assert preset.model.canonical == desc.model.canonical and preset.plant.canonical == desc.plant.canonical
    assert preset.experiments == desc.experiments and preset.control == desc.control


def test_the_robust_preset_is_its_provenance_and_its_summary_its_own(desc):
    """`--config robust` gives NPSMC the gains its provenance chose (the lowest validation
    total), tuned with the approach scored and searched within a hundredfold; the other
    controllers keep the reference arm's; its summary does not overwrite the one the docs quote."""
    import json
    from importlib import resources
    preset = description.load("robust")
    prov = json.loads(resources.files("pneumarm").joinpath("data/gains_robust.json").read_text())
    assert set(prov) == {"npsmc"}
    r = prov["npsmc"]
    for n in desc.names:
        assert asdict(preset.controllers.gains["npsmc"][n]) == pytest.approx(r["joints"][n]["gains"], rel=1e-5)
        for kind in ("pid", "psmc", "adrc"):
            assert preset.controllers.gains[kind][n] == desc.controllers.gains[kind][n]
    totals = {c["label"]: (c["validation_total_deg"], c["training_total_deg"]) for c in r["candidates"]}
    assert r["chosen"] == min(totals, key=totals.get)
    assert r["provenance"]["battery"] and r["provenance"]["around"] == 100 and min(r["finished_trials"].values()) >= r["budget"]
    ship = _ship_gains()
    assert ship.summary_file(None) == ship.summary_file("battery") == ship.SUMMARY
    assert ship.summary_file("robust") == ship.SUMMARY.with_name("ship_gains_robust.json")
