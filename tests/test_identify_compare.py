"""The comparison (``pneumarm identify compare``): on its hidden plant every
identified value is the plant's within 2 % (the truth is the plant the description builds
with the hidden overrides, never a fit), and the identified and the datasheet descriptions
share one plant, so the scorecard compares only what the controllers believe; the other
hidden plants are drawn within their ranges; the verdict counts a stopped run as an infinite
error (hand-made rows); the ablation swaps only the values it names, keeps the plant, and
NPSMC's design follows the swapped values as the hand-written layer says; the whole
comparison at its smoke size through the command line, on a hidden plant that is the
datasheet's own, ends with the two labs alike and writes its JSON, figure and manifest; bad
input to the subcommand is one line and exit code 2. The full run is the subcommand's
(results/identify/compare.json)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from pneumarm import cli, description, models
from pneumarm.identify import compare


@pytest.fixture(scope="module")
def model_toml(tmp_path_factory):
    return compare.identify(tmp_path_factory.mktemp("compare"))


def test_identified_values_are_the_hidden_plant(model_toml):
    table = compare._truth_table(model_toml)
    for key, row in table.items():
        if key == "input_gain":
            continue
        assert row["identified"] == pytest.approx(row["hidden"], rel=0.02), key
        assert row["hidden"] != pytest.approx(row["datasheet"], rel=0.05), key   # the datasheet is off
    for joint, row in table["input_gain"].items():
        assert abs(row["identified_error_percent"]) < 2 and abs(row["datasheet_error_percent"]) > 5, joint


def test_both_descriptions_share_the_hidden_plant(model_toml):
    datasheet = description.load(None, compare._sets())
    identified = description.load(model_toml, compare._sets())
    assert datasheet.plant.canonical == identified.plant.canonical
    assert datasheet.model.canonical != identified.model.canonical


def test_hidden_plants_are_drawn_within_their_ranges():
    assert compare.hidden_plant(0) == compare.HIDDEN
    for seed in (1, 2, 3):
        plant = compare.hidden_plant(seed)
        assert plant == compare.hidden_plant(seed)   # reproducible
        for key, (lo, hi) in compare.RANGES.items():
            assert lo - 5e-4 <= plant[key] <= hi + 5e-4, (seed, key)
        assert round(plant["valve.transport_delay"] * 1000) == pytest.approx(plant["valve.transport_delay"] * 1000)
    assert compare.hidden_plant(1) != compare.hidden_plant(2)


def _row(case, error):
    return {"case": case, "stable": error is not None, "end_effector_max_mm": error,
            "joint_max_deg": None if error is None else error / 10}


def test_no_worse_counts_a_stopped_run_as_an_infinite_error():
    # lab A: 1 and 2 mm and one stopped run; lab B: 1.5, 1.5 and 3 mm, all stable
    a = compare.statistics([_row("x/a", 1.0), _row("x/b", 2.0), _row("x/c", None)])
    b = compare.statistics([_row("x/a", 1.5), _row("x/b", 1.5), _row("x/c", 3.0)])
    assert a["stable_fraction"] == pytest.approx(2 / 3) and a["unstable"] == ["x/c"]
    assert a["end_effector_max_mm"] == {"median": 1.5, "p95": pytest.approx(1.95), "worst": 2.0}   # stable runs
    assert a["inf_aware_end_effector_mm"] == {"median": 2.0, "p95": math.inf}
    assert b["inf_aware_end_effector_mm"] == {"median": 1.5, "p95": 3.0}
    assert compare.no_worse(a, b)["all"]
    verdict = compare.no_worse(b, a)
    assert not verdict["all"] and not verdict["stable_fraction"] and not verdict["end_effector_median"]


def test_on_the_nominal_plant_both_labs_end_alike(tmp_path, monkeypatch, capsys):
    """``pneumarm identify compare --smoke``, the hidden plant being the datasheet's own
    values: the identified model is the datasheet (within 2 %), both labs' tunings (same
    budget and seed) end with the same scorecard on it, and the JSON, the figure and the
    run's manifest are written into --out."""
    model = description.load().model   # the reference arm's datasheet values
    elbow, base = model.joint("elbow"), model.joint("base")
    nominal = {"valve.time_constant": elbow.left.valve.time_constant,
               "valve.transport_delay": elbow.left.valve.transport_delay, "payload.mass": model.payload.mass,
               "joints.elbow.coulomb_friction": elbow.coulomb_friction,
               "joints.elbow.viscous_friction": elbow.viscous_friction,
               "joints.base.coulomb_friction": base.coulomb_friction, "joints.base.viscous_friction": base.viscous_friction,
               "muscles.mas20_300.hysteresis_half_width": elbow.left.muscle.hysteresis_half_width}
    assert set(nominal) == set(compare.HIDDEN) and elbow.left.muscle.name == "mas20_300"
    monkeypatch.setattr(compare, "HIDDEN", nominal)   # hidden plant 0, as the subcommand draws it
    assert cli.main(["identify", "compare", "--smoke", "--jobs", "1", "--out", str(tmp_path), "--quiet"]) == 0
    assert "npsmc: stable 1/1 (datasheet) vs 1/1 (identified)" in capsys.readouterr().out
    out = tmp_path / "compare.json"
    summary = json.loads(out.read_text())
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["status"] == "complete" and sorted(manifest["files"]) == ["compare.json", "compare.png"]
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary["hidden_plants"] == {"0": nominal} and summary["cases"] == ["default/nominal"]
    for key, row in summary["identified_vs_truth"]["0"].items():
        if key != "input_gain" and row["hidden"]:
            # the base motor's Coulomb friction comes out 3.3 % low at the datasheet's 0.3 N m (a
            # finding, docs/identification.md); everything else within the 2 %
            tolerance = 4 if key == "base_coulomb_friction" else 2
            assert row["hidden"] == pytest.approx(row["datasheet"]) and row["identified_error_percent"] == \
                pytest.approx(0, abs=tolerance), key
    for joint, row in summary["identified_vs_truth"]["0"]["input_gain"].items():
        assert row["datasheet_error_percent"] == pytest.approx(0) and abs(row["identified_error_percent"]) < 2, joint
    cell = summary["per_plant"]["0"]["npsmc"]
    a, b = cell["datasheet"], cell["identified"]
    assert a["cases"] == b["cases"] == 1 and a["stable"] == b["stable"] == 1
    assert b["end_effector_max_mm"]["worst"] == pytest.approx(a["end_effector_max_mm"]["worst"], rel=0.05)
    assert set(summary["tuning"]) == {"datasheet", "identified_0"}
    names = set(description.load().names)
    assert all(set(summary["tuning"][lab]["npsmc"]["gains"]) == names for lab in summary["tuning"])


@pytest.mark.parametrize("argv, names", [
    (["--cases", "nowhere/*"], "--cases 'nowhere/*'"),
    (["--seeds", "-1"], "--seeds"),
    (["--seeds", "1", "1"], "--seeds 1 1"),
    (["--trials", "0"], "--trials"),
    (["--jobs", "0"], "--jobs"),
    (["--controller", "lqr"], "--controller"),
    (["--config", "arm.toml"], "--config"),
    (["--work", "FILE"], "--work"),
    (["--out", "FILE"], "--out"),
    (["--gains", "nowhere.toml"], "--gains 'nowhere.toml'"),
    (["--gains", "FILE"], "not TOML"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, argv, names):
    """Each bad argument is refused before any run, in one line naming it (no traceback)."""
    (tmp_path / "FILE").write_text("not a folder")
    argv = [str(tmp_path / "FILE") if a == "FILE" else a for a in argv]
    out = [] if "--out" in argv else ["--out", str(tmp_path / "o")]
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "identify", "compare", *argv, *out, "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and names in lines[0] and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "o" / "compare.json").exists()


#: A hand-written identified layer: every key of compare.GROUPS away from the datasheet.
LAYER = """[valve]
time_constant = 0.042
transport_delay = 0.007
[muscles.mas20_300]
hysteresis_half_width = 12.0
[joints.elbow]
coulomb_friction = 0.45
viscous_friction = 0.06
[joints.base]
coulomb_friction = 0.2
viscous_friction = 0.07
[payload]
mass = 0.35
"""


def _recorder():
    """A stand-in for ``compare._score``: records each run's description by its folder's name
    and scores every case stable at 1 mm."""
    seen = {}

    def score(configs, sets, controllers, cases, folder, jobs, progress):
        seen[folder.name] = description.load(configs, sets)
        return {k: [{"case": "default/nominal", "stable": True, "stopped": "", "end_effector_max_mm": 1.0,
                     "joint_max_deg": 0.1}] for k in controllers}

    return seen, score


def test_ablation_swaps_only_its_group_and_keeps_the_plant(tmp_path, monkeypatch):
    """``_ablation`` on a hand-written identified layer, the scorecards replaced by a record of
    what each variant's controllers and plant were: every variant runs on the hidden plant;
    NPSMC's LESO models the valve of the layer (42 ms, 7 ms) or of the datasheet (30 ms, 5 ms)
    as the variant says; a heavier payload lowers every pair's b0 and only the payload moves
    it; the frictions and the loop move nothing in NPSMC's design; the gains swap takes the
    other lab's tuned gains and keeps its own model."""
    layer = tmp_path / "model.toml"
    layer.write_text(LAYER)
    gains = tmp_path / "gains.toml"
    gains.write_text("")
    seen, score = _recorder()
    monkeypatch.setattr(compare, "_score", score)
    other = tmp_path / "gains_b.toml"   # lab B's tuning: another wrist
    other.write_text("[controllers.npsmc.gains]\nwrist = { kp = 100.0, kd = 20.0, lambda_h = 10.0, "
                     "coupling_limit = 50.0, observer_bandwidth = 300.0 }\n")
    configs = {0: {"datasheet": [gains], "identified": [layer, other]}}
    r = compare._ablation([0], configs, {0: compare.HIDDEN}, ["npsmc"], ["default/nominal"], tmp_path, 1, False)
    names = {"datasheet", "identified", "identified_with_datasheet_gains", "datasheet_with_identified_gains"} | {
        f"{w}_{g}" for g in compare.GROUPS for w in ("identified_less", "datasheet_with")}
    assert set(r["design"]["0"]) == names and set(r["pooled"]) == names
    plant = description.load(None, compare._sets()).plant.canonical
    assert all(d.plant.canonical == plant for d in seen.values())
    d = r["design"]["0"]
    pairs = ["elbow", "forearm", "wrist", "hand"]   # the [valve] table's joints
    for name in ("identified", "identified_less_payload", "datasheet_with_valve"):
        assert all(d[name][j]["input_lag_s"] == 0.042 and d[name][j]["input_delay_s"] == 0.007 for j in pairs), name
    for name in ("datasheet", "identified_less_valve", "datasheet_with_payload"):
        assert all(d[name][j]["input_lag_s"] == 0.03 and d[name][j]["input_delay_s"] == 0.005 for j in pairs), name
    for j in [*pairs, "shoulder", "base"]:
        assert d["identified"][j]["input_gain"] < d["datasheet"][j]["input_gain"], j   # 0.35 kg, not 0.2
        assert d["identified_less_payload"][j]["input_gain"] == pytest.approx(d["datasheet"][j]["input_gain"])
        assert d["datasheet_with_payload"][j]["input_gain"] == pytest.approx(d["identified"][j]["input_gain"])
    assert d["identified_with_datasheet_gains"] == d["identified"] and d["datasheet_with_identified_gains"] == d["datasheet"]
    shipped = description.load().controllers.gains["npsmc"]["wrist"].observer_bandwidth
    for folder, bandwidth in (("evaluate_identified_0", 300.0), ("evaluate_datasheet_0", shipped),
                              ("ablate_identified_with_datasheet_gains_0", shipped),
                              ("ablate_datasheet_with_identified_gains_0", 300.0)):
        assert seen[folder].controllers.gains["npsmc"]["wrist"].observer_bandwidth == bandwidth, folder
    assert seen["ablate_identified_with_datasheet_gains_0"].model.payload.mass == 0.35
    assert seen["ablate_datasheet_with_identified_gains_0"].model.payload.mass == 0.2
    for g in ("friction", "hysteresis"):
        assert d[f"identified_less_{g}"] == d["identified"] and d[f"datasheet_with_{g}"] == d["datasheet"], g
    assert seen["ablate_identified_less_hysteresis_0"].model.joint("wrist").left.muscle.hysteresis_half_width == 0
    assert seen["ablate_datasheet_with_friction_0"].model.joint("elbow").coulomb_friction == 0.45
    png = compare.ablation_figure(r, ["npsmc"], tmp_path / "compare_ablation.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("text, names", [
    ("[payload]\nmass = 0.3\n", "only [controllers]"),
    ("[controllers.npsmc.gains]\nwrist = { kp = 100.0, kd = 20.0, lambda_h = 10.0, coupling_limit = 50.0, "
     "observer_bandwidth = 300.0 }\n", "no [controllers.pid.gains]"),
    ("[controllers.npsmc.gains]\nwrist = { kp = -1.0 }\n[controllers.pid.gains]\n", "kp"),
])
def test_shared_gains_file_must_hold_only_gains(tmp_path, text, names):
    """``--gains FILE``: a layer that moved the model would be a third difference between the
    labs, so only ``[controllers]`` is taken, with gains for every compared controller."""
    gains = tmp_path / "gains.toml"
    gains.write_text(text)
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "identify", "compare", "--gains", str(gains),
                        "--out", str(tmp_path / "o"), "--quiet"], capture_output=True, text=True, timeout=120)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and names in lines[0] and "Traceback" not in p.stderr, p.stderr


def test_third_model_is_the_ranges_midpoints():
    """``--gains third`` tunes on lag 35 ms, delay 6 ms, 0.25 kg, the elbow's and base's
    Coulomb friction 0.35 and 0.3 N m, a 10.5 N loop: neither the datasheet nor a hidden plant."""
    third = compare.third_model()
    assert {k: third[k] for k in compare.RANGES} == {
        "valve.time_constant": 0.035, "valve.transport_delay": 0.006, "payload.mass": 0.25,
        "joints.elbow.coulomb_friction": 0.35, "joints.base.coulomb_friction": 0.3,
        "muscles.mas20_300.hysteresis_half_width": 10.5}
    assert set(third) == set(compare.HIDDEN) and all(third != compare.hidden_plant(s) for s in (0, 1, 2))


@pytest.mark.parametrize("shared", ["shipped", "file", "third"])
def test_shared_gains_differ_only_in_the_model(tmp_path, monkeypatch, shared):
    """``compare(gains=...)`` with the identification replaced by the hand-written layer, the
    tuner by one that writes a wrist's gains (and records its command) and the scorecards by
    a record of each run's description: no lab tunes (with ``third``, one tuning on the third
    model alone); both labs run the same gains (the shipped ones, the file's or the third
    model's tuning) on the same hidden plant, their models differing as the layer says; the
    ablation has no gain swaps; the JSON names the gains."""
    def identify(work, hidden):
        path = work / "identified" / "model.toml"
        path.parent.mkdir(parents=True)
        path.write_text(LAYER)
        return path

    wrist = ("[controllers.npsmc.gains]\nwrist = { kp = 100.0, kd = 20.0, lambda_h = 10.0, "
             "coupling_limit = 50.0, observer_bandwidth = 300.0 }\n")
    tuned = []

    def no_tuning(jobs, parallel, progress=True):
        assert shared == "third" and list(jobs) == ["third"], "a lab tuned with shared gains"
        cmd = jobs["third"]
        tuned.append(cmd)
        folder = Path(cmd[cmd.index("--out") + 1])
        (folder / "npsmc").mkdir(parents=True)
        (folder / "gains.toml").write_text(wrist)
        (folder / "npsmc" / "tuning.json").write_text(json.dumps({"chosen": "x", "candidates": []}))

    seen, score = _recorder()
    monkeypatch.setattr(compare, "identify", identify)
    monkeypatch.setattr(compare, "tune_all", no_tuning)
    monkeypatch.setattr(compare, "_score", score)
    bandwidth = description.load().controllers.gains["npsmc"]["wrist"].observer_bandwidth
    gains = "shipped"
    if shared == "file":
        gains, bandwidth = tmp_path / "gains.toml", 300.0
        gains.write_text(wrist)
    elif shared == "third":
        gains, bandwidth = "third", 300.0
    summary = compare.compare([0], ["npsmc"], ["default/nominal"], 3, tmp_path / "out" / "compare.json", jobs=1,
                              work=tmp_path / "work", progress=False, ablate=True, gains=gains)
    assert summary["gains"] == str(gains) and ("tuning_budget" in summary) == (shared == "third")
    label = "third" if shared == "third" else "shared"
    assert summary["tuning"][label]["npsmc"]["gains"]["wrist"]["observer_bandwidth"] == bandwidth
    if shared == "third":
        (cmd,) = tuned
        assert "--config" not in cmd and "valve.time_constant=0.035" in cmd and "payload.mass=0.25" in cmd
        assert cmd[cmd.index("--trials") + 1] == "3" and summary["third_model"] == compare.third_model()
    a, b = seen["evaluate_datasheet_0"], seen["evaluate_identified_0"]
    assert a.controllers.gains == b.controllers.gains
    assert all(d.controllers.gains["npsmc"]["wrist"].observer_bandwidth == bandwidth for d in seen.values())
    assert a.plant.canonical == b.plant.canonical and (a.model.payload.mass, b.model.payload.mass) == (0.2, 0.35)
    names = {"datasheet", "identified"} | {f"{w}_{g}" for g in compare.GROUPS for w in ("identified_less",
                                                                                         "datasheet_with")}
    assert set(summary["ablation"]["pooled"]) == names
    assert (tmp_path / "out" / "compare_ablation.png").is_file()


def test_b0_margin_scales_lab_bs_leso_b0_and_nothing_else(tmp_path, monkeypatch):
    """``compare(gains="shipped", b0_margin=1.24)``: lab B's descriptions get the margin layer
    after its model, so its NPSMC and ADRC b0 (pairs and the motor) are 1.24 × those of the
    same model without it, as ``input_gain_scale`` 0.8 × 1.24 = 0.992 says, while PID's
    arguments, the gains, the plant and lab A are as without it; the scorecards of lab B go to
    folders of their own, and the JSON records the margin and each lab's b0."""
    def identify(work, hidden):
        path = work / "identified" / "model.toml"
        path.parent.mkdir(parents=True)
        path.write_text(LAYER)
        return path

    seen, score = _recorder()
    monkeypatch.setattr(compare, "identify", identify)
    monkeypatch.setattr(compare, "_score", score)
    summary = compare.compare([0], ["npsmc"], ["default/nominal"], 3, tmp_path / "out" / "compare.json", jobs=1,
                              work=tmp_path / "work", progress=False, gains="shipped", b0_margin=1.24)
    assert set(seen) == {"evaluate_datasheet_0", "evaluate_identified_b0x1.24_0"} and summary["b0_margin"] == 1.24
    b = seen["evaluate_identified_b0x1.24_0"]
    plain = description.load([tmp_path / "work" / "plant_0" / "identified" / "model.toml"], compare._sets(None))
    assert (b.controllers.npsmc_input_gain_scale, b.controllers.motor_input_gain_scale) == (0.8 * 1.24, 0.8 * 1.24)
    for joint in ("elbow", "base"):
        for kind in ("npsmc", "adrc"):
            with_margin = models.controller_args(b, kind, joint, coupled=True)["input_gain"]
            assert with_margin == pytest.approx(1.24 * models.controller_args(plain, kind, joint, coupled=True)[
                "input_gain"], rel=1e-12), (joint, kind)
        assert models.controller_args(b, "pid", joint) == models.controller_args(plain, "pid", joint)
    assert b.controllers.gains == plain.controllers.gains and b.plant.canonical == plain.plant.canonical
    a = seen["evaluate_datasheet_0"]
    assert a.controllers.npsmc_input_gain_scale == 0.8
    assert summary["b0_input_gain"]["0"]["identified"]["elbow"] == pytest.approx(
        1.24 * models.controller_args(plain, "npsmc", "elbow", coupled=True)["input_gain"], rel=1e-12)


@pytest.mark.parametrize("argv, names", [
    (["--b0-margin", "0"], "--b0-margin 0: must be in [0.1, 10]"),
    (["--b0-margin", "1.24"], "--b0-margin 1.24: only with shared gains"),
    (["--b0-margin", "1.24", "--gains", "shipped", "--ablate"], "without --ablate"),
])
def test_bad_b0_margin_is_one_line_and_exit_2(tmp_path, argv, names):
    test_bad_input_is_one_line_and_exit_2(tmp_path, argv, names)
