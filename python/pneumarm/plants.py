"""The arm's plants behind one call: MuJoCo multibody dynamics or the decoupled Rust model.

Both run the same Rust decentralized loop (``ArmLoop``: six encoders, six controllers, the
valves, muscles with hysteresis, and the motor). With ``mujoco`` the loop hands MuJoCo the
actuator torques each 1 ms step (``qfrc_applied``) and MuJoCo adds gravity, coupling,
joint friction, armature and hard stops; rigid-body dynamics are MuJoCo's, none of ours.
With ``decoupled`` each joint integrates the paper's Eq. 2 alone (coupling absent unless
given as a disturbance), fast enough for sweeps.
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from pneumarm import models
from pneumarm._core import ArmLoop
from pneumarm.description import Description

PLANTS = ("mujoco", "decoupled")


def mujoco_model(desc: Description):
    """The compiled MuJoCo model of the description's arm."""
    import mujoco

    from pneumarm.export import mjcf
    return mujoco.MjModel.from_xml_string(mjcf(desc))


def arm_loop(desc: Description, controller: str, reference: np.ndarray, seed: int) -> ArmLoop:
    """Six controllers of kind ``controller`` on the arm's plants, starting at rest at the
    first reference sample."""
    ctrls = [models.controller(desc, controller, n, coupled=True) for n in models.JOINT_NAMES]
    return ArmLoop(models.arm_plant(desc), ctrls, reference, list(reference[0, :, 0]), seed)


def simulate(desc: Description, plant: str, controller: str, reference: np.ndarray,
             seed: int = 0, progress: bool = True, disturbance: np.ndarray | None = None) -> dict:
    """Runs ``controller`` on every joint along ``reference`` (N, 6, 3).

    Returns the loop's logged columns ((K, 6) arrays), ``time`` (K,), ``completed`` (K) and
    ``stable`` (whether the run went the whole way with a finite state).
    """
    if plant not in PLANTS:
        raise ValueError(f"unknown plant {plant!r}: expected one of {', '.join(PLANTS)}")
    n = len(reference)
    loop = arm_loop(desc, controller, reference, seed)
    if plant == "decoupled":
        loop.run_decoupled(np.zeros((n, 6)) if disturbance is None else disturbance)
    else:
        import mujoco
        model = mujoco_model(desc)
        data = mujoco.MjData(model)
        data.qpos[:] = reference[0, :, 0]
        mujoco.mj_forward(model, data)
        bar = tqdm(total=n, desc=f"mujoco {controller}", unit="step", disable=not progress,
                   mininterval=0.5, leave=False)
        step, run = mujoco.mj_step, loop.step_external
        qpos, qvel, torque = data.qpos, data.qvel, data.qfrc_applied
        for k in range(n):
            if not run(qpos, qvel, torque):
                break
            step(model, data)
            if k % 1000 == 999:
                bar.update(1000)
        bar.close()
    out = loop.results()
    completed = loop.steps
    out["time"] = np.arange(completed) * desc["control"]["period"]
    out["completed"] = completed
    out["stable"] = bool(completed == n and np.isfinite(out["angle"]).all())
    return out
