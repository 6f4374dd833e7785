"""Figures drawn in the background process (pneumarm.figures): the same pixels as drawn in
place, listed in the run's manifest, a figure's error raised in the parent, and a busy
process leaving the next figure to the caller."""

import math
import multiprocessing

import numpy as np
import pytest
from PIL import Image

from pneumarm import figures, plots, results


def _data():
    t = np.linspace(0.0, 2.0, 400)
    desired = np.stack([np.cos(t), np.sin(t), 0.1 * t], axis=1)
    return t, desired, {"npsmc": desired + 1e-3, "pid": desired - 2e-3}


def test_a_background_figure_is_the_one_drawn_here_and_is_in_the_manifest(tmp_path):
    t, desired, tools = _data()
    here = plots.end_effector_error_figure(t, desired, tools, tmp_path / "here.png")
    results.start_run(tmp_path / "run", ["test"])
    try:
        with figures.background():
            handed = figures.draw(plots.end_effector_error_figure, t, desired, tools, tmp_path / "run" / "there.png")
            assert handed is None   # the process was idle: it draws this one
    finally:
        manifest = results.finish_run("complete")
    there = tmp_path / "run" / "there.png"
    assert np.array_equal(np.asarray(Image.open(here)), np.asarray(Image.open(there)))
    assert "there.png" in manifest["files"]


def test_outside_a_block_draw_draws_in_place(tmp_path):
    t, desired, tools = _data()
    path = figures.draw(plots.end_effector_error_figure, t, desired, tools, tmp_path / "f.png")
    assert path == tmp_path / "f.png" and path.is_file()


def test_a_figures_error_is_raised_when_the_block_ends():
    with pytest.raises(ValueError, match="math domain error"):
        with figures.background():
            figures.draw(math.sqrt, -1.0)


def test_with_the_process_busy_the_next_figure_is_drawn_here(tmp_path):
    """The process is held busy by jobs that block until the test releases them (a manager's
    queue: ``get`` returns only once the test has put), not by how long anything takes, so
    the count in hand is exact whatever the machine's speed."""
    t, desired, tools = _data()
    with multiprocessing.get_context("spawn").Manager() as manager:
        gate = manager.Queue()
        with figures.background():
            assert figures.in_hand() == 0   # the process's start is not a figure in hand
            for held in range(figures.QUEUE):
                assert figures.draw(gate.get) is None   # fewer than QUEUE in hand: handed on
                assert figures.in_hand() == held + 1
            path = figures.draw(plots.end_effector_error_figure, t, desired, tools, tmp_path / "f.png")
            assert path == tmp_path / "f.png" and path.is_file()   # QUEUE in hand: drawn here
            assert figures.in_hand() == figures.QUEUE
            for _ in range(figures.QUEUE):
                gate.put(None)   # releases the held jobs; the block's end waits for them
        assert figures.in_hand() == 0


def test_columns_keeps_only_the_plotted_ones():
    runs = {"pid": {"time": np.arange(3), "angle": np.ones((3, 2)), "torque": np.zeros((3, 2))}}
    kept = figures.columns(runs, ("time", "angle", "contact_force"))
    assert list(kept["pid"]) == ["time", "angle"]
    assert kept["pid"]["angle"] is runs["pid"]["angle"]


@pytest.mark.parametrize("figure", ["setpoint", "safety"])
def test_a_title_at_title_y_is_where_matplotlib_places_it(figure, tmp_path, monkeypatch):
    """plots.TITLE_Y spares matplotlib's own title placement: the pixels are those of the
    placement (``y=None``), for a figure laid out by ``tight_layout`` and one of fixed margins."""
    t = np.linspace(-0.5, 3.0, 700)
    wave = np.stack([0.3 * np.sin(t)] * 2, axis=1)
    run = {"time": t, "reference": wave[:, 0], "angle": wave[:, 0] - 0.01, "velocity": 0.3 * np.cos(t),
           "voltage_left": 5 + np.sin(t), "voltage_right": 5 - np.sin(t), "external_torque": (t > 1.5) * 2.0}
    joints = {"time": t, "reference": wave, "angle": wave - 0.01, "pressure_left": 3e5 + 1e5 * wave,
              "pressure_right": 3e5 - 1e5 * wave}

    def draw(name):
        if figure == "setpoint":
            return plots.setpoint_figure({"npsmc": run}, tmp_path / name, title="Set-point test")
        return plots.safety_figure({"npsmc": joints, "pid": joints}, "elbow", 1, "valve-open",
                                   ("actuator fault", "a valve stuck open"), 1.0, tmp_path / name)

    fixed = np.asarray(Image.open(draw("fixed.png")))
    monkeypatch.setattr(plots, "TITLE_Y", None)
    placed = np.asarray(Image.open(draw("placed.png")))
    assert np.array_equal(fixed, placed)
