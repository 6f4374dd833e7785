"""The shipped example arms: each loads, its kinematics agree with roboticstoolbox and
MuJoCo, and its experiments run and give their figures and metrics."""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import roboticstoolbox as rtb
from spatialmath import SE3

from pneumarm import description, export, kinematics
from pneumarm.cli import main

EXAMPLES = sorted(Path(__file__).parent.parent.joinpath("examples").glob("*.toml"))


@pytest.fixture(scope="module", params=EXAMPLES, ids=lambda p: p.stem)
def example(request):
    return description.load(request.param)


def test_every_example_is_here():
    assert {p.stem for p in EXAMPLES} == {"bench_1dof", "planar_2dof", "arm_4dof", "reference_6dof"}


def test_kinematics_equal_roboticstoolbox(example):
    """FK and the geometric Jacobian of the tool point, from the description's DH rows as
    rtb's RevoluteMDH links (with offsets) and its tool, on random angles within the limits."""
    rows = example.model.kinematics.dh
    tool = kinematics.tool_pose(example.model)
    robot = rtb.DHRobot([rtb.RevoluteMDH(alpha=a, a=l, d=d, offset=o) for a, l, d, o in rows], tool=SE3(tool))
    ours = kinematics.chain(example.model)
    lim = np.array(ours.limits)
    for q in np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], size=(200, len(rows))):
        np.testing.assert_allclose(np.array(ours.forward(q.tolist())), robot.fkine(q).A, atol=1e-12)
        np.testing.assert_allclose(np.array(ours.jacobian(q.tolist())), robot.jacob0(q), atol=1e-12)


def test_mujoco_tool_site_is_our_tool_point(example):
    m = mujoco.MjModel.from_xml_string(export.mjcf(example))
    d = mujoco.MjData(m)
    ours = kinematics.chain(example.plant)
    assert m.nq == len(example.names)
    lim = np.array(ours.limits)
    for q in np.random.default_rng(1).uniform(lim[:, 0], lim[:, 1], size=(100, m.nq)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(d.site_xpos[m.site("tool").id], np.array(ours.forward(q.tolist()))[:3, 3], atol=1e-12)


def test_bench_setpoint_writes_figure_and_metrics(tmp_path, capsys):
    assert main(["setpoint", "--quiet", "--config", "examples/bench_1dof.toml", "--controller", "npsmc",
                 "--out", str(tmp_path)]) == 0
    metrics = json.loads((tmp_path / "setpoint_metrics.json").read_text())
    assert metrics["joint"] == "joint" and (tmp_path / "fig11_setpoint.png").is_file()
    n = metrics["controllers"]["npsmc"]
    assert n["completed"] and n["overshoot_percent"] < 2.0 and n["steady_state_error_deg"] < 0.1


@pytest.mark.parametrize("name", ["planar_2dof", "arm_4dof"])
def test_smaller_arms_track_their_paths(name, tmp_path):
    out = tmp_path / name
    assert main(["track", "--quiet", "--config", f"examples/{name}.toml", "--controller", "npsmc",
                 "--plant", "decoupled", "--set", "experiments.tracking.lap_time=4.0", "--out", str(out)]) == 0
    table = json.loads((out / "table2.json").read_text())
    n = table["controllers"]["npsmc"]
    assert n["stable"] and n["tool"]["max_error_mm"] < 30.0
    assert (out / "fig16_path.png").is_file() and (out / "tracking.parquet").is_file()


@pytest.mark.parametrize("name", ["planar_2dof", "arm_4dof"])
def test_joint_reference_rates_are_the_derivatives_of_the_ik_angles(name):
    """On the smaller arms the rates come from least squares on the position rows; they must
    still be the time derivatives of the numerically solved angles (central differences)."""
    from pneumarm import trajectory
    d = description.load(f"examples/{name}.toml")
    a = kinematics.tracked(d)
    ref = trajectory.from_description(d, a)
    r, dt = ref.reference, d.control.period
    inner = slice(ref.path_start + 5, -5)
    np.testing.assert_allclose(np.gradient(r[:, :, 0], dt, axis=0)[inner], r[inner, :, 1], atol=2e-5)
    np.testing.assert_allclose(np.gradient(r[:, :, 1], dt, axis=0)[inner], r[inner, :, 2], atol=2e-3)
    tip = a.forward_batch(np.ascontiguousarray(r[ref.path_start:, :, 0]))[:, :3, 3]
    assert np.abs(tip - ref.path.position).max() < 1e-8
