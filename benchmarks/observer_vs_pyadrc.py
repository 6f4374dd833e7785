"""Per-step cost of the LESO from Python: pneumarm against pyadrc on the same input.

Run: ``python benchmarks/observer_vs_pyadrc.py`` (after ``bash scripts/setup``). Prints the
median of several repeats for each, and their ratio. pyadrc is timed on its observer update
(``StateSpace._update_eso``) and on its full controller call; pneumarm on ``Leso.update``
(one Python call per step), ``Leso.run`` (batch, per sample) and ``JointController.step``
(LESO + NPSMC).
"""

from __future__ import annotations

import numpy as np
import pyadrc

from timing import per_call

from pneumarm import JointController, Leso

N = 20000
T, B0, WO, WC = 1e-3, 2.0, 60.0, 10.0


def main() -> None:
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=N)) * 1e-3
    u = rng.normal(size=N)
    yl, ul = y.tolist(), u.tolist()

    def pyadrc_eso():
        obs = pyadrc.StateSpace(order=2, delta=T, b0=B0, w_cl=WC, k_eso=WO / WC)
        for a, b in zip(yl, ul):
            obs._update_eso(a, b)

    def pyadrc_call():
        ctl = pyadrc.StateSpace(order=2, delta=T, b0=B0, w_cl=WC, k_eso=WO / WC)
        for a, b in zip(yl, ul):
            ctl(a, b, 0.1)

    def ours_update():
        obs = Leso(WO, B0, T)
        for a, b in zip(yl, ul):
            obs.update(a, b)

    def ours_run():
        Leso(WO, B0, T).run(y, u)

    def ours_npsmc():
        c = JointController.npsmc(400.0, 30.0, 4.0, 60.0, WO, B0, T, -1e3, 1e3)
        for a in yl:
            c.step(0.1, a)

    rows = [
        ("pyadrc StateSpace._update_eso", per_call(pyadrc_eso)),
        ("pyadrc StateSpace.__call__ (ESO + control)", per_call(pyadrc_call)),
        ("pneumarm Leso.update", per_call(ours_update)),
        ("pneumarm Leso.run (batch, per sample)", per_call(ours_run)),
        ("pneumarm JointController.step (LESO + NPSMC)", per_call(ours_npsmc)),
    ]
    base = rows[0][1]
    print(f"{'what':<48} {'median ns/step':>15} {'pyadrc ESO / this':>18}")
    for name, t in rows:
        print(f"{name:<48} {t * 1e9:>15.0f} {base / t:>18.1f}")


if __name__ == "__main__":
    main()
