"""What the artefact tests share: a build script of ``scripts/`` run (as ``bash``, never
imported) into a folder of the test's, its output's tail shown when it fails."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).parent.parent


def build(script: str, out: Path) -> Path:
    """Runs ``bash scripts/<script> <out>`` and returns ``out``; fails the test if the script
    does, with the last 3000 characters of its stdout and stderr."""
    p = subprocess.run(["bash", str(ROOT / "scripts" / script), str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return out
