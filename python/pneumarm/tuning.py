"""Per-joint gain tuning that generalises: optuna studies on a training set of paths and
plants, the choice made on a disjoint validation set, studies shared by many workers.

The arm's joints differ by orders of magnitude (the shoulder's inertia is 0.35 kg m², the
hand's 9e-5 kg m² against the same 0.3 N m of friction and a stiffer muscle pair), so one set
of normalised gains cannot serve them all. :func:`tune` searches each joint's gains of one
controller with optuna's TPE sampler: one study per joint, all advancing together, each trial
running every joint's proposal at once (on the decoupled arm the joints do not interact, so each
study sees only its own joint; on MuJoCo the others' proposals are a small disturbance).

**Score** (:func:`joint_scores`), per joint and case: the maximum absolute tracking error (deg)
along the path (Table 2's measure), plus :data:`APPROACH_WEIGHT` times the largest error of the
approach from rest (the joint-space move every run begins with, which Table 2 leaves out), plus
:data:`SATURATION_WEIGHT` deg per unit of the fraction of time the command sits at a limit,
plus :data:`CHATTER_WEIGHT` deg per unit of the command's total variation per second over its
range (valve chattering wears valves and excites the arm); a joint that passes
``experiments.tracking.abort_error`` or ends the run (its supervisor's fault, or the largest
error of a run that went non-finite) scores :data:`UNSTABLE_SCORE` times ``2 - f``, ``f`` the
fraction of the run before it failed, the other joints of a run that did not finish
:data:`BYSTANDER_FRACTION` of that (:func:`unstable_scores`). A gain set's score for a joint
over a set of cases (:func:`worst`) is the largest weighted score of the cases it finished plus
the sum of its unstable scores, at full weight: fewer failures and later ones score lower, so a
study whose every trial fails somewhere still learns which way is better.

**Training** (:func:`training_set`): the description's path on the nominal decoupled plant,
slow valves (lag and delay × 1.5), heavy (payload × 2.5, friction and hysteresis × 1.5) and
light (payload × 0.25, the last three links × 0.7, friction × 0.5), and the nominal MuJoCo arm,
where coupling limits how stiff the light wrist joints may be tuned; ``robust`` adds, at
:data:`ROBUST_WEIGHT`, MuJoCo with slow valves and two ±20 % random plants (seeds 900, 901).

**Validation** (:func:`validation_set`), disjoint from training in paths, plants and seeds:
the lemniscate and the circle at twice the speed, each on MuJoCo with every physical parameter
off by up to ±20 % (seeds 2000 and 2001) and on the decoupled arm with friction × 1.3 and the
valves × 1.2. A path the arm cannot follow is left out and the result says so.

**The battery spread** (``battery``, :func:`battery_training_set`, :func:`battery_validation_set`;
how the shipped gains are made: ``scripts/ship_gains.py``): training covers every plant axis of
the scorecard (``pneumarm evaluate``) at both ends of its range: valve lag and delay × 0.5 and
× 2, payload × 0 and × 3, muscle force × 0.8 and × 1.2, friction × 2, each on the decoupled arm
and, at the ends that hurt on the coupled arm (:data:`BATTERY_MUJOCO`: the faster valve, the
longer delay, the heaviest payload), on MuJoCo, besides a ±20 % random MuJoCo plant (seed
900) and a 60° joint step through the set-point filter on MuJoCo (stable throughout, scored
on the last 2 s of its return hold as the scorecard scores it, weighted :data:`STEP_WEIGHT`), the
rest weighted 1: a gain set is as good as its worst plant. Validation shares no path,
seed or plant with it, all on MuJoCo: the lemniscate with lag × 0.7, payload × 2, friction × 1.5
and a ±20 % random plant (seed 2000); the circle at twice the speed with delay × 1.6, force × 0.9,
lag × 1.5 with delay × 0.7 and a random plant (seed 2001): the axes inside their ranges, at
values the training never ran. The battery's own random plants (seeds
1000-1003) and paths (but the default circle) stay unseen; its default-path plants at the
axes' ends are in the training spread, so those scorecard numbers are in-sample.

**Choice** (:func:`select`): the per-joint bests come from different trials and on the coupled
arm may not work together, so each joint's best few candidates are tried with the others fixed
(coordinate descent on the training score); every gain set this passes through, the first
combination and the description's own gains are then scored on the validation set, and the
lowest validation total wins (a tie, as between two sets unstable on the same validation cases,
goes to the lower training total). Its validation score is out of sample for the choice among the
candidates' training, though the candidates were themselves chosen on training: it is the
number to quote, the training score is in-sample.

**Studies** live in a storage (:func:`open_storage`): an optuna journal file in the output
folder by default, or any optuna RDB URL (``sqlite:///...``, ``postgresql://...``), so that
``pneumarm tune-worker --storage URL`` on other machines adds trials to the same studies. Every
worker stops when a joint's study has the budget of finished trials (so with ``w`` workers a
study may end with up to ``w - 1`` trials more); TPE's constant liar keeps concurrent workers
from proposing the same point, at the price of run-to-run reproducibility once more than one
worker runs (the trial order then depends on timing). A killed worker loses only the trial it
was running (left ``RUNNING`` in the storage, never counted).

Everything perturbs the *plant* only (:func:`pneumarm.description.perturbed`): the
controllers are always designed from the description's model.

>>> from pneumarm.description import load, perturbed
>>> d = perturbed(load(), {"joints.*.coulomb_friction": 2.0})
>>> d.plant.joint("elbow").coulomb_friction, d.model.joint("elbow").coulomb_friction
(0.6, 0.3)
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pneumarm import kinematics, models, plants, trajectory
from pneumarm.description import GAINS, Description, apply_overrides, perturbed, physical_parameters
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

#: Fraction of :data:`UNSTABLE_SCORE` a joint scores when another joint ended the run: on the
#: coupled arm one joint's failure stops all, and a study of each joint has to learn which of
#: its own gains failed (with the whole score for every joint, every study saw 1000 whenever
#: any joint of the trial failed, and none learned anything).
BYSTANDER_FRACTION = 0.1

#: Weight of the approach's largest error (deg per deg). Unscored, the shipped NPSMC's motor
#: base rang at about 70 Hz through the approach on MuJoCo (5° at the base, 10° at the elbow,
#: every other controller within 3.5°) while its path errors were the best; the same ringing
#: grows unstable with faster valves, a longer delay or a random plant, which is most of
#: NPSMC's unstable scorecard cases (docs/tuning.md). A tenth: a ringing approach costs about
#: what a path error does, while the sag every controller shows at the start (the arm starts at
#: the bias pressures, with nothing yet against gravity) stays small beside the path's error.
APPROACH_WEIGHT = 0.1

#: deg added per unit of the fraction of time a joint's command is saturated: 10 % of the
#: path at a limit costs 0.1 deg, about the size of a good joint's error.
SATURATION_WEIGHT = 1.0

#: deg·s added per unit of command total variation per second over the command range: the
#: shipped NPSMC's elbow (about 18 ranges/s on MuJoCo) pays 0.018 deg, the motor base's
#: quantisation-driven 100 ranges/s 0.1 deg.
CHATTER_WEIGHT = 1e-3


@dataclass(frozen=True)
class Case:
    """One simulation of a tuning: ``plant`` (decoupled | mujoco) of ``desc`` along
    ``reference``, sensor noise from ``seed``, its score scaled by ``weight``."""

    label: str
    plant: str
    desc: Description
    reference: trajectory.JointReference
    weight: float
    seed: int


def random_factors(desc: Description, seed: int, spread: float) -> dict[str, float]:
    """A factor uniform in ``[1 - spread, 1 + spread]`` for every physical parameter of the
    plant (:func:`pneumarm.description.physical_parameters`)."""
    rng = np.random.default_rng(seed)
    return {key: float(rng.uniform(1.0 - spread, 1.0 + spread)) for key in physical_parameters(desc)}


def _reference(desc: Description) -> trajectory.JointReference:
    return trajectory.from_description(desc, kinematics.tracked(desc))


def training_set(desc: Description, robust: bool = False, battery: bool = False) -> list[Case]:
    """The cases a tuning searches on (see the module doc; ``battery``: the battery spread,
    :func:`battery_training_set`); case ``k`` draws its sensor noise from seed ``k``."""
    if battery:
        return battery_training_set(desc)
    slow = {"valves.*.time_constant": 1.5, "valves.*.transport_delay": 1.5}
    last = {f"joints.{n}.link.mass": 0.7 for n in desc.names[-3:]}
    payload = {"payload.mass": 2.5} if desc.plant.payload.mass > 0 else {}
    heavy = {**payload, "joints.*.coulomb_friction": 1.5}
    if desc.plant.canonical["muscles"]:
        heavy["muscles.*.hysteresis_half_width"] = 1.5
    light = {**({"payload.mass": 0.25} if payload else {}), **last, "joints.*.coulomb_friction": 0.5}
    plants_ = [
        ("nominal", "decoupled", desc, 1.0),
        ("slow valves", "decoupled", perturbed(desc, slow), 1.0),
        ("heavy", "decoupled", perturbed(desc, heavy), 1.0),
        ("light", "decoupled", perturbed(desc, light), 1.0),
        ("nominal on MuJoCo", "mujoco", desc, 1.0),
    ]
    if robust:
        plants_ += [("slow valves on MuJoCo", "mujoco", perturbed(desc, slow), ROBUST_WEIGHT)] + [
            (f"random ±20 % on MuJoCo (seed {k})", "mujoco", perturbed(desc, random_factors(desc, k, 0.2)),
             ROBUST_WEIGHT) for k in (900, 901)]
    ref = _reference(desc)
    return [Case(label, plant, d, ref, w, k) for k, (label, plant, d, w) in enumerate(plants_)]


def validation_set(desc: Description, battery: bool = False) -> tuple[list[Case], list[str]]:
    """The held-out cases (see the module doc; ``battery``: :func:`battery_validation_set`) and a
    note for each path left out."""
    if battery:
        return battery_validation_set(desc)
    cases = []
    paths, skipped = _validation_paths(desc)
    for name, d, ref in paths:
        off = {"joints.*.coulomb_friction": 1.3, "valves.*.time_constant": 1.2, "valves.*.transport_delay": 1.2}
        for k in (2000, 2001):
            cases.append(Case(f"{name}, random ±20 % on MuJoCo (seed {k})", "mujoco",
                              perturbed(d, random_factors(d, k, 0.2)), ref, 1.0, k))
        cases.append(Case(f"{name}, friction ×1.3, valves ×1.2, decoupled", "decoupled", perturbed(d, off), ref,
                          1.0, 3000 + len(cases)))
    return cases, skipped


def _validation_paths(desc: Description) -> tuple[list[tuple[str, Description, object]], list[str]]:
    """The held-out paths, the lemniscate and the circle at twice its speed, as (name, the
    description on it, its reference), and a note for each this arm cannot follow; refused
    when it can follow neither."""
    t = desc.experiments.tracking
    paths = [("lemniscate", ["experiments.tracking.path=lemniscate"]),
             ("circle at 2x speed", ["experiments.tracking.path=circle", f"experiments.tracking.lap_time={t.lap_time / 2!r}"])]
    kept, skipped = [], []
    for name, overrides in paths:
        try:
            d = apply_overrides(desc, overrides)
            kept.append((name, d, _reference(d)))
        except ValueError as exc:
            skipped.append(f"{name}: {' '.join(str(exc).split())}")
    if not kept:
        raise ValueError("tuning: no validation path can be followed by this arm: " + "; ".join(skipped))
    return kept, skipped


#: The battery spread's plant axes (see the module doc): factors on the plant's canonical keys;
#: ``payload.mass`` scales the description's payload.
BATTERY_AXES: dict[str, dict[str, float]] = {
    "lag ×0.5": {"valves.*.time_constant": 0.5}, "lag ×2": {"valves.*.time_constant": 2.0},
    "delay ×0.5": {"valves.*.transport_delay": 0.5}, "delay ×2": {"valves.*.transport_delay": 2.0},
    "payload ×0": {"payload.mass": 0.0}, "payload ×3": {"payload.mass": 3.0},
    "force ×0.8": {"muscles.*.force_scale": 0.8}, "force ×1.2": {"muscles.*.force_scale": 1.2},
    "friction ×2": {"joints.*.coulomb_friction": 2.0, "joints.*.viscous_friction": 2.0},
}
#: The axes' ends also run on MuJoCo, where the coupled arm decides (the faster valve and the
#: longer delay destabilised the wrist of the earlier gains, the heavy payload the shoulder).
BATTERY_MUJOCO = ("lag ×0.5", "delay ×2", "payload ×3")
#: Seeds of the battery spread's random ±20 % MuJoCo plants (training) and validation plants.
BATTERY_RANDOM_SEEDS = (900,)
BATTERY_VALIDATION_SEEDS = (2000, 2001)
#: The joint step (deg) of the battery spread's set-point case, and its weight: a stability
#: constraint more than a target (its held error after the return, several degrees with the
#: earlier gains, would otherwise decide every joint's gains over the path's tenths).
BATTERY_STEP = 60.0
STEP_WEIGHT = 0.02
#: Validation axes per path: inside the training ranges, at values the training never ran.
BATTERY_VALIDATION_AXES: dict[str, dict[str, dict[str, float]]] = {
    "lemniscate": {"lag ×0.7": {"valves.*.time_constant": 0.7}, "payload ×2": {"payload.mass": 2.0},
                   "friction ×1.5": {"joints.*.coulomb_friction": 1.5, "joints.*.viscous_friction": 1.5}},
    "circle at 2x speed": {"delay ×1.6": {"valves.*.transport_delay": 1.6}, "force ×0.9": {"muscles.*.force_scale": 0.9},
                           "lag ×1.5, delay ×0.7": {"valves.*.time_constant": 1.5, "valves.*.transport_delay": 0.7}},
}


def scaled_plant(desc: Description, factors: dict[str, float]) -> Description:
    """``desc`` with its plant scaled by ``factors`` (canonical keys; ``payload.mass`` scales
    the description's payload, which :func:`perturbed` leaves out of the physical parameters)."""
    factors = dict(factors)
    if "payload.mass" in factors:
        desc = apply_overrides(desc, [f"plant.payload.mass={desc.plant.payload.mass * factors.pop('payload.mass')!r}"])
    return perturbed(desc, factors) if factors else desc


def step_case_reference(desc: Description, degrees: float) -> trajectory.JointReference:
    """The scorecard's joint step of ``degrees`` (``experiments.evaluate``: up from rest, hold,
    back), through the description's set-point filter, as a tuning reference scored on the last
    :data:`pneumarm.experiments.evaluate.STEP_SCORED` s (the held error; stability throughout)."""
    from pneumarm.experiments import evaluate

    name = f"step_{degrees:g}"
    if name not in evaluate.STEPS:
        raise ValueError(f"tuning: no battery step of {degrees} deg")
    case = evaluate.reference(desc, name)
    held = int(np.nonzero(case.scored)[0][-1]) + 1 - int(round(evaluate.STEP_SCORED / desc.control.period))
    return trajectory.JointReference(path=None, reference=case.reference, orientation=np.eye(3), path_start=held)


def battery_training_set(desc: Description) -> list[Case]:
    """The battery spread's training cases (see the module doc); case ``k`` draws its noise from
    seed ``k``, so that none is a validation or scorecard seed."""
    ref = _reference(desc)
    plants_ = [("nominal", "decoupled", desc, ref), ("nominal on MuJoCo", "mujoco", desc, ref)]
    for label, factors in BATTERY_AXES.items():
        d = scaled_plant(desc, factors)
        plants_.append((label, "decoupled", d, ref))
        if label in BATTERY_MUJOCO:
            plants_.append((f"{label} on MuJoCo", "mujoco", d, ref))
    plants_ += [(f"random ±20 % on MuJoCo (seed {k})", "mujoco", perturbed(desc, random_factors(desc, k, 0.2)), ref)
                for k in BATTERY_RANDOM_SEEDS]
    cases = [Case(label, plant, d, r, 1.0, k) for k, (label, plant, d, r) in enumerate(plants_)]
    return cases + [Case(f"{BATTERY_STEP:g}° joint step on MuJoCo", "mujoco", desc,
                         step_case_reference(desc, BATTERY_STEP), STEP_WEIGHT, len(cases))]


def battery_validation_set(desc: Description) -> tuple[list[Case], list[str]]:
    """The battery spread's held-out cases (see the module doc) and a note for each path left out."""
    cases = []
    paths, skipped = _validation_paths(desc)
    for name, d, ref in paths:
        k = BATTERY_VALIDATION_SEEDS[len(cases) and 1]
        plants_ = [(label, scaled_plant(d, f)) for label, f in BATTERY_VALIDATION_AXES[name].items()]
        plants_.append((f"random ±20 % (seed {k})", perturbed(d, random_factors(d, k, 0.2))))
        for label, pd in plants_:
            cases.append(Case(f"{name}, {label} on MuJoCo", "mujoco", pd, ref, 1.0, 3000 + len(cases)))
    return cases, skipped


def failure_score(completed: float) -> float:
    """:data:`UNSTABLE_SCORE` of a joint that failed after the fraction ``completed`` of its run:
    from 1x (at the end) to 2x (at the start), so a study learns that failing later is better."""
    return UNSTABLE_SCORE * (2.0 - min(max(completed, 0.0), 1.0))


def unstable_scores(run: dict, names: list[str] | None, n: int) -> np.ndarray:
    """The scores of a run that did not finish: :func:`failure_score` of the fraction completed
    for the joint that ended it (its supervisor's first fault, else the largest error before the
    end), the :data:`BYSTANDER_FRACTION` of it for the others."""
    completed = run.get("completed")
    failed = failure_score(completed / len(run["reference"])) if completed is not None else 2 * UNSTABLE_SCORE
    out = np.full(n, failed * BYSTANDER_FRACTION)
    fault = (run.get("safety") or {}).get("first_fault")
    if fault and names and fault.get("joint") in names:
        out[names.index(fault["joint"])] = failed
        return out
    error = np.abs(np.asarray(run["angle"])[:completed] - np.asarray(run["reference"])[:completed])
    error = np.where(np.isfinite(error), error, np.inf)
    if len(error):
        out[int(np.argmax(error.max(axis=0)))] = failed
    else:
        out[:] = failed
    return out


def joint_scores(run: dict, reference: trajectory.JointReference, limits: np.ndarray, period: float,
                 abort_error: float, names: list[str] | None = None) -> np.ndarray:
    """Each joint's score (deg, see the module doc) of a simulation ``run`` (``plants.simulate``)
    along ``reference``, with command ``limits`` (n, 2) and control ``period`` (s); ``names``
    (the joints) lets a supervisor's fault name the joint that ended an unfinished run
    (:func:`unstable_scores`)."""
    if not run["stable"]:
        return unstable_scores(run, names, len(limits))
    error = np.abs(run["angle"] - run["reference"])
    command = run["command"]
    span = limits[:, 1] - limits[:, 0]
    at_limit = (command <= limits[:, 0] + 1e-9 * span) | (command >= limits[:, 1] - 1e-9 * span)
    variation = np.abs(np.diff(command, axis=0)).sum(axis=0) / (len(command) * period) / span
    approach = error[:reference.path_start].max(axis=0) if reference.path_start > 0 else np.zeros(len(limits))
    score = (np.degrees(error[reference.path_start:].max(axis=0)) + APPROACH_WEIGHT * np.degrees(approach)
             + SATURATION_WEIGHT * at_limit.mean(axis=0) + CHATTER_WEIGHT * variation)
    beyond = error > abort_error
    first = np.where(beyond.any(axis=0), beyond.argmax(axis=0), len(error))
    return np.where(beyond.any(axis=0), [failure_score(f / len(error)) for f in first], score)


def case_scores(case: Case, kind: str, gains: dict | None = None) -> np.ndarray:
    """Each joint's score on ``case`` under ``kind`` designed from the case's model with
    ``gains`` (joint name -> gains object; default the description's)."""
    d = case.desc
    r = plants.simulate(d, case.plant, kind, case.reference.reference, seed=case.seed, progress=False,
                        gains=gains, abort_error=math.inf)
    limits = np.array([models.command_limits(d, n) for n in d.names])
    return joint_scores(r, case.reference, limits, d.control.period, d.experiments.tracking.abort_error, list(d.names))


def scores(cases: list[Case], kind: str, gains: dict[str, dict] | None = None) -> np.ndarray:
    """(case, joint) scores of ``gains`` (joint -> parameters; default the description's)."""
    typed = None if gains is None else {n: GAINS[kind](**g) for n, g in gains.items()}
    return np.array([case_scores(c, kind, typed) for c in cases])


def worst(cases: list[Case], table: np.ndarray) -> np.ndarray:
    """Per joint, the largest weighted score of the ``cases`` it finished plus the sum of its
    unstable scores (at least the bystanders' :data:`BYSTANDER_FRACTION` of
    :data:`UNSTABLE_SCORE`, which no finished case reaches: its error is within the abort
    error), those at full weight."""
    unstable = table >= UNSTABLE_SCORE * BYSTANDER_FRACTION
    weighted = np.array([c.weight for c in cases])[:, None] * table
    return np.where(unstable, 0.0, weighted).max(axis=0) + np.where(unstable, table, 0.0).sum(axis=0)


# -- studies ---------------------------------------------------------------------------------

def open_storage(url: str | None, out: Path | None):
    """The optuna storage of ``url``: an RDB URL (``sqlite:///``, ``postgresql://``, ...), a
    journal file path, or (None) the journal file ``study.log`` in ``out``."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    if url is None:
        if out is None:
            raise ValueError("tuning: --storage is required without --out")
        out.mkdir(parents=True, exist_ok=True)
        url = str(out / "study.log")
    try:
        if "://" in url:
            return optuna.storages.RDBStorage(url)
        path = Path(url)
        if path.is_dir():
            raise ValueError("it is a folder, not a journal file")
        if not path.parent.is_dir():
            raise ValueError(f"its folder {str(path.parent)!r} does not exist")
        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    except ImportError as exc:
        raise ValueError(f"--storage = {url!r}: its database driver is not installed ({exc})") from None
    except Exception as exc:  # sqlalchemy's and the drivers' errors: any of them means "cannot open"
        why = " ".join(str(exc).split()).split(" (Background on this error")[0]
        raise ValueError(f"--storage = {url!r} cannot be opened: {why[:300]}") from None


def fingerprint(desc: Description, kind: str, robust: bool, battery: bool = False) -> str:
    """What a study's trials depend on: both arms, control, the tracking experiment, the
    controller, the training set."""
    data = {"model": desc.model.canonical, "plant": desc.plant.canonical, "control": asdict(desc.control),
            "tracking": asdict(desc.experiments.tracking), "controller": kind, "robust": robust,
            "design": {k: v for k, v in asdict(desc.controllers).items() if k not in ("gains", "where")}}
    if battery:
        data["battery"] = True
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def study_name(kind: str, joint: str) -> str:
    """The optuna study of controller ``kind`` on ``joint``, as named in a shared storage."""
    return f"pneumarm-{kind}-{joint}"


def search_ranges(desc: Description, kind: str, joint: str, around: float | None) -> dict[str, tuple[float, float]]:
    """The search range of each of ``kind``'s gains on ``joint``: :data:`SEARCH`, or with
    ``around`` the description's gain ÷/× ``around`` within it (a refinement: a budget of a few
    hundred trials cannot search five decades of five gains)."""
    if around is None:
        return dict(SEARCH[kind])
    if not around > 1.0:
        raise ValueError(f"around = {around}: must be > 1")
    own = asdict(desc.controllers.gains[kind][joint])
    out = {}
    for key, (lo, hi) in SEARCH[kind].items():
        g = min(max(own[key], lo), hi)
        out[key] = (max(lo, g / around), min(hi, g * around))
    return out


def create_studies(desc: Description, kind: str, storage, trials: int, robust: bool, battery: bool = False,
                   around: float | None = None) -> None:
    """One study per joint in ``storage`` with the budget, the training spread, the search
    ranges (:func:`search_ranges`) and the fingerprint as attributes, the description's gains
    enqueued as their first trial; an existing study of the same description is resumed (its
    budget raised to ``trials``), one of another refused."""
    import optuna

    _check(kind, trials)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    training_set(desc, robust, battery)  # a path the arm cannot follow fails here, before any study exists
    mark = fingerprint(desc, kind, robust, battery)
    for n in desc.names:
        s = optuna.create_study(storage=storage, study_name=study_name(kind, n), load_if_exists=True)
        old = s.user_attrs.get("fingerprint")
        if old is None:
            ranges = search_ranges(desc, kind, n, around)
            s.set_user_attr("fingerprint", mark)
            s.set_user_attr("robust", robust)
            s.set_user_attr("battery", battery)
            s.set_user_attr("search", {k: list(v) for k, v in ranges.items()})
            s.enqueue_trial({k: min(max(v, ranges[k][0]), ranges[k][1])
                             for k, v in asdict(desc.controllers.gains[kind][n]).items()})
        elif old != mark:
            raise ValueError(f"tuning: the storage's study {study_name(kind, n)!r} was made for another description "
                             f"or controller setting (fingerprint {old}, this one {mark}); use another --storage")
        s.set_user_attr("budget", trials)


def _check(kind: str, trials: int) -> None:
    if kind not in SEARCH:
        raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(SEARCH)}")
    if trials < 1:
        raise ValueError(f"trials = {trials}: must be >= 1")


def _finished(study) -> list:
    import optuna
    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def load_studies(desc: Description, kind: str, storage, seed: int = 0) -> tuple[dict, bool]:
    """Each joint's study of ``kind`` in ``storage`` (made by :func:`create_studies` for this
    description) with a TPE sampler (constant liar) seeded ``seed + joint index``; and whether
    the training set is the robust one."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    studies = {}
    for i, n in enumerate(desc.names):
        sampler = optuna.samplers.TPESampler(seed=(seed + i) % 2**32, constant_liar=True)
        try:
            studies[n] = optuna.load_study(study_name=study_name(kind, n), storage=storage, sampler=sampler)
        except KeyError:
            raise ValueError(f"tuning: the storage has no study {study_name(kind, n)!r}; start one with "
                             f"`pneumarm tune --controller {kind} --storage ...`") from None
    robust = bool(studies[desc.names[0]].user_attrs.get("robust", False))
    mark = fingerprint(desc, kind, robust, _battery(studies))
    for n, s in studies.items():
        if s.user_attrs.get("fingerprint") != mark:
            raise ValueError(f"tuning: study {study_name(kind, n)!r} was made for another description (fingerprint "
                             f"{s.user_attrs.get('fingerprint')}, this one {mark}); pass the same --config and --set")
    return studies, robust


def _battery(studies: dict) -> bool:
    """Whether ``studies`` train on the battery spread."""
    return bool(next(iter(studies.values())).user_attrs.get("battery", False))


def _ranges(study, kind: str) -> dict[str, tuple[float, float]]:
    """The search ranges a study was made with (:data:`SEARCH` for a study made before they were kept)."""
    return {k: tuple(v) for k, v in study.user_attrs.get("search", SEARCH[kind]).items()}


def work(desc: Description, kind: str, storage, seed: int = 0, progress: bool = True) -> int:
    """Runs trials of ``kind``'s studies in ``storage`` on the training set until every
    joint's study has its budget of finished trials; returns how many this worker finished.
    Interrupted (Ctrl-C, SIGTERM), the running trial is marked failed and the rest kept."""
    import optuna

    studies, robust = load_studies(desc, kind, storage, seed)
    cases = training_set(desc, robust, _battery(studies))
    ranges = {n: _ranges(s, kind) for n, s in studies.items()}
    first = studies[desc.names[0]]
    budget = int(first.user_attrs["budget"])
    done = 0
    bar = tqdm(total=budget, initial=min(budget, len(_finished(first))), desc=f"tuning {kind}", unit="trial",
               disable=not progress)
    while min(len(_finished(s)) for s in studies.values()) < budget:
        asked = {n: s.ask() for n, s in studies.items()}
        try:
            proposal = {n: {key: t.suggest_float(key, lo, hi, log=True) for key, (lo, hi) in ranges[n].items()}
                        for n, t in asked.items()}
            per_joint = worst(cases, scores(cases, kind, proposal))
        except BaseException:
            for n, t in asked.items():
                studies[n].tell(t, state=optuna.trial.TrialState.FAIL)
            raise
        for n, value in zip(desc.names, per_joint.tolist()):
            studies[n].tell(asked[n], value)
        done += 1
        bar.n = min(budget, len(_finished(first)))
        bar.set_postfix(worst=f"{min(t.value for t in _finished(first)):.3f} deg")
        bar.refresh()
    bar.close()
    return done


def choice_key(training: list[Case], validation: list[Case], row: dict) -> tuple[float, float]:
    """What :func:`select` minimises over the candidates: the validation total, ties (two sets
    unstable on the same validation cases score the same) broken by the training total."""
    return (float(worst(validation, row["validation"]).sum()), float(worst(training, row["training"]).sum()))


def select(desc: Description, kind: str, storage, progress: bool = True, combine: int = COMBINE_CANDIDATES) -> dict:
    """The gains chosen from the finished trials of ``kind``'s studies (see the module doc;
    ``combine`` candidates per joint in the coupled stage), with every candidate's training and
    validation scores."""
    import optuna

    studies, robust = load_studies(desc, kind, storage)
    battery = _battery(studies)
    training = training_set(desc, robust, battery)
    validation, skipped = validation_set(desc, battery)
    names = desc.names
    finished = {n: sorted(_finished(s), key=lambda t: t.value) for n, s in studies.items()}
    if any(not f for f in finished.values()):
        raise ValueError(f"tuning: a study of {kind} has no finished trial yet")
    own = {n: asdict(desc.controllers.gains[kind][n]) for n in names}
    chosen = {n: finished[n][0].params for n in names}
    combined = scores(training, kind, chosen)

    def total(table: np.ndarray) -> float:
        return float(worst(training, table).sum())

    candidates = [("best of each joint's study, together", chosen, combined)]
    order = [names[i] for i in np.argsort(-worst(training, combined))]
    steps = tqdm(total=sum(min(combine, len(f)) for f in finished.values()), desc=f"combining {kind}",
                 unit="run", disable=not progress)
    for n in order:
        for t in finished[n][:combine]:
            steps.update()
            if t.params == chosen[n]:
                continue
            trial = {**chosen, n: t.params}
            table = scores(training, kind, trial)
            if total(table) < total(combined):
                chosen, combined = trial, table
                candidates.append((f"coordinate descent step {len(candidates)}", chosen, combined))
    steps.close()
    candidates.append(("the description's gains", own, scores(training, kind, own)))
    rows = []
    for label, gains, train in tqdm(candidates, desc=f"validating {kind}", unit="set", disable=not progress):
        held_out = scores(validation, kind, gains)
        rows.append({"label": label, "gains": gains, "training": train, "validation": held_out})
    best = min(rows, key=lambda r: choice_key(training, validation, r))
    running = sum(len(s.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))) for s in studies.values())
    failed = sum(len(s.get_trials(deepcopy=False, states=(optuna.trial.TrialState.FAIL,))) for s in studies.values())

    def summary(r: dict) -> dict:
        return {"label": r["label"], "training_total_deg": float(worst(training, r["training"]).sum()),
                "validation_total_deg": float(worst(validation, r["validation"]).sum())}

    return {
        "controller": kind, "budget": int(studies[names[0]].user_attrs["budget"]),
        "finished_trials": {n: len(f) for n, f in finished.items()},
        "unfinished_trials": running, "failed_trials": failed,
        "score": "per joint: max |error| along the path (deg) + "
                 f"{SATURATION_WEIGHT} deg x saturated fraction + {CHATTER_WEIGHT} deg s x command variation per "
                 "second over its range; the largest weighted value over the finished cases plus, at full weight, "
                 f"{UNSTABLE_SCORE:g} x (2 - fraction completed) for each case the joint failed "
                 f"({BYSTANDER_FRACTION:g} of it for the joints of a run another joint ended)",
        "training": [{"label": c.label, "plant": c.plant, "seed": c.seed, "weight": c.weight} for c in training],
        "validation": [{"label": c.label, "plant": c.plant, "seed": c.seed, "weight": c.weight} for c in validation],
        "validation_paths_left_out": skipped,
        "in_sample": "training scores are in-sample (the search saw those cases); validation scores are held out",
        "candidates": [summary(r) for r in rows],
        "chosen": best["label"],
        "joints": {n: {"gains": best["gains"][n],
                       "training_deg": float(worst(training, best["training"])[i]),
                       "validation_deg": float(worst(validation, best["validation"])[i]),
                       "training_per_case_deg": best["training"][:, i].tolist(),
                       "validation_per_case_deg": best["validation"][:, i].tolist(),
                       "best_trial_deg": finished[n][0].value}
                   for i, n in enumerate(names)},
    }


def tune(desc: Description, kind: str, trials: int, out: Path | None = None, seed: int = 0,
         progress: bool = True, robust: bool = False, storage_url: str | None = None,
         provenance: dict | None = None, workers: list[list[str]] = (), battery: bool = False,
         around: float | None = None, combine: int = COMBINE_CANDIDATES) -> dict:
    """Tunes ``kind``'s gains of every joint (see the module doc): creates or resumes the
    studies in ``storage_url`` (default: ``out/study.log``), works on them here and in a
    process per command of ``workers`` (``pneumarm tune-worker`` command lines) until the
    budget of ``trials`` per joint, chooses on the validation set. Returns, and writes into
    ``out`` as ``tuning.json`` and ``gains.toml`` (a ``--config`` file), the chosen gains with
    their scores and ``provenance`` (with the seed, budget and storage). ``battery``: the
    battery spread; ``around``: search within that factor of the description's gains
    (:func:`search_ranges`); ``combine``: candidates per joint in the coupled stage."""
    import subprocess
    import sys

    _check(kind, trials)
    storage = open_storage(storage_url, out)
    create_studies(desc, kind, storage, trials, robust, battery, around)
    procs = [subprocess.Popen(cmd, stdout=subprocess.DEVNULL) for cmd in workers]
    try:
        work(desc, kind, storage, seed, progress)
        for p in procs:
            if p.wait() != 0:
                print(f"pneumarm: a tune worker ended with code {p.returncode}; its running trial is lost, "
                      "the finished ones are kept", file=sys.stderr)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
                p.wait()
    result = select(desc, kind, storage, progress, combine)
    result["provenance"] = {**(provenance or {}), "seed": seed, "budget": trials, "robust": robust,
                            "battery": battery, "around": around, "combine": combine,
                            "workers": 1 + len(procs), "storage": storage_url or "study.log (journal file in --out)"}
    if out is not None:
        write_json(out / "tuning.json", result)
        write_text(out / "gains.toml", gains_toml({kind: {n: j["gains"] for n, j in result["joints"].items()}}))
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
