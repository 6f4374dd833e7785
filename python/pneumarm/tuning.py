"""Per-joint gain tuning over a spread of plants (optuna), and perturbed plants.

The arm's joints differ by orders of magnitude (the shoulder's inertia is 0.35 kg m², the
hand's 9e-5 kg m² against the same 0.3 N m of friction and a stiffer muscle pair), so one set
of normalised gains cannot serve them all. :func:`tune` searches each joint's gains of one
controller with optuna's TPE sampler: one study per joint, all advancing together, each trial
running every joint's proposal at once (on the decoupled arm the joints do not interact, so each
study sees only its own joint; on MuJoCo the others' proposals are a small disturbance). A trial's score for a joint is its worst maximum
absolute tracking error (deg) along the description's tracking path (Table 2's measure; the
approach from rest only has to stay stable) on every plant of
:func:`spread`: the nominal plant and three off-nominal ones, as the reference material's
design caution asks (slower valves, heavier and lighter loads with more and less friction,
and the coupled MuJoCo arm).
The per-joint bests come from different trials and on the coupled MuJoCo arm may not work
together, so a second stage runs each joint's best few candidates with the others fixed
(coordinate descent) and keeps what lowers the sum of the joints' worst-case scores. The
description's current gains are the first trial, and the result falls back to them if the
tuned set, run together, scores worse: tuning never reports worse gains.

The spread perturbs the *plant* only (:func:`pneumarm.description.perturbed`): the
controllers are always designed from the description's model.

>>> from pneumarm.description import load, perturbed
>>> d = perturbed(load(), {"joints.*.coulomb_friction": 2.0})
>>> d.plant.joint("elbow").coulomb_friction, d.model.joint("elbow").coulomb_friction
(0.6, 0.3)
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pneumarm import kinematics, plants, trajectory
from pneumarm.description import GAINS, Description, perturbed, physical_parameters
from pneumarm.results import write_json, write_text

#: Search ranges (all log-uniform) of each controller's per-joint gains.
SEARCH = {
    "npsmc": {"kp": (10.0, 1e6), "kd": (1.0, 3000.0), "lambda_h": (0.5, 50.0), "coupling_limit": (10.0, 1e6),
              "observer_bandwidth": (20.0, 1500.0)},
    "pid": {"kp": (10.0, 1e6), "kd": (1.0, 3000.0), "ki_over_kp": (0.1, 100.0)},
    "psmc": {"kp": (10.0, 1e6), "kd": (1.0, 3000.0), "ki_over_kp": (0.1, 100.0), "sliding_time_constant": (0.005, 1.0)},
    "adrc": {"closed_loop_bandwidth": (1.0, 300.0), "observer_bandwidth": (20.0, 1500.0)},
}

#: Weight in a score of the robust spread's extra plants: constraints more than targets,
#: allowed four times the error (instability still dominates).
ROBUST_WEIGHT = 0.25

#: Candidates per joint tried together with the others in the second, coupled stage.
COMBINE_CANDIDATES = 6

#: Score of a joint whose run did not finish (deg).
UNSTABLE_SCORE = 1e3


def random_factors(desc: Description, seed: int, spread: float) -> dict[str, float]:
    """A factor uniform in ``[1 - spread, 1 + spread]`` for every physical parameter of the
    plant (:func:`pneumarm.description.physical_parameters`)."""
    rng = np.random.default_rng(seed)
    return {key: float(rng.uniform(1.0 - spread, 1.0 + spread)) for key in physical_parameters(desc)}


def spread(desc: Description, robust: bool = False) -> list[tuple[str, str, Description, float]]:
    """The (label, plant, description, weight) of every plant a tuning is judged on (each a
    perturbation of the description's plant): on the decoupled arm the nominal plant, slow
    valves (lag and delay × 1.5), heavy (payload × 2.5, friction and hysteresis × 1.5) and
    light (payload × 0.25, the last three links × 0.7, friction × 0.5);
    and the nominal MuJoCo arm, where coupling limits how stiff the light wrist joints may be
    tuned. ``robust`` adds, at :data:`ROBUST_WEIGHT`, MuJoCo with slow valves and two MuJoCo
    plants with every physical parameter off by up to ±20 % (seeds 900 and 901, apart from
    the robustness sweep's, which stays an independent check). Plant ``k`` of the list draws
    its sensor noise from seed ``k``."""
    slow = {"valves.*.time_constant": 1.5, "valves.*.transport_delay": 1.5}
    last = {f"joints.{n}.link.mass": 0.7 for n in desc.names[-3:]}
    payload = {"payload.mass": 2.5} if desc.plant.payload.mass > 0 else {}
    heavy = {**payload, "joints.*.coulomb_friction": 1.5}
    if desc.plant.canonical["muscles"]:
        heavy["muscles.*.hysteresis_half_width"] = 1.5
    light = {**({"payload.mass": 0.25} if payload else {}), **last, "joints.*.coulomb_friction": 0.5}
    out = [
        ("nominal", "decoupled", desc, 1.0),
        ("slow valves", "decoupled", perturbed(desc, slow), 1.0),
        ("heavy", "decoupled", perturbed(desc, heavy), 1.0),
        ("light", "decoupled", perturbed(desc, light), 1.0),
        ("nominal on MuJoCo", "mujoco", desc, 1.0),
    ]
    if robust:
        out += [("slow valves on MuJoCo", "mujoco", perturbed(desc, slow), ROBUST_WEIGHT)] + [
            (f"random ±20 % on MuJoCo (seed {k})", "mujoco", perturbed(desc, random_factors(desc, k, 0.2)),
             ROBUST_WEIGHT) for k in (900, 901)]
    return out


def joint_errors(desc: Description, kind: str, reference: np.ndarray, gains: dict | None = None,
                 seed: int = 0, start: int = 0, plant: str = "decoupled") -> np.ndarray:
    """Each joint's maximum absolute error (deg) along ``reference[start:]`` on ``plant``
    (of ``desc.plant``) under ``kind`` designed from ``desc.model`` (``gains``: joint name ->
    gains object). A joint whose error anywhere (the approach included) passes
    ``experiments.tracking.abort_error`` scores :data:`UNSTABLE_SCORE`, as do all if the run
    did not finish; the run itself goes on, so on the decoupled arm the other joints' scores
    stay exact."""
    abort = desc.experiments.tracking.abort_error
    r = plants.simulate(desc, plant, kind, reference, seed=seed, progress=False, gains=gains,
                        abort_error=math.inf)
    if not r["stable"]:
        return np.full(len(desc.names), UNSTABLE_SCORE)
    error = np.abs(r["angle"] - r["reference"])
    return np.where(error.max(axis=0) > abort, UNSTABLE_SCORE, np.degrees(error[start:].max(axis=0)))


def tune(desc: Description, kind: str, trials: int, out: Path | None = None, seed: int = 0,
         progress: bool = True, robust: bool = False) -> dict:
    """Tunes ``kind``'s gains of every joint (see the module doc). Returns, and writes into
    ``out`` as ``tuning.json`` and ``gains.toml`` (a ``--config`` file), the best gains and
    their per-plant scores."""
    import optuna

    if kind not in SEARCH:
        raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(SEARCH)}")
    if trials < 1:
        raise ValueError(f"trials = {trials}: must be >= 1")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    ref = trajectory.from_description(desc, kinematics.tracked(desc))
    plant_set = spread(desc, robust)
    cls = GAINS[kind]
    weights = np.array([w for *_, w in plant_set])[:, None]

    def worst(scores: np.ndarray) -> np.ndarray:
        """Per joint, the largest weighted score over the plants."""
        return (weights * scores).max(axis=0)

    names = desc.names
    studies = {n: optuna.create_study(sampler=optuna.samplers.TPESampler(seed=(seed + i) % 2**32))
               for i, n in enumerate(names)}
    for n in names:
        studies[n].enqueue_trial(asdict(desc.controllers.gains[kind][n]))

    def together(gains: dict[str, dict]) -> np.ndarray:
        """(plant, joint) scores of ``gains`` (joint -> parameters) run together."""
        typed = {n: cls(**g) for n, g in gains.items()}
        return np.array([joint_errors(p, kind, ref.reference, typed, seed=k, start=ref.path_start, plant=name)
                         for k, (_, name, p, _) in enumerate(plant_set)])

    best: dict[str, tuple[float, dict]] = {}
    default_scores = None
    bar = tqdm(range(trials), desc=f"tuning {kind}", unit="trial", disable=not progress)
    for _ in bar:
        asked = {n: studies[n].ask() for n in names}
        proposal = {n: {key: t.suggest_float(key, lo, hi, log=True) for key, (lo, hi) in SEARCH[kind].items()}
                    for n, t in asked.items()}
        per_plant = together(proposal)
        default_scores = per_plant if default_scores is None else default_scores
        for n, score in zip(names, worst(per_plant).tolist()):
            studies[n].tell(asked[n], score)
            if n not in best or score < best[n][0]:
                best[n] = (score, proposal[n])
        bar.set_postfix(worst=f"{max(b[0] for b in best.values()):.3f} deg")
    chosen = {n: best[n][1] for n in names}
    combined = together(chosen)
    # Stage 2, coordinate descent: each joint's best came from its own trial; on the coupled
    # arm they may not work together. Try each joint's top candidates with the others fixed,
    # worst joint first, and keep a change when the sum of worst-case scores falls.
    def total(scores: np.ndarray) -> float:
        return float(worst(scores).sum())

    order = [names[i] for i in np.argsort(-worst(combined))]
    steps = tqdm(total=len(names) * COMBINE_CANDIDATES, desc=f"combining {kind}", unit="run",
                 disable=not progress)
    for n in order:
        done = [t for t in studies[n].trials if t.value is not None]
        for t in sorted(done, key=lambda t: t.value)[:COMBINE_CANDIDATES]:
            steps.update()
            if t.params == chosen[n]:
                continue
            trial = {**chosen, n: t.params}
            scores = together(trial)
            if total(scores) < total(combined):
                chosen, combined = trial, scores
    steps.close()
    if total(combined) > total(default_scores):
        chosen, combined = {n: asdict(desc.controllers.gains[kind][n]) for n in names}, default_scores
    result = {
        "controller": kind, "trials": trials, "spread": [label for label, *_ in plant_set],
        "score": "largest weighted max |error| of the joint along the tracking path over the spread (deg), "
                 "all joints with the chosen gains together",
        "weights": weights[:, 0].tolist(),
        "description_score_deg": {n: float(worst(default_scores)[i]) for i, n in enumerate(names)},
        "joints": {n: {"gains": chosen[n], "score_deg": float(worst(combined)[i]),
                       "per_plant_deg": combined[:, i].tolist(), "best_alone_deg": best[n][0]}
                   for i, n in enumerate(names)},
    }
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "tuning.json", result)
        write_text(out / "gains.toml", gains_toml({kind: chosen}))
    return result


def gains_toml(tuned: dict[str, dict[str, dict]]) -> str:
    """``[controllers.<kind>.gains]`` tables for ``{kind: {joint: gains}}``, ready for ``--config``."""
    lines = []
    for kind, joints in tuned.items():
        lines.append(f"[controllers.{kind}.gains]")
        for joint, g in joints.items():
            lines.append(f"{joint} = {{ " + ", ".join(f"{k} = {float(f'{v:.6g}')!r}" for k, v in g.items()) + " }")
        lines.append("")
    return "\n".join(lines)
