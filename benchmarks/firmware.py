"""The C interface as a firmware library for a Cortex-M7: what a joint costs in memory, on the target.

Run: ``python benchmarks/firmware.py [--markdown] [--smoke]``. Builds ``pneumarm-capi``
without ``std`` as a static library for ``thumbv7em-none-eabihf`` (``rustup target add
thumbv7em-none-eabihf``; ``scripts/setup`` does) with its ``size-symbols`` feature, whose
``PA_SIZEOF_*`` symbols are zeroed arrays as long as each type on the target, and reads their
lengths and the code sections of the library's own objects (``pneumarm_capi``,
``pneumarm_core``, ``libm``) with ``readelf`` (binutils; its ``nm`` trips over the Rust
objects' LLVM bitcode). Writes ``benchmarks/results/firmware.json``; ``--markdown`` rewrites
BENCHMARKS.md's ``firmware`` section. What one cycle costs is the ``capi_overhead`` section's
(measured on this machine, not on a board).
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

from sections import ROOT, arguments, publish

TARGET = "thumbv7em-none-eabihf"
#: The types measured, by symbol suffix.
TYPES = {"JOINT_CONTROLLER": "JointController", "JOINT_CONTROLLER_STATE": "JointControllerState",
         "SUPERVISOR_PARAMS": "SupervisorParams", "SUPERVISOR_STATE": "SupervisorState",
         "VALVE_PARAMS": "ValveParams", "VALVE_STATE": "ValveState", "PA_CONTROLLER": "PaController",
         "PA_SUPERVISOR": "PaSupervisor", "PA_VALVE": "PaValve", "PA_JOINT": "PaJoint"}
#: Objects whose code is the library's own (the rest is compiler_builtins and the like).
OWN = ("pneumarm_capi", "pneumarm_core", "libm")


def build() -> Path:
    """The static library, or exit 2 with what to install."""
    installed = subprocess.run(["rustup", "target", "list", "--installed"], capture_output=True, text=True)
    if TARGET not in installed.stdout.split():
        sys.exit(f"firmware.py: the Rust target {TARGET} is not installed: rustup target add {TARGET}")
    subprocess.run(["cargo", "build", "-q", "-p", "pneumarm-capi", "--release", "--no-default-features",
                    "--features", "size-symbols", "--target", TARGET], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return ROOT / "target" / TARGET / "release" / "libpneumarm_capi.a"


def measure(archive: Path) -> tuple[dict, dict]:
    """(bytes per type, code bytes per own crate) from the archive's objects."""
    sizes, code = {}, {c: 0 for c in OWN}
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["ar", "x", str(archive)], cwd=tmp, check=True)
        for obj in sorted(Path(tmp).glob("*.o")):
            crate = obj.name.split("-")[0].split(".")[0]
            syms = subprocess.run(["readelf", "-sW", str(obj)], capture_output=True, text=True, check=True).stdout
            for m in re.finditer(r"^\s*\d+:\s+[0-9a-f]+\s+(\d+)\s+OBJECT\s+GLOBAL\s+\S+\s+\S+\s+PA_SIZEOF_(\w+)$",
                                 syms, re.M):
                sizes[TYPES[m.group(2)]] = int(m.group(1))
            if crate in code:
                secs = subprocess.run(["readelf", "-SW", str(obj)], capture_output=True, text=True, check=True).stdout
                for m in re.finditer(r"\]\s+\.text\S*\s+PROGBITS\s+[0-9a-f]+\s+[0-9a-f]+\s+([0-9a-f]+)", secs):
                    code[crate] += int(m.group(1), 16)
    missing = set(TYPES.values()) - set(sizes)
    if missing:
        sys.exit(f"firmware.py: no size symbol for {sorted(missing)} in {archive}")
    return sizes, code


def main() -> None:
    args = arguments(__doc__, "firmware")
    sizes, code = measure(build())
    core_joint = (sizes["JointController"] + sizes["JointControllerState"] + sizes["SupervisorParams"]
                  + sizes["SupervisorState"])
    handles_joint = sizes["PaController"] + sizes["PaSupervisor"]
    valves = 2 * (sizes["ValveParams"] + sizes["ValveState"])
    results = {"target": TARGET, "sizes_bytes": sizes, "code_bytes": code, "code_bytes_total": sum(code.values()),
               "per_joint_core_bytes": core_joint, "per_joint_handles_bytes": handles_joint,
               "per_pair_valve_models_bytes": valves}
    lines = ["| what, on thumbv7em-none-eabihf | bytes |", "|---|---|"]
    lines += [f"| `{t}` | {b} |" for t, b in sizes.items()]
    lines += [f"| a joint in the core: controller + its state + supervisor + its state | {core_joint} |",
              f"| a joint through the C API: `PaController` + `PaSupervisor` | {handles_joint} |",
              f"| a pair's two valve models (only to simulate them) | {valves} |",
              f"| code of {', '.join(OWN)} before the firmware's linker drops what it does not call | "
              f"{sum(code.values())} |"]
    publish("firmware", results, "\n".join(lines),
            "`python benchmarks/firmware.py --markdown` (sizes read from the target's objects)", args.markdown,
            args.smoke)


if __name__ == "__main__":
    main()
