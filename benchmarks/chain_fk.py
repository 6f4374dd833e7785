"""Forward kinematics of a general chain against the paper's closed-form 6R, per joint.

Run: ``python benchmarks/chain_fk.py [--markdown]``. Runs the criterion benchmarks
``arm_forward_6``, ``chain_forward_6`` (the same reference chain as a general ``Chain``) and
``chain_forward_7`` (roboticstoolbox's Panda rows) in one ``cargo bench`` call, reads their
median estimates from ``target/criterion``, writes ``benchmarks/results/chain_fk.json`` and
prints a Markdown table; ``--markdown`` rewrites BENCHMARKS.md's ``chain_fk`` section.
Target: a general chain within 1.5× of the six-joint ``Arm::forward`` per joint.
"""

from __future__ import annotations

import argparse
import json
import subprocess

from sections import ROOT, publish

BENCHES = {"arm_forward_6": 6, "chain_forward_6": 6, "chain_forward_7": 7}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", action="store_true", help="rewrite the chain_fk section of BENCHMARKS.md")
    args = parser.parse_args()
    subprocess.run(["cargo", "bench", "-q", "-p", "pneumarm-core", "--bench", "chain", "--", "forward"],
                   cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    rows = []
    for name, joints in BENCHES.items():
        est = json.loads((ROOT / "target" / "criterion" / name / "new" / "estimates.json").read_text())
        ns = est["median"]["point_estimate"]
        rows.append({"bench": name, "joints": joints, "median_ns": ns, "ns_per_joint": ns / joints})
    base = rows[0]["ns_per_joint"]
    for r in rows:
        r["per_joint_vs_arm"] = r["ns_per_joint"] / base
    lines = ["| criterion bench | joints | median ns | ns per joint | per joint / Arm::forward |", "|---|---|---|---|---|"]
    lines += [f"| `{r['bench']}` | {r['joints']} | {r['median_ns']:.1f} | {r['ns_per_joint']:.1f} | {r['per_joint_vs_arm']:.2f} |"
              for r in rows]
    publish("chain_fk", {"rows": rows}, "\n".join(lines),
            "`python benchmarks/chain_fk.py --markdown` (criterion medians, one `cargo bench` run)", args.markdown)


if __name__ == "__main__":
    main()
