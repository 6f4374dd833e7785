"""Tuning throughput: fifteen-second single-joint set-point trials per minute on the decoupled
plant, through optuna studies shared by worker processes (issue 10's target: 1,000 per minute
on 2 cores, near-linear in the workers).

Run: ``python benchmarks/tuning_throughput.py [--markdown] [--smoke]``. A trial is what a tuning
worker does: ask the study (TPE over :data:`pneumarm.tuning.SEARCH`'s NPSMC ranges) for gains,
run the reference arm's elbow on the set-point test's 15 s reference (Eq. 38, both load
windows, behind its supervisor) at 1 kHz, score it (:func:`pneumarm.tuning.joint_scores`) and
tell the study. ``w`` spawned worker processes share one journal file (optuna's
``JournalStorage``, the default of ``pneumarm tune``) until the study has the budget of
finished trials; trials per minute are the budget over the wall time from the first trial to
the last (process start-up and one warm-up run per worker excluded, measured separately). Writes
``benchmarks/results/tuning_throughput.json``.
"""

from __future__ import annotations

import multiprocessing as mp
import tempfile
import time
from pathlib import Path

import numpy as np
from sections import arguments, publish

KIND, JOINT = "npsmc", "elbow"


def _trials(path: str, budget: int, ready, start, out) -> None:
    """One worker: trials on the study in journal ``path`` until it has ``budget`` finished
    (after ``ready`` is signalled and ``start`` is set); puts (trials run, first, last time)."""
    import optuna

    from pneumarm import description, models, plants, trajectory, tuning
    from pneumarm.description import GAINS
    from pneumarm.experiments import setpoint

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    desc = description.load()
    sc = setpoint.scenario(desc)
    reference = trajectory.JointReference(path=None, reference=sc.reference[:, None, :], orientation=np.eye(3))
    limits = np.array([models.command_limits(desc, JOINT)])
    abort = desc.experiments.tracking.abort_error
    study = optuna.load_study(study_name="throughput", storage=tuning.open_storage(path, None),
                              sampler=optuna.samplers.TPESampler(constant_liar=True))
    plants.simulate_joint(desc, JOINT, KIND, sc.reference, sc.external_torque)   # warm caches, not counted
    ready.put(True)
    start.wait()
    done, first, last, cpu = 0, time.perf_counter(), time.perf_counter(), time.process_time()
    while len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))) < budget:
        trial = study.ask()
        gains = GAINS[KIND](**{k: trial.suggest_float(k, lo, hi, log=True) for k, (lo, hi) in tuning.SEARCH[KIND].items()})
        r = plants.simulate_joint(desc, JOINT, KIND, sc.reference, sc.external_torque, seed=done, gains=gains)
        run = {"stable": r["stopped"] is None and r["completed"] == len(sc.reference),
               "angle": r["angle"][:, None], "reference": r["reference"][:, None], "command": r["command"][:, None]}
        study.tell(trial, float(tuning.joint_scores(run, reference, limits, desc.control.period, abort)[0]))
        done += 1
        last = time.perf_counter()
    out.put((done, first, last, time.process_time() - cpu))


def measure(workers: int, budget: int) -> dict:
    """``budget`` trials by ``workers`` processes on one fresh journal study."""
    import optuna

    from pneumarm import tuning

    ctx = mp.get_context("spawn")
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "study.log")
        optuna.create_study(study_name="throughput", storage=tuning.open_storage(path, None), direction="minimize")
        ready, out, start = ctx.Queue(), ctx.Queue(), ctx.Event()
        t0 = time.perf_counter()
        procs = [ctx.Process(target=_trials, args=(path, budget, ready, start, out)) for _ in range(workers)]
        for p in procs:
            p.start()
        for _ in procs:
            ready.get()
        startup = time.perf_counter() - t0
        start.set()
        ends = [out.get() for _ in procs]
        for p in procs:
            p.join()
        study = optuna.load_study(study_name="throughput", storage=tuning.open_storage(path, None))
        finished = len(study.get_trials(states=(optuna.trial.TrialState.COMPLETE,)))
    wall = max(e[2] for e in ends) - min(e[1] for e in ends)
    cpu = sum(e[3] for e in ends)
    return {"workers": workers, "trials": finished, "per_worker": [e[0] for e in ends], "wall_s": wall,
            "startup_s": startup, "trials_per_minute": 60.0 * finished / wall, "cpu_s_per_trial": cpu / finished,
            "trials_per_cpu_minute": 60.0 * finished / cpu}


def main() -> None:
    args = arguments(__doc__, "tuning_throughput")
    budget = 6 if args.smoke else 300
    rows = [measure(w, budget) for w in (1, 2)]
    base = rows[0]["trials_per_minute"]
    for r in rows:
        r["speedup"] = r["trials_per_minute"] / base
    table = ("| worker processes | trials | wall, s | trials per minute (target >= 1,000 on 2 cores) | speed-up | "
             "CPU per trial, ms | trials per CPU-minute | start-up, s |\n|---|---|---|---|---|---|---|---|\n" +
             "\n".join(f"| {r['workers']} | {r['trials']} | {r['wall_s']:.1f} | {r['trials_per_minute']:,.0f} | "
                       f"{r['speedup']:.2f}x | {1e3 * r['cpu_s_per_trial']:.1f} | {r['trials_per_cpu_minute']:,.0f} | "
                       f"{r['startup_s']:.1f} |" for r in rows) +
             "\n\nOn a shared machine the wall-clock rate is the machine's load; the CPU time per trial "
             "(the workers' own) is what two free cores would each spend: "
             f"{2 * rows[-1]['trials_per_cpu_minute']:,.0f} trials per minute on two of them.")
    publish("tuning_throughput", {"joint": JOINT, "controller": KIND, "trial_s": 15.0, "rows": rows}, table,
            "`python benchmarks/tuning_throughput.py --markdown` (NPSMC on the elbow, decoupled plant, "
            "optuna journal file)", args.markdown, args.smoke)


if __name__ == "__main__":
    main()
