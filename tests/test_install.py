"""The install is the locked one: every package of requirements.lock at its pinned version
and hash-checked; a run against the newest releases (``scripts/test --latest``) has each at
least as new."""

import os
import re
from importlib import metadata
from pathlib import Path

LOCK = Path(__file__).parent.parent / "requirements.lock"


def _release(version: str) -> tuple[int, ...]:
    return tuple(int(p) for p in version.split("+")[0].split(".") if p.isdigit())


def _entries() -> list[tuple[str, str, int]]:
    """(name, version, number of hashes) of every package in the lock."""
    entries, text = [], LOCK.read_text()
    for block in re.split(r"\n(?=\S)", text):
        m = re.match(r"([A-Za-z0-9_.\-]+)==([^\s\\;]+)", block)
        if m:
            entries.append((m.group(1), m.group(2), len(re.findall(r"--hash=sha256:[0-9a-f]{64}", block))))
    return entries


def test_every_locked_package_carries_its_hashes():
    """pip's hash-checking mode refuses a lock with one package without a hash: a hand-edited
    line (a version changed without scripts/lock) fails here first, with its name."""
    entries = _entries()
    assert len(entries) > 20
    assert [name for name, _, hashes in entries if hashes == 0] == []


def test_installed_versions_are_the_locked_ones():
    latest = os.environ.get("PNEUMARM_LATEST") == "1"
    wrong = [(name, want, metadata.version(name)) for name, want, _ in _entries()
             if (_release(metadata.version(name)) < _release(want) if latest else metadata.version(name) != want)]
    assert wrong == []
