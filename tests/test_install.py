"""The install is the locked one: every package of constraints.txt at its pinned version; a
run against the newest releases (``scripts/test --latest``) has each at least as new."""

import os
from importlib import metadata
from pathlib import Path

LOCK = Path(__file__).parent.parent / "constraints.txt"


def _release(version: str) -> tuple[int, ...]:
    return tuple(int(p) for p in version.split("+")[0].split(".") if p.isdigit())


def test_installed_versions_are_the_locked_ones():
    pins = [line.split("==") for line in LOCK.read_text().splitlines() if "==" in line and not line.startswith("#")]
    assert len(pins) > 20
    latest = os.environ.get("PNEUMARM_LATEST") == "1"
    wrong = [(name, want, metadata.version(name)) for name, want in pins
             if (_release(metadata.version(name)) < _release(want) if latest else metadata.version(name) != want)]
    assert wrong == []
