"""Wall times of the commands users wait for: ``pneumarm track`` (no render) and
``pneumarm reproduce``, each a fresh process as a user runs it.

Run: ``python benchmarks/commands.py [--markdown] [--smoke] [--against REV]`` (after ``bash
scripts/setup``). ``track`` is the median of 3 runs, ``reproduce`` one run (it takes tens of
seconds); both with ``--quiet`` into a temporary folder, the interpreter's start and imports
included. ``--against REV`` (a git revision, e.g. ``main``) measures REV's Python front side by
side in the same run, each command alternately this checkout's and REV's (REV's ``python/``
exported with ``git archive``, this checkout's built extension beside it: REV's Rust crates
must be this checkout's), so the two share the machine's load; the table gains REV's columns
and the ratio. ``--smoke`` runs both on a tiny description (a 1 s lap, 2 robustness samples,
0.5 s safety scenarios; ``track`` with NPSMC only, ``reproduce`` on the decoupled plant),
which exercises every path and measures nothing.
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

from sections import ROOT, arguments, publish

#: `--set` items that shrink every experiment of `reproduce` for the smoke run.
SMOKE = ["experiments.tracking.laps=1", "experiments.tracking.lap_time=1.0", "experiments.tracking.approach_time=0.5",
         "experiments.tracking.settle_time=0.2", "experiments.robustness.samples=2", "experiments.workspace.samples=2000",
         "experiments.safety.duration=0.5", "experiments.safety.event_time=0.3", "experiments.safety.move_time=0.2",
         "experiments.safety.settle_time=0.1"]

#: The target wall times (issue 15), s.
TARGETS = {"track": 3.0, "reproduce": 15.0}


def wall(args: list[str], python: Path | None = None) -> tuple[float, float]:
    """Wall and CPU seconds (user + system, the process and its workers) of one
    ``pneumarm ARGS`` run (it must succeed), of the Python front in ``python`` (a ``python/``
    folder; default: this checkout's, as installed)."""
    exe = Path(sys.executable).with_name("pneumarm")
    env = dict(os.environ)
    if python is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(python), *filter(None, [env.get("PYTHONPATH")])])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([str(exe), *args], capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit(f"pneumarm {' '.join(args)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return elapsed, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def export(rev: str, into: Path) -> Path:
    """REV's ``python/`` folder exported into ``into``, with this checkout's built extension
    (so only the Python front differs: REV's Rust crates must be this checkout's)."""
    def git(*a: str, **kw) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, **kw)

    if git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}").returncode != 0:
        sys.exit(f"--against {rev}: not a git revision of {ROOT}")
    if git("diff", "--quiet", rev, "--", "crates", "Cargo.toml", "Cargo.lock").returncode != 0:
        sys.exit(f"--against {rev}: its Rust crates differ from this checkout's; build it in its own worktree")
    tar = git("archive", "--format=tar", rev, "python", check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=tar, check=True)
    for built in (ROOT / "python" / "pneumarm").glob("_core*.so"):
        (into / "python" / "pneumarm" / built.name).write_bytes(built.read_bytes())
    return into / "python"


def main() -> None:
    args = arguments(__doc__, "commands", lambda p: p.add_argument(
        "--against", metavar="REV", help="also measure git revision REV's Python front, alternately with this one"))
    extra = [a for s in SMOKE for a in ("--set", s)] if args.smoke else []
    load = {"start": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory() as tmp:
        fronts = {"this": None}
        if args.against:
            fronts[args.against] = export(args.against, Path(tmp))
        track: dict[str, list] = {k: [] for k in fronts}
        reproduce: dict[str, tuple] = {}
        for i in range(1 if args.smoke else 3):
            for j, (k, python) in enumerate(fronts.items()):
                track[k].append(wall(["track", "--quiet", "--out", f"{tmp}/track-{j}-{i}", *extra,
                                      *(["--controller", "npsmc"] if args.smoke else [])], python))
        for j, (k, python) in enumerate(fronts.items()):
            reproduce[k] = wall(["reproduce", "--quiet", "--out", f"{tmp}/reproduce-{j}", *extra,
                                 *(["--plant", "decoupled"] if args.smoke else [])], python)
    load["end"] = os.getloadavg()[0]
    t = {k: {"track": statistics.median(w for w, _ in track[k]), "reproduce": reproduce[k][0]} for k in fronts}
    cpu = {k: {"track": statistics.median(c for _, c in track[k]), "reproduce": reproduce[k][1]} for k in fronts}
    cores = os.cpu_count() or 1
    other = args.against

    def row(what, c):
        cells = f"| {what} | {t['this'][c]:.2f} | {cpu['this'][c]:.2f} | {cpu['this'][c] / cores:.2f} | "
        if other:
            cells += (f"{t[other][c]:.2f} | {cpu[other][c]:.2f} | {t['this'][c] / t[other][c]:.2f} | "
                      f"{cpu['this'][c] / cpu[other][c]:.2f} | ")
        return cells + f"{TARGETS[c]:.0f} | {'yes' if t['this'][c] <= TARGETS[c] else 'no'} |"

    head = (f"| command | wall s | CPU s (all processes) | CPU s / {cores} cores (the wall time on an idle machine, "
            f"at best) | ")
    if other:
        head += f"`{other}` wall s | `{other}` CPU s | wall / `{other}`'s | CPU / `{other}`'s | "
    head += "target wall s | met |"
    n = len(track["this"])
    lines = [head, "|---" * head.count(" |") + "|",
             row(f"`pneumarm track --quiet` (4 controllers, MuJoCo arm, no render; median of {n})", "track"),
             row("`pneumarm reproduce --quiet` (every experiment, renders, report; one run)", "reproduce"),
             "", "On a machine shared with other work the wall time is mostly waiting for a core; the CPU time "
                 "is what the command itself costs."
             + (f" `{other}`'s runs alternate with this checkout's in the same run (load average "
                f"{load['start']:.1f} at the start, {load['end']:.1f} at the end)." if other else "")]
    runs = {k: {"track_runs_s": [list(r) for r in track[k]], "reproduce_run_s": list(reproduce[k])} for k in fronts}
    publish("commands", {"wall_s": t["this"], "cpu_s": cpu["this"], "track_runs_s": runs["this"]["track_runs_s"],
                         "targets_s": TARGETS, "load_average": load,
                         **({"against": {"revision": other, "wall_s": t[other], "cpu_s": cpu[other], **runs[other]}}
                            if other else {})},
            "\n".join(lines),
            "`python benchmarks/commands.py --markdown" + (f" --against {other}`" if other else "`"),
            args.markdown, args.smoke)


if __name__ == "__main__":
    main()
