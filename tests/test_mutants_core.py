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
