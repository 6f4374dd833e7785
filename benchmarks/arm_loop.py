"""The closed loop on the MuJoCo arm against a bare ``mj_step`` of the same model, and the
decoupled 6-joint loop's throughput, side by side in one run.

Run: ``python benchmarks/arm_loop.py`` (after ``bash scripts/setup``). 20,000 periods of the
tracking reference, median of 7 repeats. A 1 ms period is ``control.substeps`` MuJoCo steps.
"bare" is a Python loop of ``mujoco.mj_step`` on the exported arm with nothing else; "closed
loop" is ``plants.run_mujoco``, what ``pneumarm track`` runs: per period
``ArmLoop.step_external`` (six encoders, six LESO-NPSMC, valves, muscles, motor), then per
sub-step the actuator torques (``substep_external``) and ``mj_step``. ``mj_step(nstep=N)``
(MuJoCo's own C loop) is shown for scale.
"""

from __future__ import annotations

import mujoco
import numpy as np

from timing import per_call

from pneumarm import description, kinematics, plants, trajectory





def main() -> None:
    desc = description.load()
    ref = trajectory.from_description(desc, kinematics.tracked(desc)).reference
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

    def decoupled():
        plants.arm_loop(desc, "npsmc", ref, 2, coupled=False).run_decoupled(np.zeros((n, 6)))

    t_bare, t_c, t_closed, t_dec = per_call(bare, n), per_call(c_loop, n), per_call(closed, n), per_call(decoupled, n)
    print("| what (per 1 ms period) | median µs | / bare mj_step |\n|---|---|---|")
    print(f"| bare `mj_step` × {substeps}, Python loop | {t_bare * 1e6:.2f} | 1.00 |")
    print(f"| `mj_step(nstep=N)`, MuJoCo's C loop | {t_c * 1e6:.2f} | {t_c / t_bare:.2f} |")
    print(f"| closed loop, `plants.run_mujoco` | {t_closed * 1e6:.2f} | {t_closed / t_bare:.2f} |")
    print(f"| decoupled 6-joint plant, `run_decoupled` (Rust, GIL released, logging included) | {t_dec * 1e6:.2f} | {t_dec / t_bare:.2f} |")
    print(f"\ndecoupled: {1 / t_dec / 1e6:.2f} M arm periods/s = {6 / t_dec / 1e6:.2f} M joint steps/s "
          f"(substeps = {desc.control.substeps})")


if __name__ == "__main__":
    main()
