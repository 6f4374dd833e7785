"""The closed loop on the MuJoCo arm against a bare ``mj_step`` of the same model, and the
decoupled 6-joint loop's throughput, side by side in one run.

Run: ``python benchmarks/arm_loop.py [--markdown] [--smoke]`` (after ``bash scripts/setup``).
The whole tracking reference, median of ``timing.REPEATS`` repeats. A 1 ms period is ``control.substeps`` MuJoCo steps.
"bare" is a Python loop of ``mujoco.mj_step`` on the exported arm with nothing else, and
``mj_step(nstep=N)`` MuJoCo's own C loop; "native closed loop" is ``plants.run_mujoco``, what
``pneumarm track`` runs: the whole loop in Rust (``ArmLoop.run_mujoco``: per period six
encoders, six LESO-NPSMC, valves, muscles, motor, then per sub-step the actuator torques and
the wheel's own ``mj_step``), GIL released; "Python closed loop" is the loop it replaced, the
same work with one binding call per period and sub-step and ``mj_step`` from Python.
"""

from __future__ import annotations

import statistics

import mujoco
import numpy as np
from mujoco import rollout

from sections import arguments, publish
from timing import REPEATS, per_call

from pneumarm import description, kinematics, plants, trajectory


def main() -> None:
    args = arguments(__doc__, "arm_loop")
    repeats = 1 if args.smoke else REPEATS
    desc = description.load()
    ref = trajectory.from_description(desc, kinematics.tracked(desc)).reference
    if args.smoke:
        ref = ref[:200]
    n = len(ref)
    substeps = desc.control.substeps
    model = plants.mujoco_model(desc)

    def bare():
        data = mujoco.MjData(model)
        data.qpos[:] = ref[0, :, 0]
        step = mujoco.mj_step
        for _ in range(n * substeps):
            step(model, data)

    def c_loop():
        data = mujoco.MjData(model)
        data.qpos[:] = ref[0, :, 0]
        mujoco.mj_step(model, data, nstep=n * substeps)

    def closed():
        data = mujoco.MjData(model)
        data.qpos[:] = ref[0, :, 0]
        mujoco.mj_forward(model, data)
        plants.run_mujoco(plants.arm_loop(desc, "npsmc", ref, 2), model, data, n, substeps)

    def python_loop():
        data = mujoco.MjData(model)
        data.qpos[:] = ref[0, :, 0]
        mujoco.mj_forward(model, data)
        loop = plants.arm_loop(desc, "npsmc", ref, 2)
        step, run, sub = mujoco.mj_step, loop.step_external, loop.substep_external
        qpos, qvel, torque = data.qpos, data.qvel, data.qfrc_applied
        for _ in range(n):
            if not run(qpos, qvel, torque):
                break
            step(model, data)
            for _ in range(substeps - 1):
                sub(qpos, qvel, torque)
                step(model, data)

    def recorded() -> np.ndarray:
        """The closed loop's applied torques before every ``mj_step`` (one Python-loop run)."""
        data = mujoco.MjData(model)
        data.qpos[:] = ref[0, :, 0]
        mujoco.mj_forward(model, data)
        loop = plants.arm_loop(desc, "npsmc", ref, 2)
        out = np.zeros((n * substeps, model.nv))
        for k in range(n):
            loop.step_external(data.qpos, data.qvel, data.qfrc_applied)
            for j in range(substeps):
                if j:
                    loop.substep_external(data.qpos, data.qvel, data.qfrc_applied)
                out[k * substeps + j] = data.qfrc_applied
                mujoco.mj_step(model, data)
        return out

    torques = recorded()
    start = mujoco.MjData(model)
    start.qpos[:] = ref[0, :, 0]
    mujoco.mj_forward(model, start)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, start, initial, spec)

    def replay():
        rollout.rollout(model, mujoco.MjData(model), initial, torques, control_spec=mujoco.mjtState.mjSTATE_QFRC_APPLIED)

    def decoupled():
        plants.arm_loop(desc, "npsmc", ref, 2, coupled=False).run_decoupled(np.zeros((n, len(desc.names))))

    # Interleaved (one repeat of each in turn), so a change in the shared machine's load
    # falls on every row alike.
    fns = (bare, c_loop, replay, closed, python_loop, decoupled)
    runs = [[per_call(f, n, 1) for f in fns] for _ in range(repeats)]
    t_bare, t_c, t_same, t_closed, t_py, t_dec = (statistics.median(r[i] for r in runs) for i in range(len(fns)))
    def row(what, t):
        return f"| {what} | {t * 1e6:.2f} | {t / t_bare:.2f} | {t / t_same:.2f} |"

    lines = ["| what (per 1 ms period) | median µs | / bare `mj_step` | / the same motion in MuJoCo alone |",
             "|---|---|---|---|",
             row(f"bare `mj_step` × {substeps}, Python loop, same model (arm left to fall)", t_bare),
             row("`mj_step(nstep=N)`, MuJoCo's C loop (arm left to fall)", t_c),
             row("the same motion in MuJoCo alone: `rollout` of the closed loop's recorded torques", t_same),
             row("native closed loop, `plants.run_mujoco` (6 encoders, 6 LESO-NPSMC, valves, muscles, motor)", t_closed),
             row("Python closed loop (the loop it replaced: binding calls per sub-step, `mj_step` from Python)", t_py),
             row("decoupled 6-joint plant, `ArmLoop.run_decoupled` (logging included)", t_dec),
             "", f"Decoupled: {1 / t_dec / 1e6:.2f} M arm periods/s = {6 / t_dec / 1e6:.2f} M joint steps/s "
                 f"(substeps = {substeps}). Target: the MuJoCo closed loop at most 1.15× a bare `mj_step` of "
                 f"the same model: {'met' if t_closed / t_bare <= 1.15 else 'not met'} ({t_closed / t_bare:.2f}×; the Python "
                 f"loop it replaced {t_py / t_bare:.2f}×). Against MuJoCo stepping the same motion alone "
                 f"{t_closed / t_same:.2f}×, the rest being the loop's own work in Rust (encoders, controllers, "
                 f"supervisors, valves, muscles, motor, logging). The rows are medians of interleaved repeats on a "
                 f"shared machine: compare ratios within one run, and expect a few per cent of noise."]
    publish("arm_loop", {"periods": n, "substeps": substeps, "repeats": repeats,
                         "us_per_period": {"bare": t_bare * 1e6, "c_loop": t_c * 1e6, "closed": t_closed * 1e6,
                                           "python_loop": t_py * 1e6, "decoupled": t_dec * 1e6,
                                           "same_motion": t_same * 1e6},
                         "ratio_closed_to_bare": t_closed / t_bare, "ratio_python_loop_to_bare": t_py / t_bare,
                         "ratio_closed_to_same_motion": t_closed / t_same},
            "\n".join(lines), f"`python benchmarks/arm_loop.py --markdown` (the {len(ref) * desc.control.period:.0f} s "
            f"tracking reference, median of {REPEATS} interleaved repeats)" if not args.smoke else "smoke", args.markdown, args.smoke)

if __name__ == "__main__":
    main()
