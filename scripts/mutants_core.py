"""Mutation testing of the Rust core with cargo-mutants, chunk by chunk, into results/mutants.json.

cargo-mutants changes one operator, return value or match arm of ``pneumarm-core`` at a
time and runs tests against it; a mutant is *caught* when they fail. Each chunk of files
(``CHUNKS``, the newest modules first) is run into its own folder, so that a run cut short
still leaves whole chunks, against the unit tests of its own layer only (``cargo test --lib
safety::``: the tests mirror the source), proptest at 64 cases. The integration and doc
tests are left out: with them a mutant took several times longer on the shared two cores (the
doc tests' one rustc per example, the closed-loop integration tests). A mutant that only
those (or proptest's other cases) would catch counts as a survivor: the score is a lower bound.

``python scripts/mutants_core.py`` runs every chunk (``--only NAME ...`` some, ``--list``
counts their mutants without running them) and records; ``--rerun`` reruns only the
survivors of each chunk (named to cargo-mutants one by one, ``--re``) once tests are written for them
(each rerun's outcomes kept beside the first run's), and ``--record`` only merges the
folders into ``results/mutants.json`` (the first run's counts, its survivors, the reruns'
outcome and the score after them; the last run of the chunks not run again kept as
``previous_run``) and the first run's survivors into ``results/mutants_missed.txt``. A
survivor of the reruns needs its reason in ``EQUIVALENT`` (a mutant that changes no
behaviour); recording fails without one. ``docs/testing.md`` shows the numbers from there
(``scripts/numbers.py``).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "results" / "mutants.json"
MISSED = ROOT / "results" / "mutants_missed.txt"
SRC = "crates/pneumarm-core/src/"

#: The chunks in the order they run: name -> (the unit tests' filter, the --file globs from
#: the workspace root).
CHUNKS = {
    "safety": ("safety::", [SRC + "safety/*.rs"]),
    "fault": ("sim::fault::", [SRC + "sim/fault.rs"]),
    "sim": ("sim::", [SRC + "sim/plant.rs", SRC + "sim/arm.rs"]),
    "control": ("control::", [SRC + "control/*.rs"]),
    "actuation": ("actuation::", [SRC + "actuation/*.rs"]),
    "trajectory": ("kinematics::trajectory::", [SRC + "kinematics/trajectory.rs"]),
    "kinematics": ("kinematics::", [SRC + "kinematics/" + f for f in
                                    ("dh.rs", "structured.rs", "sincos.rs", "closed_form.rs",
                                     "chain.rs")]),
}

#: Survivors that change no behaviour, by their name without line and column
#: (``file: replace ... in ...``), and why.
SUP = SRC + "safety/supervisor.rs: "
EQUIVALENT: dict[str, str] = {
    SUP + "replace > with >= in approach":
        "the branch is reached only when |target - x| > step >= 0, so target != x there",
    SUP + "replace > with >= in SupervisorParams::safe_output":
        "vent's three comparisons: fall(p, to) at p == to gives max(p - d, to) = p either way; "
        "with l != r and the higher side exactly at safe_pressure both branches leave both "
        "sides where they are; l > r is asked only where l != r",
    SUP + "replace > with >= in SupervisorParams::step":
        "the valve model's update, estimate + lag (output - estimate), run at lag exactly 0 (no "
        "model) adds 0 times a finite difference: the estimate stays what it was, the pressures "
        "at the start, as without the update",
}

EQUIVALENT[SRC + "safety/contact.rs: replace * with / in ContactParams::step"] = (
    "each of the three (the seen reference's step, its lead over the reading, its place at the "
    "lead) multiplies by ahead, the sign of target - seen, taken where |target - seen| > "
    "rejoin_step > 0, so exactly 1 or -1: x / 1 = x * 1 and x / -1 = x * -1 exactly")

EQUIVALENT[SRC + "control/npsmc.rs: replace > with >= in symmetric_clamp"] = (
    "at y == limit the branch sets y to limit, the value it already has")

EQUIVALENT[SRC + "actuation/muscle.rs: replace > with >= in MuscleParams::force"] = (
    "at a force of exactly 0 both return 0 (the mutant the f it computed, 0 or -0, equal to 0 in "
    "every comparison and sum the models make of it)")

EQUIVALENT[SRC + "control/observer.rs: replace > with >= in LesoParams::with_input_model"] = (
    "a lag of exactly 0 gives 1 - exp(-T/0) = 1 - exp(-inf) = 1, the factor of no lag, either way")

TIMEOUT_S = 60

#: How a ``--shard`` sample is drawn (cargo-mutants' ``--sharding``).
SHARDING = "round-robin"


def cargo_mutants(chunk: str, folder: Path, *extra: str) -> list[str]:
    """The cargo-mutants command line for one chunk."""
    tests, files = CHUNKS[chunk]
    args = ["cargo", "mutants", "-p", "pneumarm-core", "--cargo-arg=--lib", f"--cargo-test-arg={tests}",
            # The mutated crate unoptimised and without debug info (Cargo.toml builds it at
            # opt-level 2 for the tests' speed): a mutant in a quarter of the time, deps untouched.
            "--cargo-arg=--config=profile.dev.package.pneumarm-core.debug=0",
            "--cargo-arg=--config=profile.dev.package.pneumarm-core.opt-level=0",
            "--gitignore=true",  # not the .venv (half a gigabyte) into every copy of the tree
            "-o", str(folder / chunk)]
    for f in files:
        args += ["--file", f]
    return args + list(extra)


def key(name: str) -> str:
    """A mutant's name without its line and column, the key of ``EQUIVALENT``."""
    return re.sub(r"^([^:]+):\d+:\d+: ", r"\1: ", name)


def chunk_of(name: str) -> str | None:
    """The chunk whose files hold the mutant ``name`` (its path before the line number)."""
    path = name.split(":", 1)[0]
    return next((c for c, (_, files) in CHUNKS.items() if any(fnmatch.fnmatch(path, f) for f in files)), None)


#: What cargo or rustc print when the disk is full: the build failed, not the mutant.
DISK_FULL = "No space left on device"


def outcomes(path: Path) -> dict[str, str]:
    """Mutant name -> cargo-mutants' summary (CaughtMutant, MissedMutant, Timeout, Unviable),
    or ``NotTested`` where the log shows the disk was full (neither caught nor unviable)."""
    data = json.loads(path.read_text())
    result = {}
    for o in data["outcomes"]:
        if o["scenario"] == "Baseline":
            continue
        log = path.parent / o["log_path"]
        broken = log.exists() and DISK_FULL in log.read_text(errors="replace")
        result[o["scenario"]["Mutant"]["name"]] = "NotTested" if broken else o["summary"]
    return result


def counts(result: dict[str, str]) -> dict:
    """caught, missed, timeout, unviable, viable and the score (caught over viable)."""
    n = {k: sum(v == s for v in result.values()) for k, s in
         [("caught", "CaughtMutant"), ("missed", "MissedMutant"), ("timeout", "Timeout"), ("unviable", "Unviable")]}
    n["not_tested"] = sum(v == "NotTested" for v in result.values())
    n["mutants"] = len(result)
    n["viable"] = n["caught"] + n["missed"] + n["timeout"]
    n["score"] = n["caught"] / n["viable"] if n["viable"] else 1.0
    return n


def record(folder: Path) -> dict:
    """Merges every chunk folder into ``results/mutants.json`` and ``mutants_missed.txt``."""
    first: dict[str, str] = {}
    reruns: dict[str, str] = {}
    per_chunk = {}
    times = []
    for chunk, (tests, files) in CHUNKS.items():
        base = folder / chunk
        kept = base / "first" / "outcomes.json"
        latest = base / "mutants.out" / "outcomes.json"
        if not (kept.exists() or latest.exists()):
            continue
        result = outcomes(kept if kept.exists() else latest)
        meta = json.loads((kept if kept.exists() else latest).read_text())
        times.append((meta["start_time"], meta["end_time"], meta["cargo_mutants_version"]))
        # A chunk cut short still counts what it tested, marked incomplete.
        # shard.txt: "K/N round-robin"; a bare "K/N" is a run before --sharding was given (slice).
        shard, _, sharding = (base / "shard.txt").read_text().strip().partition(" ") if (base / "shard.txt").exists() else (None, "", "")
        # An interrupted run has no end time (its total_mutants is then what it had tested).
        per_chunk[chunk] = {"files": files, "tests": tests,
                            "complete": len(result) == meta["total_mutants"] and meta.get("end_time") is not None,
                            "shard": shard, "sharding": (sharding or "slice") if shard else None,
                            "shard_every": int(shard.split("/")[1]) if shard else None, **counts(result)}
        first.update(result)
        for rerun in sorted(base.glob("rerun-*/outcomes.json"), key=lambda r: int(r.parent.name.split("-")[1])):
            reruns.update({n: v for n, v in outcomes(rerun).items() if v != "NotTested"})
    if not first:
        raise SystemExit(f"mutants_core: no chunk has run yet under {folder}")
    previous = json.loads(OUT.read_text()) if OUT.exists() else {}
    done = [c for c in CHUNKS if c in per_chunk]
    # A chunk recorded before and not run here keeps its recorded outcome: its counts, and its
    # survivors (mutants_missed.txt) with what their reruns found.
    carried = {c: v for c, v in previous.get("per_chunk", {}).items() if c in CHUNKS and c not in per_chunk}
    old_missed = [line for line in MISSED.read_text().splitlines()] if MISSED.exists() else []
    carried_survivors = [n for n in old_missed if chunk_of(n) in carried]
    for chunk, entry in carried.items():
        shard = entry.get("shard")
        per_chunk[chunk] = {**entry, "recorded": entry.get("recorded", previous.get("end_time")),
                            # Recorded before these keys: a sample then was a slice (the default).
                            "sharding": entry.get("sharding", "slice" if shard else None),
                            "shard_every": entry.get("shard_every", int(shard.split("/")[1]) if shard else None)}
    old_reruns = previous.get("reruns", {})
    reruns.update({n: "CaughtMutant" if v == "caught" else "MissedMutant" for n, v in old_reruns.items()
                   if chunk_of(n) in carried})
    total = {k: sum(c[k] for c in per_chunk.values()) for k in
             ("caught", "missed", "timeout", "unviable", "not_tested", "mutants", "viable")}
    total["score"] = total["caught"] / total["viable"] if total["viable"] else 1.0
    survivors = sorted([n for n, s in first.items() if s in ("MissedMutant", "Timeout")] + carried_survivors)
    reruns = {n: v for n, v in reruns.items() if n in survivors}   # a wider rerun tested others too
    still = [n for n in survivors if reruns.get(n, first.get(n, "MissedMutant")) != "CaughtMutant"]
    unexplained = [n for n in still if key(n) not in EQUIVALENT]
    data = {
        "total_mutants": total["mutants"], "caught": total["caught"], "missed": total["missed"],
        "timeout": total["timeout"], "unviable": total["unviable"], "viable": total["viable"],
        "not_tested": total["not_tested"],
        "score": total["score"],
        "cargo_mutants_version": times[0][2], "start_time": min(t[0] for t in times), "end_time": max((t[1] for t in times if t[1]), default=None),
        "chunks_run": done, "chunks_recorded_before": sorted(carried),
        "chunks_not_run": [c for c in CHUNKS if c not in per_chunk],
        "per_chunk": per_chunk,
        "reruns": {n: ("caught" if s == "CaughtMutant" else "survived") for n, s in sorted(reruns.items())},
        "caught_after_reruns": total["caught"] + len(survivors) - len(still),
        "score_after_reruns": (total["caught"] + len(survivors) - len(still)) / total["viable"],
        "still_surviving": [{"name": n, "why": EQUIVALENT.get(key(n))} for n in still],
        "previous_run": previous.get("previous_run", previous if "per_chunk" not in previous else None),
        "note": "cargo mutants -p pneumarm-core --cargo-arg=--lib --cargo-test-arg=LAYER:: chunk by chunk "
                "(scripts/mutants_core.py, each chunk against its own layer's unit tests); the first run's counts, "
                "then the survivors rerun once tests were written for them; a chunk with a shard K/N tested every "
                "N-th mutant only (a sample); chunks_recorded_before keep the outcome of an earlier run",
    }
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    tmp.replace(OUT)
    MISSED.write_text("".join(n + "\n" for n in survivors))
    print(f"{total['caught']} of {total['viable']} viable caught ({total['score']:.1%}); "
          f"after reruns {data['caught_after_reruns']} ({data['score_after_reruns']:.1%}); chunks run {', '.join(done)}"
          + (f"; recorded before {', '.join(sorted(carried))}" if carried else ""))
    if unexplained:
        print("mutants_core: survivors without a reason in EQUIVALENT:", *unexplained, sep="\n  ", file=sys.stderr)
        raise SystemExit(1)
    return data


def survivors_left(base: Path) -> list[str]:
    """The first run's survivors in the chunk folder ``base`` not caught by a rerun since.

    They are named to cargo-mutants one by one rather than with ``--iterate``, which skips
    only the mutants caught before: after a ``--shard`` sample it would test every mutant
    the sample left out."""
    first = outcomes(base / "first" / "outcomes.json")
    caught = {n for r in base.glob("rerun-*/outcomes.json") for n, v in outcomes(r).items() if v == "CaughtMutant"}
    return sorted(n for n, v in first.items() if v in ("MissedMutant", "Timeout") and n not in caught)


def regex_escape(name: str) -> str:
    """``name`` as a literal for the Rust regex crate (``--re``): its metacharacters escaped."""
    return re.sub(r"([\\.+*?()|\[\]{}^$])", r"\\\1", name)


def shard(text: str) -> str:
    """``K/N`` with 0 <= K < N, as cargo-mutants' ``--shard`` takes it."""
    k, _, n = text.partition("/")
    if not (k.isdigit() and n.isdigit() and 0 <= int(k) < int(n)):
        raise argparse.ArgumentTypeError(f"--shard {text}: expected K/N with 0 <= K < N, e.g. 0/4")
    return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", action="store_true", help="count each chunk's mutants, run nothing")
    parser.add_argument("--only", nargs="+", metavar="CHUNK", choices=list(CHUNKS), help="only these chunks")
    parser.add_argument("--rerun", action="store_true", help="rerun only each chunk's survivors (cargo mutants --re NAME ...)")
    parser.add_argument("--shard", metavar="K/N", type=shard,
                        help="test only every N-th mutant of each chunk, from the K-th (cargo mutants --shard "
                             "--sharding round-robin): a sample over all the chunk's files whose score estimates "
                             "the chunk's, recorded as such")
    parser.add_argument("--record", action="store_true", help="only merge the chunk folders into results/")
    parser.add_argument("--jobs", type=int, default=1, help="cargo-mutants jobs (default: 1)")
    parser.add_argument("--dir", type=Path, default=ROOT / "target" / "mutants", help="the chunks' folders (default: target/mutants)")
    args = parser.parse_args()
    chunks = [c for c in CHUNKS if not args.only or c in args.only]
    if args.list:
        for chunk in chunks:
            p = subprocess.run(cargo_mutants(chunk, Path(tempfile.gettempdir()), "--list"), cwd=ROOT,
                               capture_output=True, text=True, check=True)
            print(f"{chunk:12s} {len(p.stdout.splitlines()):5d}  {' '.join(CHUNKS[chunk][1])}")
        return 0
    if not args.record:
        # Dependencies built once for every chunk; proptest's 64 cases instead of 256 (a mutant
        # only these would catch in the other 192 counts as a survivor).
        # Never two builds on one target dir: cargo names the crate's artefacts alike from every
        # copy of the tree, so one job would test the other's mutant. With --jobs > 1 each of
        # cargo-mutants' copies keeps its own target/ (its dependencies built once per copy).
        # No failure persistence: cargo-mutants tests every mutant in one copy of the tree, so
        # a case proptest saved for one mutant (proptest-regressions/) would be replayed against
        # every later one, and a saved case that fails on any code (a property test's input the
        # settings refuse, reached by shrinking) would "catch" them all.
        env = {**os.environ, "PROPTEST_CASES": "64", "PROPTEST_DISABLE_FAILURE_PERSISTENCE": "1"}
        env.pop("CARGO_TARGET_DIR", None)
        if args.jobs == 1:
            env["CARGO_TARGET_DIR"] = str(args.dir / "target")
        baseline = "run"
        for chunk in chunks:
            extra = ["--timeout", str(TIMEOUT_S), "-j", str(args.jobs), "--baseline", baseline]
            shard_file = args.dir / chunk / "shard.txt"
            if args.shard and not args.rerun:
                # Round-robin: mutant i on shard i % N, a sample spread over every file of the
                # chunk (cargo-mutants' default, slice, gives shard 0 the first N-th of the
                # list: the first file or two only).
                extra += ["--shard", args.shard, "--sharding", SHARDING]
                shard_file.parent.mkdir(parents=True, exist_ok=True)
                shard_file.write_text(f"{args.shard} {SHARDING}\n")
            elif not args.rerun:
                shard_file.unlink(missing_ok=True)
            if args.rerun:
                kept = args.dir / chunk / "first"
                if not kept.exists():
                    shutil.copytree(args.dir / chunk / "mutants.out", kept)
                left = survivors_left(args.dir / chunk)
                if not left:
                    print(f"mutants_core: {chunk}: no survivor left", flush=True)
                    continue
                extra += [a for n in left for a in ("--re", f"^{regex_escape(n)}$")]
            print(f"mutants_core: {chunk}", flush=True)
            (args.dir / chunk).mkdir(parents=True, exist_ok=True)  # cargo-mutants makes only the last level
            subprocess.run(["nice", "-n", "10", *cargo_mutants(chunk, args.dir, *extra)], cwd=ROOT, env=env)
            if args.rerun:  # each rerun tests only the survivors of the one before: keep them all
                done = len(list((args.dir / chunk).glob("rerun-*")))
                kept = args.dir / chunk / f"rerun-{done + 1}"
                kept.mkdir()
                shutil.copyfile(args.dir / chunk / "mutants.out" / "outcomes.json", kept / "outcomes.json")
                shutil.copytree(args.dir / chunk / "mutants.out" / "log", kept / "log")
            baseline = "skip"
    record(args.dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
