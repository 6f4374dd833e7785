"""The release artefacts: `bash scripts/wheel` builds a wheel and an sdist; the wheel installs
into a clean virtual environment with no Rust toolchain on the path and its command line
works from there."""

import json
import os
import re
import subprocess
import sys
import tarfile
import tomllib
import zipfile
from pathlib import Path

import pytest
from artefacts import build

from pneumarm import description
from pneumarm.experiments import setpoint

ROOT = Path(__file__).parent.parent
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    return build("wheel", tmp_path_factory.mktemp("dist"))


def test_the_wheel_holds_the_compiled_core_and_the_data(dist):
    (wheel,) = dist.glob(f"pneumarm-{VERSION}-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.startswith("pneumarm/_core") and n.endswith(".so") for n in names)
    for data in ("defaults.toml", "reference_arm.toml", "muscles.toml"):
        assert f"pneumarm/data/{data}" in names
    assert not any(n.startswith(("tests/", "crates/")) for n in names)


def test_the_sdist_holds_what_a_source_build_needs(dist):
    (sdist,) = dist.glob(f"pneumarm-{VERSION}.tar.gz")
    names = {n.split("/", 1)[1] for n in tarfile.open(sdist).getnames() if "/" in n}
    for needed in ("pyproject.toml", "Cargo.toml", "Cargo.lock", "crates/pneumarm-core/src/lib.rs",
                   "crates/pneumarm-py/src/lib.rs", "python/pneumarm/cli.py", "python/pneumarm/data/defaults.toml"):
        assert needed in names, needed


def test_the_wheel_installs_without_rust_and_its_cli_runs(dist, tmp_path):
    (wheel,) = dist.glob(f"pneumarm-{VERSION}-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    # No cargo or rustc to be found: a source build would fail, so the wheel must not need one.
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path), "CARGO_HOME": str(tmp_path / "no-cargo"),
           "RUSTUP_HOME": str(tmp_path / "no-rustup"), "PIP_DISABLE_PIP_VERSION_CHECK": "1",
           "PIP_CACHE_DIR": os.environ.get("PIP_CACHE_DIR", str(Path.home() / ".cache" / "pip"))}
    # The wheel's dependencies at the locked versions. Not the lock itself: its hashes would
    # put pip in hash-checking mode, which wants every requirement pinned and hashed, the
    # wheel just built included.
    pins = tmp_path / "pins.txt"
    pins.write_text("".join(m.group(0) + "\n" for m in re.finditer(r"(?m)^[A-Za-z0-9_.\-]+==[^\s\\;]+",
                                                                   (ROOT / "requirements.lock").read_text())))
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--only-binary", ":all:",
           "-c", str(pins), str(wheel)]
    p = subprocess.run(pip, env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-3000:]
    run = lambda *argv: subprocess.run([str(venv / "bin" / "pneumarm"), *argv], env={**env, "MUJOCO_GL": "disable"},
                                       cwd=tmp_path, capture_output=True, text=True)
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import pneumarm; print(pneumarm.__file__, pneumarm.__version__)"],
                           env=env, cwd=tmp_path, capture_output=True, text=True, check=True).stdout.split()
    assert Path(where[0]).is_relative_to(venv) and where[1] == VERSION

    described = run("describe")
    assert described.returncode == 0, described.stderr
    model = json.loads(described.stdout)["model"]
    assert list(model["joints"]) == ["base", "shoulder", "elbow", "forearm", "wrist", "hand"]

    cfg = tmp_path / "short.toml"
    cfg.write_text("[experiments.setpoint]\nduration = 3.0\nswitch_time = 1.5\nload_windows = [[0.5, 1.0]]\n")
    short = run("setpoint", "--quiet", "--config", str(cfg), "--controller", "npsmc", "--out", str(tmp_path / "sp"))
    assert short.returncode == 0, short.stderr
    metrics = json.loads((tmp_path / "sp" / "setpoint_metrics.json").read_text())["controllers"]["npsmc"]
    # The same seeded run in this (editable, separately built) install: the wheel is the same software.
    here = setpoint.run(description.load(str(cfg)), ["npsmc"], tmp_path / "here", progress=False)["controllers"]["npsmc"]
    assert metrics["completed"]
    for key in ("overshoot_percent", "steady_state_error_deg", "peak_velocity_deg_s", "rms_error_deg"):
        assert metrics[key] == pytest.approx(here[key], rel=1e-9), key

    bad = run("setpoint", "--set", "control.period=-1", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "period" in bad.stderr
