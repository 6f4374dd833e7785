"""The install is the locked one: every package of constraints.txt at its pinned version
(unless the run asked for the newest releases, ``scripts/test --latest``)."""

import os
from importlib import metadata
from pathlib import Path

import pytest

LOCK = Path(__file__).parent.parent / "constraints.txt"


@pytest.mark.skipif(os.environ.get("PNEUMARM_LATEST") == "1", reason="testing against the newest releases")
def test_installed_versions_are_the_locked_ones():
    pins = [line.split("==") for line in LOCK.read_text().splitlines() if "==" in line and not line.startswith("#")]
    assert len(pins) > 20
    wrong = [(name, want, metadata.version(name)) for name, want in pins if metadata.version(name) != want]
    assert wrong == []
