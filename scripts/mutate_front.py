"""Targeted mutation testing of the Python front: does the suite notice a plausible bug?

Each mutant below changes one thing a real bug could change (a sign, a bound, a forgotten
term, a dropped check) in ``description.py``, ``models.py``, ``trajectory.py``,
``results.py`` or the identification modules (muscle, valve, joint). For each, a copy of the package with that one
change is put first on ``PYTHONPATH`` and the tests that cover the module run against it
(the worktree is never touched, so other work can go on); the mutant is *caught* when they
fail. ``python scripts/mutate_front.py`` runs them all (``--only ID ...`` some, ``--list``
lists them) and writes ``results/mutants_front.json``, the score and every survivor with
its reason; ``--only ID ... --record`` reruns survivors once tests are written for them and
adds the outcome (and the score counting it) to that file; ``docs/testing.md`` shows the score from there (``scripts/numbers.py``).

A mutant whose text is no longer found in its file fails the run: the list stays in step
with the code.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "python" / "pneumarm"
OUT = ROOT / "results" / "mutants_front.json"

#: The tests that cover each mutated module (files under tests/, the ones written for
#: survivors first so that a rerun stops early), besides the module's own doctests. The identification loop's (``test_identify_loop.py``, minutes per run) is left out.
TESTS = {
    "description.py": ["test_description_bounds.py", "test_description.py"],
    "models.py": ["test_models_front.py", "test_description.py", "test_joint.py", "test_pairs.py"],
    "trajectory.py": ["test_front_survivors.py", "test_arm.py", "test_examples.py"],
    "results.py": ["test_front_survivors.py", "test_results.py"],
    "identify/muscle.py": ["test_identify_survivors.py", "test_identify_muscle.py"],
    "identify/valve.py": ["test_identify_survivors.py", "test_identify_valve.py"],
    "identify/joint.py": ["test_identify_survivors.py", "test_identify_joint.py"],
}


@dataclass(frozen=True)
class Mutant:
    """``find`` (once in ``file``) replaced by ``replace``: the bug ``what`` describes."""

    id: str
    file: str
    find: str
    replace: str
    what: str


M = Mutant
MUTANTS = [
    # description.py: the range checks every entry point relies on
    M("desc-lo-open", "description.py", "(v > lo if lo_open else v >= lo)", "(v >= lo)",
      "an open lower bound accepts its end point"),
    M("desc-hi-open", "description.py", "(v < hi if hi_open else v <= hi)", "(v <= hi)",
      "an open upper bound accepts its end point"),
    M("desc-number-bool", "description.py",
      'if isinstance(v, bool) or not isinstance(v, (int, float)):\n            raise self.error(name, "must be a number")',
      'if not isinstance(v, (int, float)):\n            raise self.error(name, "must be a number")',
      "true/false accepted as a number"),
    M("desc-integer-bool", "description.py",
      'if isinstance(v, bool) or not isinstance(v, int):\n            raise self.error(name, f"must be an integer',
      'if not isinstance(v, int):\n            raise self.error(name, f"must be an integer',
      "true/false accepted as an integer"),
    M("desc-integer-range", "description.py", "        if not lo <= v <= hi:\n            raise self.error(name, f\"must be an integer",
      "        if not lo <= v:\n            raise self.error(name, f\"must be an integer", "an integer above its range accepted"),
    M("desc-numbers-range", "description.py", "if f is None or not lo <= f <= hi:", "if f is None:",
      "a list's numbers not range-checked"),
    M("desc-motor-limits", "description.py", 'if j["limits"][0] >= j["limits"][1]:', 'if j["limits"][0] > j["limits"][1]:',
      "a motor's empty range [a, a] accepted"),
    M("desc-pma-limits", "description.py", "if lim and lim[0] > lim[1]:", "if lim and lim[0] > lim[1] + 1.0:",
      "a pair's reversed limits accepted"),
    M("desc-load-window-end", "description.py", "or not 0.0 <= w[0] < w[1] <= duration):", "or not 0.0 <= w[0] < w[1]):",
      "a load window past the experiment's end accepted"),
    M("desc-switch-open", "description.py", 'lo=0.0, hi=duration, lo_open=True, hi_open=True)', 'lo=0.0, hi=duration)',
      "a set-point switch at t = 0 or at the end accepted"),
    M("desc-path-length", "description.py", "tr.number(\"settle_time\", lo=0.0, hi=3600.0) > 3600.0:",
      "tr.number(\"settle_time\", lo=0.0, hi=3600.0) > 36000.0:", "a path longer than an hour accepted"),
    M("desc-max-joints", "description.py", "if len(joints_raw) > MAX_JOINTS:", "if len(joints_raw) > MAX_JOINTS + 1:",
      "an arm of MAX_JOINTS + 1 joints accepted"),
    M("desc-plant-adds", "description.py", "if name not in model.get(table, {}):", "if name in ():",
      "the plant may add a joint, muscle or valve the model lacks"),
    M("desc-plant-label", "description.py", 'sources[key[6:]] = f"{label}: [plant]"', "sources[key[6:]] = label",
      "a plant error does not say it is the [plant] table"),
    M("desc-perturb-scale", "description.py", "node[leaf] = float(value) * factor", "node[leaf] = float(value)",
      "a perturbation changes nothing"),
    M("desc-perturb-factor", "description.py", "or not math.isfinite(factor) or factor <= 0:", "or not math.isfinite(factor):",
      "a negative perturbation factor accepted"),
    # models.py: what the Rust objects are built from
    M("models-force-scale", "models.py", "return Muscle(k11 * s, k21 * s, k31 * s, mu,", "return Muscle(k11 * s, k21 * s, k31, mu,",
      "force_scale not applied to k31"),
    M("models-gravity-phase", "models.py", "math.atan2(-gravity[0], -gravity[1])", "math.atan2(gravity[0], -gravity[1])",
      "the gravity phase φ mirrored"),
    M("models-apparent-armature", "models.py", "apparent = 1.0 / np.linalg.inv(full)[i, i] - model.dof_armature[i]",
      "apparent = 1.0 / np.linalg.inv(full)[i, i]", "the apparent inertia keeps the motor's armature"),
    M("models-b-inertia", "models.py", "return pma_joint(desc, joint_name, arm).input_gain(0.0) * load.inertia / felt",
      "return pma_joint(desc, joint_name, arm).input_gain(0.0) * felt / load.inertia",
      "the coupled arm's nominal gain scaled the wrong way"),
    M("models-spring-sign", "models.py",
      "(joint.muscle_torque(-h, p0, p0) - joint.muscle_torque(h, p0, p0)) / (2 * h)",
      "(joint.muscle_torque(h, p0, p0) - joint.muscle_torque(-h, p0, p0)) / (2 * h)",
      "the spring compensation's sign flipped"),
    M("models-spring-switch", "models.py", "if not desc.controllers.spring_compensation or desc.model.joint(joint_name).is_motor:",
      "if desc.model.joint(joint_name).is_motor:", "controllers.spring_compensation = false ignored"),
    M("models-input-model-switch", "models.py", "return valve_model(desc, joint_name) if desc.controllers.observer_input_model else (0.0, 0.0)",
      "return valve_model(desc, joint_name)", "controllers.observer_input_model = false ignored"),
    M("models-input-lag-mean", "models.py", "return (sum(v.time_constant for v in valves) / 2,",
      "return (sum(v.time_constant for v in valves),", "the LESO's valve lag the sum of the two, not their mean"),
    M("models-pid-ki", "models.py", "ki = g.kp / nominal, g.kd / nominal, g.ki_over_kp * g.kp / nominal",
      "ki = g.kp / nominal, g.kd / nominal, g.ki_over_kp / nominal", "PID's integral gain not scaled by kp"),
    M("models-psmc-limit", "models.py", "force_limit=min(-lo, hi),", "force_limit=max(-lo, hi),",
      "PSMC's force limit the larger side's reach"),
    M("models-urdf-narrow", "models.py", "out[i] = (max(out[i][0], lo), min(out[i][1], hi))",
      "out[i] = (min(out[i][0], lo), max(out[i][1], hi))", "a URDF's limits widen the joint's instead of narrowing"),
    M("models-bias-check", "models.py", "if side.muscle.max_pressure <= arm.pneumatics.bias_pressure:",
      "if side.muscle.max_pressure <= 0:", "a muscle rated below P0 accepted"),
    M("models-valve-reach", "models.py", "if side.valve.full_scale_pressure < cap:", "if side.valve.full_scale_pressure < 0:",
      "a valve that cannot reach its muscle's pressure accepted"),
    M("models-stroke-check", "models.py", "if j.limits[0] < lo - 1e-12 or j.limits[1] > hi + 1e-12:",
      "if j.limits[0] < lo - 1e-12:", "limits past the muscle stroke's upper end accepted"),
    M("models-setpoint-limits", "models.py", "        if not lo <= v <= hi:\n            raise _error(desc.layers, f\"experiments.setpoint.{key}\"",
      "        if not lo <= v:\n            raise _error(desc.layers, f\"experiments.setpoint.{key}\"",
      "a set-point above the joint's limit accepted"),
    M("models-plant-located", "models.py", 'prefixes = ("plant.", "") if plant else ("",)', 'prefixes = ("",)',
      "a bad [plant] override reported at the model's table"),
    # trajectory.py: the references the controllers follow
    M("traj-quintic-acc", "trajectory.py", "60 * t - 180 * t**2 + 120 * t**3", "60 * t - 180 * t**2 + 60 * t**3",
      "the quintic's second derivative wrong"),
    M("traj-circle-vel", "trajectory.py", "f1 = np.stack([-size * np.sin(phi), size * np.cos(phi), 0 * phi], 1)",
      "f1 = np.stack([size * np.sin(phi), size * np.cos(phi), 0 * phi], 1)", "the circle's velocity direction wrong"),
    M("traj-lemniscate-acc", "trajectory.py", "-2 * size * np.sin(2 * phi)", "-size * np.sin(2 * phi)",
      "the lemniscate's acceleration wrong"),
    M("traj-tangential", "trajectory.py", "(f2 * dphi[:, None] ** 2 + f1 * ddphi[:, None]) @ rot.T",
      "(f2 * dphi[:, None] ** 2) @ rot.T", "the path's tangential acceleration left out"),
    M("traj-plane", "trajectory.py", "[-s, 0.0, c]]", "[s, 0.0, c]]", "the path plane's tilt not a rotation"),
    M("traj-segment-speed", "trajectory.py", "np.maximum(1.875 * lengths / speed, period)", "np.maximum(1.5 * lengths / speed, period)",
      "a segment's peak speed above `speed`"),
    M("traj-segment-acc", "trajectory.py", "acc[window] = sdd[:, None] * d / dur**2", "acc[window] = sdd[:, None] * d / dur",
      "a segment's acceleration not scaled by its duration squared"),
    M("traj-jdot", "trajectory.py", "qdd = _least_squares(jacs, accels - (jds @ qd[:, :, None])[:, :, 0])",
      "qdd = _least_squares(jacs, accels)", "the joint accelerations leave out J̇ q̇"),
    M("traj-null-space", "trajectory.py", "    if redundant:   # d/dt", "    if False:   # d/dt",
      "a redundant arm's null-space turn left out"),
    M("traj-joint-limit", "trajectory.py", "if min(v - lo, hi - v) < 1e-6]", "if min(v - lo, hi - v) < -1.0]",
      "a path onto a hard stop accepted"),
    M("traj-singular", "trajectory.py", "        if manipulability < singular_tolerance:",
      "        if manipulability < 0:", "a path through a singularity accepted"),
    M("traj-move-vel", "trajectory.py", "sd[:, None] * delta / duration,", "sd[:, None] * delta,",
      "the approach move's velocity not scaled by its duration"),
    M("traj-waypoint-range", "trajectory.py", "or abs(v) > 100.0 for v in values):", "or abs(v) > 1000.0 for v in values):",
      "waypoints 100 m away accepted"),
    M("traj-waypoint-header", "trajectory.py", "if n == 1 and not rows and all(v is None for v in values):",
      "if n == 1 and not rows and any(v is None for v in values):", "a bad first row skipped as a header"),
    # results.py: atomic files and run manifests
    M("results-stale-inside", "results.py", "if stale.is_relative_to(folder) and stale.is_file():", "if stale.is_file():",
      "a manifest can delete files outside its folder"),
    M("results-stale-kept", "results.py", "                stale.unlink()", "                pass",
      "a previous run's files kept beside the new run's"),
    M("results-nonfinite", "results.py", "return f if math.isfinite(f) else None", "return f",
      "NaN/inf written into JSON"),
    M("results-no-record", "results.py", "        raise\n    _record(path)", "        raise",
      "written files not recorded in the manifest"),
    M("results-tmp-left", "results.py", "        Path(tmp).unlink(missing_ok=True)\n        raise", "        raise",
      "an interrupted write leaves its temporary file"),
    M("results-status", "results.py", '_RUN["manifest"]["status"] = status', '_RUN["manifest"]["status"] = "complete"',
      "an interrupted run's manifest says complete"),
    M("results-duplicate", "results.py", '    if name not in _RUN["manifest"]["files"]:\n', "    if True:\n",
      "a file written twice listed twice"),
    # identify: fits to a lab's measurements
    M("valve-euler", "identify/valve.py", "alpha = -math.expm1(-period / tau)", "alpha = period / tau",
      "the valve's step response by Euler instead of the exact discretisation"),
    M("valve-delay-off-by-one", "identify/valve.py", "delayed = c[first - delay:n - 1 - delay]",
      "delayed = c[first - delay + 1:n - delay]", "the delay one sample short"),
    M("valve-scan-limit", "identify/valve.py", "if d_max > 0 and best == d_max:", "if d_max > 0 and best == d_max + 1:",
      "a delay on the scan's limit accepted"),
    M("valve-ci", "identify/valve.py", "stats.t.ppf(0.975, dof)", "stats.t.ppf(0.75, dof)", "τ's 95 % interval too narrow"),
    M("valve-ratio", "identify/valve.py", "ratio = float(min(neighbours) / costs[best])", "ratio = float(max(neighbours) / costs[best])",
      "the delay's sharpness from the wrong neighbour"),
    M("muscle-d-term", "identify/muscle.py", "+ d * p_bar * kappa_percent + e * p_bar + f", "+ d * kappa_percent + e * p_bar + f",
      "Sárosi's d term without the pressure"),
    M("muscle-percent", "identify/muscle.py", "p, k, y = data.pressure / 1e5, 100.0 * data.contraction, data.force",
      "p, k, y = data.pressure / 1e5, 10.0 * data.contraction, data.force", "contraction not in percent"),
    M("muscle-slack", "identify/muscle.py", "return np.maximum(0.0, _sarosi(theta, p, k)) + h * loop - y",
      "return _sarosi(theta, p, k) + h * loop - y", "a slack muscle fitted as pushing"),
    M("muscle-hysteresis-sign", "identify/muscle.py", "if hysteresis and h < -interval[6]:", "if hysteresis and h < -1e9:",
      "up and down sweeps swapped accepted"),
    M("muscle-stroke", "identify/muscle.py", "return reach if g(reach) > 0 else brentq(g, 0.0, reach)", "return reach",
      "the stroke not where the fitted force reaches zero"),
    M("muscle-identifiable", "identify/muscle.py", "if w > CI_FACTOR * abs(v)]", "if w > 1e9 * CI_FACTOR * abs(v)]",
      "undetermined coefficients accepted"),
    M("joint-phase", "identify/joint.py", "gravity, phase = math.hypot(a, c), math.atan2(c, a)",
      "gravity, phase = math.hypot(a, c), math.atan2(a, c)", "the gravity phase from swapped terms"),
    M("joint-smooth-scale", "identify/joint.py", "smooth = np.cumsum(np.cumsum(second))[: n - 2] * period**2",
      "smooth = np.cumsum(np.cumsum(second))[: n - 2] * period", "the smoothing kernel mis-scaled"),
    M("joint-external", "identify/joint.py", "torque = filtered(bare + log.external_torque)", "torque = filtered(bare)",
      "the logged external torque ignored"),
    M("joint-vague", "identify/joint.py", "vague = [k for k in checked if half[k] >= abs(x[k])]",
      "vague = [k for k in checked if half[k] >= 1e9 * abs(x[k])]", "undetermined parameters accepted"),
    M("joint-negative", "identify/joint.py", "negative = [k for k in checked if x[k] < 0]",
      "negative = [k for k in checked if x[k] < -1e300]", "negative inertia or friction accepted"),
    M("joint-newey-west", "identify/joint.py", "meat += (1 - lag / (lags + 1)) * (cross + cross.T)", "meat += 0 * (cross + cross.T)",
      "the correlated residuals ignored in the intervals"),
    M("joint-gain-ci", "identify/joint.py", 'confidence["input_gain"] = gain * confidence["inertia"] / values["inertia"]',
      'confidence["input_gain"] = confidence["inertia"]', "b's interval not propagated from J's"),
]


def _copy_package(dest: Path) -> Path:
    target = dest / "pneumarm"
    shutil.copytree(PACKAGE, target, ignore=shutil.ignore_patterns("__pycache__"))
    return target


def _pytest(files: list[str], pythonpath: Path | None, module: Path, timeout: float) -> tuple[str, float]:
    """Runs the test files and ``module``'s doctests; ``passed``, ``failed`` or ``timeout``,
    and the time taken."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    if pythonpath is not None:
        env["PYTHONPATH"] = f"{pythonpath}{os.pathsep}{env.get('PYTHONPATH', '')}"
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-header", "--doctest-modules",
           *[str(ROOT / "tests" / f) for f in files], str(module)]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return "timeout", time.monotonic() - t0
    if code == 5:
        raise SystemExit(f"mutate_front: no tests collected from {files}")
    return ("passed" if code == 0 else "failed"), time.monotonic() - t0


def _mutant(m: Mutant, tmp: Path, timeout: float) -> dict:
    """Runs one mutant in its own copy of the package; its row of the results."""
    root = tmp / m.id
    package = _copy_package(root)
    source = package / m.file
    source.write_text(source.read_text().replace(m.find, m.replace, 1))
    try:
        outcome, seconds = _pytest(TESTS[m.file], root, source, timeout)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return {"id": m.id, "file": m.file, "what": m.what, "outcome": "survived" if outcome == "passed" else "caught",
            "by": outcome, "seconds": round(seconds, 1)}


def summarise(rows: list[dict], total: int) -> dict:
    """The score over the finished ``rows`` (``complete`` once all ``total`` are done)."""
    caught = sum(r["outcome"] == "caught" for r in rows)
    per_file: dict[str, dict] = {}
    for r in rows:   # keyed by module ("identify_valve"), so a dotted path in the docs reaches it
        f = per_file.setdefault(r["file"].removesuffix(".py").replace("/", "_"), {"mutants": 0, "caught": 0})
        f["mutants"] += 1
        f["caught"] += r["outcome"] == "caught"
    return {"command": "python scripts/mutate_front.py", "status": "complete" if len(rows) == total else "partial",
            "mutants": len(rows), "caught": caught, "score": caught / len(rows) if rows else 0.0, "per_file": per_file,
            "survivors": [r for r in rows if r["outcome"] == "survived"], "results": rows}


def run(mutants: list[Mutant], jobs: int, done: list[dict], write) -> dict:
    """Runs ``mutants`` (``jobs`` at a time) after checking that the unmutated tests pass;
    ``write`` receives the summary after every mutant, so an interrupted run keeps its rows."""
    files = sorted({m.file for m in mutants})
    with ThreadPoolExecutor(jobs) as pool:
        baseline = dict(zip(files, pool.map(lambda f: _pytest(TESTS[f], None, PACKAGE / f, 3600), files)))
    broken = [f for f, (outcome, _) in baseline.items() if outcome != "passed"]
    if broken:
        raise SystemExit(f"mutate_front: the tests of {', '.join(broken)} fail without a mutation; fix them first")
    rows = list(done)
    total = len(done) + len(mutants)
    lock = threading.Lock()
    with tempfile.TemporaryDirectory(prefix="mutate_front.") as tmp, ThreadPoolExecutor(jobs) as pool:
        futures = {pool.submit(_mutant, m, Path(tmp), 5 * baseline[m.file][1] + 60): m for m in mutants}
        for future in as_completed(futures):
            row = future.result()
            with lock:
                rows.append(row)
                write(summarise(rows, total))
            print(f"[{len(rows)}/{total}] {row['id']}: {row['outcome']} ({row['by']}, {row['seconds']:.0f} s)", flush=True)
    order = {m.id: i for i, m in enumerate(MUTANTS)}
    rows.sort(key=lambda r: order.get(r["id"], len(order)))
    return summarise(rows, total)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="ID", help="run these mutants only")
    parser.add_argument("--record", action="store_true",
                        help="with --only: record the reruns (after tests written for survivors) in the results file")
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--jobs", type=int, default=1, help="mutants run at once (default: 1)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the rows of a partial results file and run only the mutants it lacks")
    args = parser.parse_args()
    for m in MUTANTS:
        count = (PACKAGE / m.file).read_text().count(m.find)
        if count != 1:
            print(f"mutate_front: {m.id}: its text occurs {count} times in {m.file}, not once", file=sys.stderr)
            return 2
    if len({m.id for m in MUTANTS}) != len(MUTANTS):
        print("mutate_front: mutant ids repeat", file=sys.stderr)
        return 2
    if args.list:
        for m in MUTANTS:
            print(f"{m.id:28} {m.file:20} {m.what}")
        return 0
    chosen = MUTANTS if not args.only else [m for m in MUTANTS if m.id in args.only]
    unknown = set(args.only or ()) - {m.id for m in MUTANTS}
    if unknown:
        print(f"mutate_front: unknown mutant(s) {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    done = []
    if args.resume and OUT.is_file():
        done = [r for r in json.loads(OUT.read_text())["results"] if r["id"] in {m.id for m in MUTANTS}]
        chosen = [m for m in chosen if m.id not in {r["id"] for r in done}]
    full = not args.only

    def write(summary: dict) -> None:
        if full:
            OUT.write_text(json.dumps(summary, indent=2, ensure_ascii=False) + "\n")

    try:
        summary = run(chosen, max(1, args.jobs), done, write)
    except KeyboardInterrupt:
        print("mutate_front: interrupted; the finished mutants are in the results file (--resume goes on)",
              file=sys.stderr)
        return 130
    print(f"{summary['caught']} of {summary['mutants']} caught ({summary['score']:.1%})")
    write(summary)
    if args.only and args.record:
        _record_reruns(summary["results"])
    return 0


def _record_reruns(rows: list[dict]) -> None:
    """Adds reruns of survivors to the full run's results: which the new tests catch, and the
    score once they are counted (the full run's own score stays as it was)."""
    data = json.loads(OUT.read_text())
    data["per_file"] = summarise(data["results"], data["mutants"])["per_file"]
    reruns = data.setdefault("reruns", {})
    reruns.update({r["id"]: r for r in rows})
    still = [s for s in data["survivors"] if reruns.get(s["id"], {}).get("outcome") != "caught"]
    data["still_surviving"] = still
    data["caught_after_reruns"] = data["mutants"] - len(still)
    data["score_after_reruns"] = data["caught_after_reruns"] / data["mutants"]
    OUT.write_text(json.dumps(data, indent=2, ensure_ascii=False) + "\n")


if __name__ == "__main__":
    sys.exit(main())
