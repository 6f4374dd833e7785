"""The MuJoCo runs of ``track`` and of the safety scenarios go to threads (the native loop
releases the GIL): a run is stopped through its ``cancelled`` callback, and a signal to the
command stops every thread and ends it with one line and exit code 130."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pneumarm import description, kinematics, plants, trajectory
from pneumarm.experiments import safety


def test_a_cancelled_mujoco_run_stops_at_its_first_chunk(desc):
    ref = trajectory.from_description(desc, kinematics.tracked(desc)).reference
    calls = []

    def cancelled() -> bool:
        calls.append(1)
        return True

    with pytest.raises(KeyboardInterrupt, match="mujoco npsmc: cancelled"):
        plants.simulate(desc, "mujoco", "npsmc", ref, progress=False, cancelled=cancelled)
    assert len(calls) == 1   # asked once, after the first chunk of periods, and obeyed


@pytest.mark.parametrize("scenario", ["step", "contact-rigid"])
def test_a_cancelled_safety_run_stops(desc, scenario):
    """The native loop (``step``) and the per-sub-step Python loop of a contact scenario."""
    with pytest.raises(KeyboardInterrupt, match=f"safety {scenario} npsmc: cancelled"):
        safety.simulate(desc, scenario, "npsmc", cancelled=lambda: True)


def test_the_safety_scenarios_in_threads_equal_one_by_one(desc, tmp_path):
    """Two scenarios, two controllers in threads: each run's log is the run's alone."""
    short = description.apply_overrides(desc, ["experiments.safety.duration=0.5", "experiments.safety.event_time=0.3",
                                          "experiments.safety.move_time=0.2", "experiments.safety.settle_time=0.1"])
    summary = safety.run(short, ["encoder-frozen", "contact-soft"], ["npsmc", "pid"], tmp_path, progress=False)
    for scenario in ("encoder-frozen", "contact-soft"):
        for kind in ("npsmc", "pid"):
            alone = safety.simulate(short, scenario, kind)
            assert summary["scenarios"][scenario]["controllers"][kind] == safety.metrics(short, scenario, alone)
    from pneumarm.results import read_table
    table = read_table(tmp_path / "safety.parquet")
    mine = (table["scenario"] == "contact-soft") & (table["controller"] == "pid")
    alone = safety.simulate(short, "contact-soft", "pid")
    np.testing.assert_array_equal(table["contact_force"][mine], alone["contact_force"])
    np.testing.assert_array_equal(table["angle"][mine], alone["angle"][:, short.names.index(short.experiments.safety.joint)])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_tracking_threads(tmp_path, sig):
    """A path far longer than the test waits: the signal must end the run, not its end."""
    p = subprocess.Popen([sys.executable, "-m", "pneumarm.cli", "track", "--quiet", "--controller", "npsmc", "--controller", "pid",
                          "--set", "experiments.tracking.lap_time=150.0", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ.copy())
    time.sleep(15)
    assert p.poll() is None, p.communicate()
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert err.strip().startswith("pneumarm: interrupted") and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "table2.json").exists()
