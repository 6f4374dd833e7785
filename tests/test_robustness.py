"""The robustness sweep: perturbed plants under nominal controllers, results per sample."""

import json

import numpy as np
import pytest

from pneumarm.description import physical_parameters
from pneumarm.experiments import robustness
from pneumarm.results import read_table


def test_sweep_writes_every_sample_with_its_factors(desc, tmp_path):
    summary = robustness.run(desc, ["npsmc", "pid"], 3, 0.2, tmp_path, plant="decoupled", workers=2,
                             progress=False)
    rows = read_table(tmp_path / "robustness.parquet")
    assert list(rows["controller"]) == ["npsmc", "pid"] * 3 and list(rows["sample"]) == [0, 0, 1, 1, 2, 2]
    for k in range(3):
        f = robustness.factors(desc, k, 0.2, 100)
        assert all(0.8 <= v <= 1.2 for v in f.values()) and set(f) == set(physical_parameters(desc))
        for key, v in f.items():
            assert rows[f"factor.{key}"][2 * k] == v
    assert robustness.factors(desc, 0, 0.2, 100) != robustness.factors(desc, 1, 0.2, 100)
    for kind in ("npsmc", "pid"):
        s = summary["controllers"][kind]
        mine = rows["controller"] == kind
        stable = rows["stable"][mine].astype(bool)
        # The summary against the rows it came from (the Parquet file), by numpy: the stable
        # fraction, and the median, percentiles and worst of the stable runs only.
        assert s["runs"] == 3 and s["stable_fraction"] == pytest.approx(stable.mean())
        ee = s["metrics"]["end_effector.max_error_mm"]
        values = rows["end_effector.max_error_mm"][mine][stable].astype(float)
        if len(values):
            assert ee["worst"] == pytest.approx(values.max()) and ee["median"] == pytest.approx(np.median(values))
            assert (ee["p5"], ee["p95"]) == pytest.approx((np.percentile(values, 5), np.percentile(values, 95)))
        else:
            assert ee is None
    assert json.loads((tmp_path / "robustness.json").read_text())["samples"] == 3
    assert (tmp_path / "robustness.png").is_file()
    assert "stable runs" in robustness.table_markdown(summary)


def test_bad_sweep_arguments(desc, tmp_path):
    with pytest.raises(ValueError, match="spread = 1.0"):
        robustness.run(desc, ["pid"], 2, 1.0, tmp_path)
    with pytest.raises(ValueError, match="samples = 0"):
        robustness.run(desc, ["pid"], 0, 0.1, tmp_path)
