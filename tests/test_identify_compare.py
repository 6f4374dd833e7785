"""The comparison's identification step (``python -m pneumarm.identify.compare``): on its
hidden plant every identified value is the plant's within 2 % (the truth is the plant the
description builds with the hidden overrides, never a fit), and the identified and the
datasheet descriptions share one plant, so the scorecard compares only what the controllers
believe. The scorecard part itself is run by the script (results/identify/compare.json)."""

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
