"""The core's mutation run: every chunk's globs still name files (a glob that matches no file
would test nothing and look perfect), and the committed run's results add up."""

import importlib.util
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).parent.parent


def test_every_chunk_names_files_of_the_core():
    """Each chunk's globs (matched from the workspace root, as cargo-mutants does) name
    existing core files, and the chunks' test filters are modules of the crate."""
    # Loaded from its file, not by putting scripts/ on sys.path: scripts/numbers.py would then
    # shadow the standard library's numbers module in every process spawned later.
    spec = importlib.util.spec_from_file_location("mutants_core", ROOT / "scripts" / "mutants_core.py")
    mutants_core = sys.modules["mutants_core"] = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mutants_core)

    for name, (tests, globs) in mutants_core.CHUNKS.items():
        for g in globs:
            assert list(ROOT.glob(g)), f"{name}: {g} matches no file"
        module = ROOT / mutants_core.SRC / tests.rstrip(":").replace("::", "/")
        assert module.is_dir() or module.with_suffix(".rs").is_file(), f"{name}: no module {tests}"


def test_the_committed_run_adds_up():
    data = json.loads((ROOT / "results" / "mutants.json").read_text())
    chunks = data["per_chunk"].values()
    for k in ("caught", "missed", "timeout", "unviable", "viable"):
        assert data[k] == sum(c[k] for c in chunks), k
    assert data["total_mutants"] == sum(c["mutants"] for c in chunks)
    assert data["viable"] == data["caught"] + data["missed"] + data["timeout"]
    assert data["score"] == data["caught"] / data["viable"]
    survivors = (ROOT / "results" / "mutants_missed.txt").read_text().splitlines()
    assert len(survivors) == data["missed"] + data["timeout"] == len(set(survivors))
    assert set(data["reruns"]) <= set(survivors)
    still = [s["name"] for s in data["still_surviving"]]
    assert set(still) == {n for n in survivors if data["reruns"].get(n) != "caught"}
    assert data["caught_after_reruns"] == data["caught"] + len(survivors) - len(still)
    # Every survivor left is explained, and names a line of the core.
    for s in data["still_surviving"]:
        assert s["why"], s["name"]
        assert re.match(r"crates/pneumarm-core/src/\S+\.rs:\d+:\d+: ", s["name"])


def _script():
    spec = importlib.util.spec_from_file_location("mutants_core", ROOT / "scripts" / "mutants_core.py")
    module = sys.modules["mutants_core"] = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_rerun_names_exactly_the_survivors_left(tmp_path):
    """A rerun passes each survivor of the first run not yet caught as its own anchored
    literal: the escaped name matches itself and not a mutant on another line or with
    another replacement (Python's re stands in for the regex crate: both take a backslash
    before each of these metacharacters as the character itself)."""
    m = _script()
    names = [
        "crates/pneumarm-core/src/safety/supervisor.rs:448:9: replace SupervisorParams::angle_limits -> (f64, f64) with (0.0, -1.0)",
        "crates/pneumarm-core/src/kinematics/closed_form.rs:56:9: replace Pose::position -> [f64; 3] with [1.0; 3]",
        "crates/pneumarm-core/src/sim/fault.rs:279:66: replace * with / in <impl LoopHooks for FaultInjector>::latched",
        "crates/pneumarm-core/src/safety/supervisor.rs:590:27: replace && with || in SupervisorParams::safe_output",
    ]
    for n in names:
        assert re.fullmatch(m.regex_escape(n), n), n
    assert not re.fullmatch(m.regex_escape(names[0]), names[0].replace(":448:", ":4480:"))
    assert not re.fullmatch(m.regex_escape(names[0]), names[0].replace("(0.0, -1.0)", "(0.0, 1.0)"))
    assert not re.fullmatch(m.regex_escape(names[2]), names[2].replace("* with /", "* with +"))

    def outcomes(folder, results):
        folder.mkdir(parents=True)
        folder.joinpath("outcomes.json").write_text(json.dumps({"outcomes": [{"scenario": "Baseline"}] + [
            {"scenario": {"Mutant": {"name": n}}, "summary": s, "log_path": "log/none"} for n, s in results]}))

    outcomes(tmp_path / "first", [(names[0], "MissedMutant"), (names[1], "CaughtMutant"), (names[2], "Timeout"),
                                  (names[3], "Unviable")])
    assert m.survivors_left(tmp_path) == sorted([names[0], names[2]])
    outcomes(tmp_path / "rerun-1", [(names[2], "CaughtMutant"), (names[0], "MissedMutant")])
    assert m.survivors_left(tmp_path) == [names[0]]


def test_every_survivor_left_has_its_line_in_the_docs():
    """Each mutant still surviving in the committed run (an equivalent mutant) is named in
    docs/testing.md, its file and its change on one line, so that the page lists them all."""
    data = json.loads((ROOT / "results" / "mutants.json").read_text())
    lines = (ROOT / "docs" / "testing.md").read_text().splitlines()
    for s in data["still_surviving"]:
        path, _, rest = s["name"].partition(":")
        path = path.removeprefix("crates/pneumarm-core/src/")
        change = rest.split(": ", 1)[1]
        assert any(f"`{path}`" in line and f"`{change}`" in line for line in lines), s["name"]
