"""The native MuJoCo closed loop (``ArmLoop.run_mujoco``, Rust calling the wheel's
``mj_step``) against the loop it replaces: the per-period binding calls and
``mujoco.mj_step`` called from Python, kept here as the oracle. Same controllers, same
model, same seed: the logged arrays, the final MuJoCo state, the stop and the supervisors'
transitions must agree to floating-point noise (they are the same operations in the same
order, so in practice bit for bit)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pneumarm import description, kinematics, plants, trajectory
from pneumarm.description import CONTROLLERS


def python_loop(loop, model, data, periods: int, substeps: int) -> None:
    """The oracle: one binding call per period and sub-step, ``mj_step`` from Python."""
    qpos, qvel, torque = data.qpos, data.qvel, data.qfrc_applied
    for _ in range(periods):
        if not loop.step_external(qpos, qvel, torque):
            break
        mujoco.mj_step(model, data)
        for _ in range(substeps - 1):
            loop.substep_external(qpos, qvel, torque)
            mujoco.mj_step(model, data)


def run(desc, controller, ref, native: bool, abort_error=None, start=None):
    """The loop of ``controller`` along ``ref`` on a fresh MuJoCo arm: its results,
    ``steps``, ``stopped``, transitions and the final ``qpos``, ``qvel``, ``time``."""
    loop = plants.arm_loop(desc, controller, ref, seed=3, abort_error=abort_error)
    model = plants.mujoco_model(desc)
    data = mujoco.MjData(model)
    data.qpos[:] = ref[0, :, 0] if start is None else start
    mujoco.mj_forward(model, data)
    substeps = desc.control.substeps
    if native:
        ran = plants.run_mujoco(loop, model, data, len(ref), substeps)
        assert ran == loop.steps
    else:
        python_loop(loop, model, data, len(ref), substeps)
    return {"results": loop.results(), "steps": loop.steps, "stopped": loop.stopped,
            "transitions": loop.transitions(), "qpos": data.qpos.copy(), "qvel": data.qvel.copy(),
            "time": data.time}


def assert_same(a, b):
    assert a["steps"] == b["steps"]
    assert a["stopped"] == b["stopped"]
    assert a["transitions"] == b["transitions"]
    assert a["results"].keys() == b["results"].keys()
    for k in a["results"]:
        np.testing.assert_allclose(a["results"][k], b["results"][k], rtol=0, atol=1e-12, err_msg=k)
    np.testing.assert_allclose(a["qpos"], b["qpos"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["qvel"], b["qvel"], rtol=0, atol=1e-10)
    assert a["time"] == pytest.approx(b["time"], abs=1e-12)


@pytest.fixture(scope="module")
def desc():
    return description.load()


@pytest.fixture(scope="module")
def reference(desc):
    # 1.5 s: past one native chunk (1000 periods), so a chunk boundary is crossed.
    return trajectory.from_description(desc, kinematics.tracked(desc)).reference[:1500]


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_controller_matches_the_python_loop(desc, reference, controller):
    assert desc.control.substeps > 1
    native, oracle = run(desc, controller, reference, True), run(desc, controller, reference, False)
    assert native["steps"] == len(reference) and native["stopped"] is None
    assert_same(native, oracle)


@pytest.mark.parametrize("substeps", [1, 7])
def test_other_substeps_match(reference, substeps):
    d = description.load(overrides=[f"control.substeps={substeps}"])
    short = reference[:300]
    native, oracle = run(d, "npsmc", short, True), run(d, "npsmc", short, False)
    assert native["time"] == pytest.approx(len(short) * d.control.period, rel=1e-12)
    assert_same(native, oracle)


def test_an_aborted_run_stops_where_the_python_loop_does(desc, reference):
    # Started 0.2 rad away from the reference with a 0.05 rad abort: the run is cut short.
    start = reference[0, :, 0] + 0.2
    native = run(desc, "pid", reference, True, abort_error=0.05, start=start)
    oracle = run(desc, "pid", reference, False, abort_error=0.05, start=start)
    assert native["stopped"] is not None and "passed abort_error" in native["stopped"]
    assert 0 < native["steps"] < len(reference)
    assert_same(native, oracle)
    # The aborting period itself still stepped MuJoCo (with zero torque), then nothing more.
    assert native["time"] == pytest.approx(native["steps"] * desc.control.period, rel=1e-12)


def test_a_non_finite_state_stops_at_once(desc, reference):
    loop = plants.arm_loop(desc, "npsmc", reference, seed=0)
    model = plants.mujoco_model(desc)
    data = mujoco.MjData(model)
    data.qvel[1] = np.nan
    assert plants.run_mujoco(loop, model, data, len(reference), desc.control.substeps) == 0
    assert loop.stopped == "simulator state not finite at period 0"
    assert not data.qfrc_applied.any() and data.time == 0.0


def test_progress_comes_per_chunk_and_an_exception_stops_the_run(desc, reference):
    loop = plants.arm_loop(desc, "npsmc", reference, seed=0)
    model = plants.mujoco_model(desc)
    data = mujoco.MjData(model)
    data.qpos[:] = reference[0, :, 0]
    calls = []

    def progress(k):
        calls.append(k)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        plants.run_mujoco(loop, model, data, len(reference), desc.control.substeps, progress)
    assert calls == [1000] and loop.steps == 1000
    # The run goes on from where it stopped, to the end, reporting the rest.
    plants.run_mujoco(loop, model, data, len(reference) - 1000, desc.control.substeps, calls.append)
    assert calls == [1000, 500] and loop.steps == len(reference)


def test_bad_arguments_are_refused(desc, reference):
    loop = plants.arm_loop(desc, "npsmc", reference, seed=0)
    model = plants.mujoco_model(desc)
    data = mujoco.MjData(model)
    address = plants.mj_step_address()
    with pytest.raises(ValueError, match="substeps = 3: MuJoCo's timestep"):
        loop.run_mujoco(model, data, 10, 3, address)
    with pytest.raises(ValueError, match="mj_step = 0"):
        loop.run_mujoco(model, data, 10, desc.control.substeps, 0)
    with pytest.raises(ValueError, match="data: expected a mujoco.MjData"):
        loop.run_mujoco(model, object(), 10, desc.control.substeps, address)
    one = mujoco.MjModel.from_xml_string(
        f'<mujoco><option timestep="{desc.control.period / desc.control.substeps}"/><worldbody><body>'
        '<joint type="hinge"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ValueError, match="data.qpos: the loop has 6 joints, the model 1 entries"):
        loop.run_mujoco(one, mujoco.MjData(one), 10, desc.control.substeps, address)
    assert loop.steps == 0


@pytest.mark.skipif(not __import__("os").path.exists("/proc/self/maps"), reason="Linux's /proc maps")
def test_mj_step_is_in_the_one_loaded_libmujoco():
    address = plants.mj_step_address()
    maps = [line.split() for line in open("/proc/self/maps") if "libmujoco" in line]
    assert len({m[-1] for m in maps}) == 1   # one copy of the library mapped, no second
    ranges = [tuple(int(x, 16) for x in m[0].split("-")) for m in maps]
    assert any(lo <= address < hi for lo, hi in ranges)


def oracle_run_mujoco(loop, model, data, periods, substeps, progress=None):
    """``plants.run_mujoco`` as it was: the Python loop."""
    python_loop(loop, model, data, periods, substeps)
    return loop.steps


@pytest.mark.parametrize("scenario", ["payload-drop", "valve-open", "hold-release"])
def test_safety_scenarios_match_the_python_loop(monkeypatch, scenario):
    # The payload falls mid-run (a model change between two native calls), a valve fault goes
    # through the injector's hooks, a hold is the fault's torque on the joint.
    from pneumarm.experiments import safety
    desc = description.load()
    native = safety.simulate(desc, scenario, "npsmc")
    monkeypatch.setattr(plants, "run_mujoco", oracle_run_mujoco)
    oracle = safety.simulate(desc, scenario, "npsmc")
    assert native["stopped"] == oracle["stopped"]
    assert native["safety"] == oracle["safety"]
    assert len(native["time"]) == len(oracle["time"]) > 0
    for k in [k for k in oracle if isinstance(oracle[k], np.ndarray)]:
        np.testing.assert_allclose(native[k], oracle[k], rtol=0, atol=1e-12, err_msg=k)


def test_tracking_matches_the_python_loop(monkeypatch, desc, reference):
    # plants.simulate as tracking, evaluate, robustness and tuning call it.
    native = plants.simulate(desc, "mujoco", "adrc", reference[:800], seed=5, progress=False)
    monkeypatch.setattr(plants, "run_mujoco", oracle_run_mujoco)
    oracle = plants.simulate(desc, "mujoco", "adrc", reference[:800], seed=5, progress=False)
    assert native["completed"] == oracle["completed"] == 800 and native["stable"] == oracle["stable"]
    for k in [k for k in oracle if isinstance(oracle[k], np.ndarray)]:
        np.testing.assert_allclose(native[k], oracle[k], rtol=0, atol=1e-12, err_msg=k)
