"""The whole arm: exported models against our kinematics and pinocchio, references, tracking."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from pneumarm import description, export, kinematics, plants, trajectory
from pneumarm.experiments import tracking, workspace


@pytest.fixture(scope="module")
def arm(desc):
    return kinematics.chain(desc.model, tool=False)


def random_angles(arm, n, seed=0):
    lim = np.array(arm.limits)
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], size=(n, len(lim)))


def test_mjcf_and_urdf_match_our_kinematics(desc, arm):
    m = mujoco.MjModel.from_xml_string(export.mjcf(desc))
    d = mujoco.MjData(m)
    model = pin.buildModelFromXML(export.urdf(desc))
    data = model.createData()
    tool_frame = model.getFrameId("tool")
    tool = m.site("tool").id
    with_tool = kinematics.chain(desc.model)
    for q in random_angles(arm, 1000):
        ours, ours_tool = np.array(arm.forward(q.tolist())), np.array(with_tool.forward(q.tolist()))
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        assert np.abs(d.site_xpos[tool] - ours_tool[:3, 3]).max() < 1e-12
        assert np.abs(d.site_xmat[tool].reshape(3, 3) - ours_tool[:3, :3]).max() < 1e-12
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        assert np.abs(data.oMi[6].homogeneous - ours).max() < 1e-12
        assert np.abs(data.oMf[tool_frame].homogeneous - ours_tool).max() < 1e-12


def test_mjcf_inertia_equals_pinocchio_crba_of_the_urdf(desc, arm):
    """Two engines, two file formats, one arm: mass matrices and gravity agree."""
    m = mujoco.MjModel.from_xml_string(export.mjcf(desc))
    d = mujoco.MjData(m)
    model = pin.buildModelFromXML(export.urdf(desc))
    data = model.createData()
    for q in random_angles(arm, 50, seed=1):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        full = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, full)
        crba = pin.crba(model, data, q)
        crba = np.triu(crba) + np.triu(crba, 1).T
        assert np.abs(full - np.diag(m.dof_armature) - crba).max() < 1e-12
        assert np.abs(pin.computeGeneralizedGravity(model, data, q) - d.qfrc_bias).max() < 1e-12


def test_joint_reference_rates_are_the_derivatives_of_the_ik_angles(desc, arm):
    ref = trajectory.from_description(desc, arm)
    r, dt = ref.reference, desc.control.period
    velocity = np.gradient(r[:, :, 0], dt, axis=0)
    acceleration = np.gradient(r[:, :, 1], dt, axis=0)
    inner = slice(ref.path_start + 5, -5)
    assert np.abs(velocity - r[:, :, 1])[inner].max() < 1e-5
    assert np.abs(acceleration - r[:, :, 2])[inner].max() < 1e-3
    tool = arm.forward_batch(np.ascontiguousarray(r[ref.path_start:, :, 0]))
    assert np.abs(tool[:, :3, 3] - ref.path.position).max() < 1e-9
    assert np.abs(tool[:, :3, :3] - ref.orientation).max() < 1e-9


def test_paths_leaving_the_workspace_are_refused_with_where(desc, arm):
    big = description.apply_overrides(desc, ["experiments.tracking.radius=0.5"])
    with pytest.raises(ValueError, match=r"path leaves the workspace at t = .* s, point"):
        trajectory.from_description(big, arm)


def test_waypoint_csv_errors_name_the_line(tmp_path):
    bad = tmp_path / "w.csv"
    bad.write_text("x,y,z\n0.3,0.1,-0.2\n0.3,abc,-0.2\n")
    with pytest.raises(ValueError, match=r"w.csv:3"):
        trajectory.read_waypoints(bad)
    good = tmp_path / "g.csv"
    good.write_text("0.3,0.1,-0.2\n0.3,0.15,-0.2\n")
    s = trajectory.segments(trajectory.read_waypoints(good), 0.05, 0.0, 1e-3)
    assert np.abs(s.position[-1] - [0.3, 0.15, -0.2]).max() < 1e-12
    assert np.abs(s.velocity).max() == pytest.approx(0.05, rel=1e-3)   # peak speed


def test_tracking_npsmc_beats_pid_on_mujoco(desc, tmp_path):
    short = description.apply_overrides(desc, ["experiments.tracking.laps=1"])
    summary = tracking.run(short, ["npsmc", "pid"], tmp_path, plant="mujoco", progress=False, render=False)
    n, p = summary["controllers"]["npsmc"], summary["controllers"]["pid"]
    assert n["stable"] and p["stable"]
    assert n["end_effector"]["max_error_mm"] < p["end_effector"]["max_error_mm"]
    assert n["end_effector"]["max_error_mm"] < 25.0
    assert (tmp_path / "table2.json").is_file() and (tmp_path / "fig16_path.png").is_file()


def test_unknown_plant_is_refused(desc):
    with pytest.raises(ValueError, match="unknown plant 'ode'"):
        plants.simulate(desc, "ode", "npsmc", np.zeros((3, 6, 3)))


def test_workspace_reach_is_bounded_by_eq8(desc):
    dh = desc.model.kinematics.dh   # Table 1: d2 = dh[1][2], a2 = dh[2][1], d4 = dh[3][2]
    outer = math.sqrt(dh[1][2] ** 2 + (dh[2][1] + dh[3][2]) ** 2)
    points = workspace.sample(desc, 20000, seed=0)
    reach = np.linalg.norm(points, axis=1)
    assert reach.max() <= outer + 1e-12 and reach.max() > outer - 0.01
    assert workspace.volume(np.zeros((5, 3)), 0.1) == pytest.approx(1e-3)


def test_an_unstable_run_is_stopped_and_its_data_kept(desc, arm):
    ref = trajectory.from_description(desc, arm)
    bad = description.apply_overrides(desc, ["controllers.npsmc.input_gain_scale=0.1"])
    r = plants.simulate(bad, "mujoco", "npsmc", ref.reference, progress=False)
    assert not r["stable"] and "passed abort_error 30.0 deg" in r["stopped"]
    assert r["stopped"].split()[1] in desc.names, "the stop names the joint"
    assert 0 < r["completed"] < len(ref.reference) and len(r["angle"]) == r["completed"]
    worst = np.abs(r["angle"][-1] - r["reference"][-1]).max()
    assert worst > math.radians(30.0)
    m = tracking.metrics(bad, ref, r)
    assert m["stopped"] == r["stopped"] and not m["stable"]
    assert "unstable" in tracking.table_markdown({"npsmc": m})


def test_spring_compensation_is_the_pair_stiffness_over_its_torque_gain(desc):
    from pneumarm import models
    j = models.pma_joint(desc, "hand", desc.model)
    g = models.spring_compensation(desc, "hand")
    # Holding angle θ needs the muscle torque to vanish at the command ΔP = g θ (small θ);
    # a command ΔP sets the muscles to P0 ± ΔP.
    theta = 1e-3
    p0 = j.bias_pressure
    torque = j.muscle_torque(theta, p0 + g * theta, p0 - g * theta)
    assert abs(torque) < 1e-3 * j.input_gain(0.0) * j.inertia * g * theta
    assert models.spring_compensation(desc, "base") == 0.0
    off = description.apply_overrides(desc, ["controllers.spring_compensation=false"])
    assert models.spring_compensation(off, "hand") == 0.0
    # At a scale of 0.8 the command ΔP = g θ holds 80 % of the spring: a fifth of its torque,
    # -k θ / 5 with k the pair's stiffness (a central difference of the muscle torque), is left.
    part = description.apply_overrides(desc, ["controllers.spring_compensation_scale=0.8"])
    g8 = models.spring_compensation(part, "hand")
    k = (j.muscle_torque(-theta, p0, p0) - j.muscle_torque(theta, p0, p0)) / (2 * theta)
    left = j.muscle_torque(theta, p0 + g8 * theta, p0 - g8 * theta)
    assert left == pytest.approx(-0.2 * k * theta, rel=1e-2)


def test_render_writes_a_strip_or_says_why(desc, arm, tmp_path):
    from pneumarm import render
    ref = trajectory.from_description(desc, arm)
    angles = ref.reference[:1200, :, 0]  # 1.2 s: GIF frames at 0, 0.5 and 1 s
    tool = np.array(arm.forward_batch(np.ascontiguousarray(angles)))[:, :3, 3]
    out = render.render_run(desc, angles, ref.path.position, tool, tmp_path, count=3)
    if "error" in out:
        assert "no offscreen GL" in out["error"]
        return
    from PIL import Image
    strip = Image.open(out["strip"])
    assert strip.size == (3 * 300, 300)
    assert np.asarray(strip).std() > 10  # not a blank image
    assert Image.open(out["gif"]).n_frames == 3
