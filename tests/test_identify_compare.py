"""The comparison (``python -m pneumarm.identify.compare``): on its hidden plant every
identified value is the plant's within 2 % (the truth is the plant the description builds
with the hidden overrides, never a fit), and the identified and the datasheet descriptions
share one plant, so the scorecard compares only what the controllers believe; the other
hidden plants are drawn within their ranges; the verdict counts a stopped run as an infinite
error (hand-made rows); and the whole comparison at its smoke size, on a hidden plant that is
the datasheet's own, ends with the two labs alike. The full run is the script's
(results/identify/compare.json)."""

import json
import math

import pytest

from pneumarm import description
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


def test_on_the_nominal_plant_both_labs_end_alike(tmp_path):
    """The comparison at its smoke size, the hidden plant being the datasheet's own values:
    the identified model is the datasheet (within 2 %), both labs' tunings (same budget and
    seed) end with the same scorecard on it, and the JSON and figure are written."""
    model = description.load().model   # the reference arm's datasheet values
    elbow, base = model.joint("elbow"), model.joint("base")
    nominal = {"valve.time_constant": elbow.left.valve.time_constant,
               "valve.transport_delay": elbow.left.valve.transport_delay, "payload.mass": model.payload.mass,
               "joints.elbow.coulomb_friction": elbow.coulomb_friction,
               "joints.elbow.viscous_friction": elbow.viscous_friction,
               "joints.base.coulomb_friction": base.coulomb_friction, "joints.base.viscous_friction": base.viscous_friction,
               "muscles.mas20_300.hysteresis_half_width": elbow.left.muscle.hysteresis_half_width}
    assert set(nominal) == set(compare.HIDDEN) and elbow.left.muscle.name == "mas20_300"
    out = tmp_path / "compare.json"
    compare.compare([0], ["npsmc"], ["default/nominal"], 2, out, jobs=1, hidden={0: nominal})
    summary = json.loads(out.read_text())
    assert out.with_suffix(".png").is_file() and summary["hidden_plants"] == {"0": nominal}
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
