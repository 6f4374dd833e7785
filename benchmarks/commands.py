"""Wall times of the commands users wait for: ``pneumarm track`` (no render) and
``pneumarm reproduce``, each a fresh process as a user runs it.

Run: ``python benchmarks/commands.py [--markdown] [--smoke]`` (after ``bash scripts/setup``).
``track`` is the median of 3 runs, ``reproduce`` one run (it takes tens of seconds); both with
``--quiet`` into a temporary folder, the interpreter's start and imports included. ``--smoke``
runs both on a tiny description (a 1 s lap, 2 robustness samples, 0.5 s safety scenarios;
``track`` with NPSMC only, ``reproduce`` on the decoupled plant), which exercises every path
and measures nothing.
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sections import arguments, publish

#: `--set` items that shrink every experiment of `reproduce` for the smoke run.
SMOKE = ["experiments.tracking.laps=1", "experiments.tracking.lap_time=1.0", "experiments.tracking.approach_time=0.5",
         "experiments.tracking.settle_time=0.2", "experiments.robustness.samples=2", "experiments.workspace.samples=2000",
         "experiments.safety.duration=0.5", "experiments.safety.event_time=0.3", "experiments.safety.move_time=0.2",
         "experiments.safety.settle_time=0.1"]

#: The target wall times (issue 15), s.
TARGETS = {"track": 3.0, "reproduce": 15.0}


def wall(args: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds (user + system, the process and its workers) of one
    ``pneumarm ARGS`` run (it must succeed)."""
    exe = Path(sys.executable).with_name("pneumarm")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([str(exe), *args], capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit(f"pneumarm {' '.join(args)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return elapsed, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    args = arguments(__doc__, "commands")
    extra = [a for s in SMOKE for a in ("--set", s)] if args.smoke else []
    with tempfile.TemporaryDirectory() as tmp:
        track = [wall(["track", "--quiet", "--out", f"{tmp}/track{i}", *extra, *(["--controller", "npsmc"] if args.smoke else [])])
                 for i in range(1 if args.smoke else 3)]
        reproduce = wall(["reproduce", "--quiet", "--out", f"{tmp}/reproduce", *extra,
                          *(["--plant", "decoupled"] if args.smoke else [])])
    t = {"track": statistics.median(w for w, _ in track), "reproduce": reproduce[0]}
    cpu = {"track": statistics.median(c for _, c in track), "reproduce": reproduce[1]}
    cores = os.cpu_count() or 1

    def row(what, k):
        return (f"| {what} | {t[k]:.2f} | {cpu[k]:.2f} | {cpu[k] / cores:.2f} | {TARGETS[k]:.0f} | "
                f"{'yes' if t[k] <= TARGETS[k] else 'no'} |")

    lines = [f"| command | wall s | CPU s (all processes) | CPU s / {cores} cores (the wall time on an idle machine, "
             f"at best) | target wall s | met |", "|---|---|---|---|---|---|",
             row(f"`pneumarm track --quiet` (4 controllers, MuJoCo arm, no render; median of {len(track)})", "track"),
             row("`pneumarm reproduce --quiet` (every experiment, renders, report; one run)", "reproduce"),
             "", "On a machine shared with other work the wall time is mostly waiting for a core; the CPU time "
                 "is what the command itself costs."]
    publish("commands", {"wall_s": t, "cpu_s": cpu, "track_runs_s": [list(r) for r in track], "targets_s": TARGETS},
            "\n".join(lines),
            "`python benchmarks/commands.py --markdown`", args.markdown, args.smoke)


if __name__ == "__main__":
    main()
