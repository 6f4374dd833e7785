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


def wall(args: list[str]) -> float:
    """Seconds of one ``pneumarm ARGS`` run (it must succeed)."""
    exe = Path(sys.executable).with_name("pneumarm")
    t0 = time.perf_counter()
    p = subprocess.run([str(exe), *args], capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"pneumarm {' '.join(args)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return elapsed


def main() -> None:
    args = arguments(__doc__, "commands")
    extra = [a for s in SMOKE for a in ("--set", s)] if args.smoke else []
    with tempfile.TemporaryDirectory() as tmp:
        track = [wall(["track", "--quiet", "--out", f"{tmp}/track{i}", *extra, *(["--controller", "npsmc"] if args.smoke else [])])
                 for i in range(1 if args.smoke else 3)]
        reproduce = wall(["reproduce", "--quiet", "--out", f"{tmp}/reproduce", *extra,
                          *(["--plant", "decoupled"] if args.smoke else [])])
    t = {"track": statistics.median(track), "reproduce": reproduce}
    lines = ["| command | wall s | target s | met |", "|---|---|---|---|",
             f"| `pneumarm track --quiet` (4 controllers, MuJoCo arm, no render; median of {len(track)}) | "
             f"{t['track']:.2f} | {TARGETS['track']:.0f} | {'yes' if t['track'] <= TARGETS['track'] else 'no'} |",
             f"| `pneumarm reproduce --quiet` (every experiment, renders, report; one run) | {t['reproduce']:.2f} | "
             f"{TARGETS['reproduce']:.0f} | {'yes' if t['reproduce'] <= TARGETS['reproduce'] else 'no'} |"]
    publish("commands", {"wall_s": t, "track_runs_s": track, "targets_s": TARGETS}, "\n".join(lines),
            "`python benchmarks/commands.py --markdown`", args.markdown, args.smoke)


if __name__ == "__main__":
    main()
