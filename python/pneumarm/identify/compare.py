"""Issue 13's comparison, the fair one: on hidden perturbed plants, a lab that builds and
tunes its controllers from the datasheet model against a lab that builds and tunes them
from the model it identified on the plant's own logs, both scored by the scorecard on the
hidden plant.

Run: ``pneumarm identify compare [--seeds 0 1 2] [--trials N] [--cases PATTERN ...]
[--controller KIND ...] [--gains own|shipped|third|GAINS.toml] [--b0-margin M] [--ablate] [--jobs 2] [--smoke]
[--work DIR] [--out DIR]`` (the command line is in :mod:`pneumarm.cli`).

For every hidden plant P (:func:`hidden_plant`; seed 0 is the hand-written :data:`HIDDEN`,
the others are drawn from :data:`RANGES`):

1. **identify**: excite the elbow and the base on P (60 s each, the reference encoder),
   identify the default valve from the elbow's run, the elbow (with its muscles' hysteresis)
   and the base motor, write ``model.toml`` with ``pneumarm identify all``;
2. **tune**: lab A runs ``pneumarm tune`` on the datasheet model, lab B ``pneumarm tune
   --config model.toml``, the same controllers, budget (``--trials``) and sampler seed; each
   lab's tuner sees only its own model (its training plants are perturbations of that model).
   Lab A's model is the same for every P, so it is tuned once. With shared gains (``gains``
   ``"shipped"``, the description's; ``"third"``, ``pneumarm tune`` run once, with the same
   budget and seed, on :func:`third_model`, which neither lab has; or a ``gains.toml``)
   neither lab tunes: both build their controllers from their own model (b0, the LESO's
   input model, feed-forward, saturation limits) with the same gains, so that the model is
   the only difference; ``b0_margin`` M (shared gains only) gives lab B a b0 margin in its
   design: every LESO ``input_gain_scale`` of the description (``[controllers.npsmc]``,
   ``[controllers.adrc]``, ``[controllers.motor]``) times M (:func:`b0_margin_layer`), so that
   its b0 is M × the identified one, as the datasheet's is above a heavier plant's (PID and
   PSMC have no b0: their gains are normalised by the nominal gain alone, so M leaves them be);
3. **score**: ``pneumarm evaluate`` of both labs' descriptions (model + tuned gains) with P as
   the plant, over ``--cases`` (default: the default path on every plant axis of the
   scorecard, ``default/*``, 14 cases; the scorecard's plant cases change P, the controllers
   stay). P is written in absolute values and pins every key the identified model changes,
   so both labs run on one plant (checked before any run);
4. **ablate** (``ablate``, optional): both labs' scorecards again with one group of the
   identified values (:data:`GROUPS`) swapped: lab B's model with the group set back to the
   datasheet's, lab A's with it set to the identified values, each lab with its own tuned
   gains; each lab's model with the other lab's tuned gains (not with shared gains, where
   that is the lab's own); and NPSMC's design per joint and
   variant (b0, the LESO's valve lag and delay, the spring compensation), so that which value
   moves NPSMC, and how much, is measured (``ablation`` in the JSON, ``compare_ablation.png``).

Writes ``compare.json`` and ``compare.png`` into the output folder (the committed runs:
``results/identify/``, the ablation's ``results/identify/ablation/``, both with shared shipped gains
``results/identify/shared/``): the hidden plants,
each identified value against its hidden truth, each tuning's choice and gains, and per
controller, per plant and pooled over the plants: the stable fraction and the median, p95 and
worst of the end-effector and joint errors over the stable runs (the scorecard's statistics),
and ``identified_no_worse``: lab B's stable fraction at least lab A's and its median and p95
end-effector error at least as low, an unstable run counting as an infinite error (so the two
are compared over the same runs; the JSON writes an infinite value as ``null``).
docs/identification.md shows its numbers through scripts/numbers.py.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pneumarm import description, models
from pneumarm.experiments import evaluate
from pneumarm.identify import loop
from pneumarm.results import save_figure, write_json

#: Hidden plant 0: slower valves, a stickier elbow, a less sticky base, a heavier payload, a
#: 12 N loop in the 0.3 m muscles; the viscous frictions pinned at the datasheet's 0.05 N m s/rad.
HIDDEN = {"valve.time_constant": 0.042, "valve.transport_delay": 0.007, "payload.mass": 0.35,
          "joints.elbow.coulomb_friction": 0.45, "joints.elbow.viscous_friction": 0.05,
          "joints.base.coulomb_friction": 0.2, "joints.base.viscous_friction": 0.05,
          "muscles.mas20_300.hysteresis_half_width": 12.0}
#: Ranges (uniform) of the other hidden plants' values; the valve delay is rounded to the
#: control period (1 ms), the grid the valve fit scans.
RANGES = {"valve.time_constant": (0.02, 0.05), "valve.transport_delay": (0.003, 0.009),
          "payload.mass": (0.1, 0.4), "joints.elbow.coulomb_friction": (0.2, 0.5),
          "joints.base.coulomb_friction": (0.15, 0.45), "muscles.mas20_300.hysteresis_half_width": (6.0, 15.0)}
#: Metrics compared: the end-effector error (the scorecard's ``end_effector.max_error_mm``)
#: and the largest joint error (deg) of a run.
METRICS = ("end_effector_max_mm", "joint_max_deg")
LABS = ("datasheet", "identified")
#: The identified model's values by what they are (keys of the model, as ``--set`` takes them).
GROUPS = {"valve": ("valve.time_constant", "valve.transport_delay"), "payload": ("payload.mass",),
          "friction": ("joints.elbow.coulomb_friction", "joints.elbow.viscous_friction",
                       "joints.base.coulomb_friction", "joints.base.viscous_friction"),
          "hysteresis": ("muscles.mas20_300.hysteresis_half_width",)}
#: Where each key of :data:`GROUPS` is read from an arm (the elbow's valve is the [valve] table).
_READ = {"valve.time_constant": lambda a: a.joint("elbow").left.valve.time_constant,
         "valve.transport_delay": lambda a: a.joint("elbow").left.valve.transport_delay,
         "payload.mass": lambda a: a.payload.mass,
         "joints.elbow.coulomb_friction": lambda a: a.joint("elbow").coulomb_friction,
         "joints.elbow.viscous_friction": lambda a: a.joint("elbow").viscous_friction,
         "joints.base.coulomb_friction": lambda a: a.joint("base").coulomb_friction,
         "joints.base.viscous_friction": lambda a: a.joint("base").viscous_friction,
         "muscles.mas20_300.hysteresis_half_width": lambda a: a.joint("elbow").left.muscle.hysteresis_half_width}


def hidden_plant(seed: int) -> dict[str, float]:
    """Hidden plant ``seed``'s pinned values (keys under ``plant.``): :data:`HIDDEN` for 0,
    else each key of :data:`RANGES` drawn from ``numpy``'s generator seeded ``seed``."""
    if seed == 0:
        return dict(HIDDEN)
    rng = np.random.default_rng(seed)
    drawn = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in RANGES.items()}
    drawn["valve.transport_delay"] = round(drawn["valve.transport_delay"], 3)
    drawn = {k: round(v, 4) for k, v in drawn.items()}
    return {**drawn, "joints.elbow.viscous_friction": 0.05, "joints.base.viscous_friction": 0.05}


def third_model() -> dict[str, float]:
    """The model ``--gains third`` tunes on (keys of the model, as ``--set`` takes them): the
    midpoint of each range of :data:`RANGES`, the viscous frictions the datasheet's 0.05 N m s/rad;
    neither the datasheet nor any hidden plant."""
    mid = {k: round((lo + hi) / 2, 4) for k, (lo, hi) in RANGES.items()}
    return {**mid, "joints.elbow.viscous_friction": 0.05, "joints.base.viscous_friction": 0.05}


def b0_margin_layer(work: Path, margin: float) -> Path:
    """A description layer (in ``work``) that multiplies every LESO-based controller's
    ``input_gain_scale`` (NPSMC's, ADRC's and the motors') by ``margin``: b0 = margin ×
    the description's scale × the model's nominal input gain."""
    c = description.load().controllers
    scales = {"npsmc": c.npsmc_input_gain_scale, "adrc": c.adrc_input_gain_scale, "motor": c.motor_input_gain_scale}
    path = work / f"b0_margin_{margin:g}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# identify compare --b0-margin {margin:g}: lab B's b0 = {margin:g} x the identified one\n"
                    + "".join(f"[controllers.{k}]\ninput_gain_scale = {margin * v!r}\n" for k, v in scales.items()))
    return path


def _sets(hidden: dict[str, float] | None = None) -> list[str]:
    return [f"plant.{k}={v!r}" for k, v in (HIDDEN if hidden is None else hidden).items()]


def identify(work: Path, hidden: dict[str, float] | None = None) -> Path:
    """Excites, logs and identifies on the hidden plant; returns the written model.toml."""
    plant = description.load(None, _sets(hidden))
    logs = work / "logs"
    loop.excite_joint(plant, "elbow", logs, 60.0, seed=0)
    loop.excite_joint(plant, "base", logs, 60.0, seed=0)
    loop.identify_all([], [], [f"default={logs / 'valve_elbow_left.csv'}"],
                      [f"elbow={logs / 'joint_elbow.csv'}", f"base={logs / 'joint_base.csv'}"], work / "identified")
    return work / "identified" / "model.toml"


def _truth_table(model_toml: Path, hidden: dict[str, float] | None = None) -> dict:
    """Each identified model value beside the hidden plant's and the datasheet's (keys
    without dots, for scripts/numbers.py's paths)."""
    sets = _sets(hidden)
    plant = description.load(None, sets)
    fitted = description.load(model_toml, sets)
    rows = {}
    for key, get in {
        "valve_time_constant": lambda a: a.joint("elbow").left.valve.time_constant,
        "valve_transport_delay": lambda a: a.joint("elbow").left.valve.transport_delay,
        "payload_mass": lambda a: a.payload.mass,
        "elbow_coulomb_friction": lambda a: a.joint("elbow").coulomb_friction,
        "base_coulomb_friction": lambda a: a.joint("base").coulomb_friction,
        "hysteresis_half_width": lambda a: a.joint("elbow").left.muscle.hysteresis_half_width,
    }.items():
        truth, ident, sheet = get(plant.plant), get(fitted.model), get(plant.model)
        rows[key] = {"hidden": truth, "identified": ident, "datasheet": sheet,
                     "identified_error_percent": 100 * (ident / truth - 1) if truth else None}
    b = {}
    for joint in ("elbow", "base"):
        true_gain = (models.motor_plant(plant, joint).input_gain if plant.plant.joint(joint).is_motor
                     else models.pma_joint(plant, joint).input_gain(0.0))
        b[joint] = {"hidden": true_gain, "identified": models.nominal_input_gain(fitted, joint),
                    "datasheet": models.nominal_input_gain(plant, joint)}
        for k in ("identified", "datasheet"):
            b[joint][f"{k}_error_percent"] = 100 * (b[joint][k] / true_gain - 1)
    rows["input_gain"] = b
    return rows


def _tune_command(configs: list[Path], controllers: list[str], trials: int, seed: int, out: Path) -> list[str]:
    """``pneumarm tune`` for one lab: its own model only (no plant overrides)."""
    return [sys.executable, "-m", "pneumarm.cli", "tune", *[a for c in configs for a in ("--config", str(c))],
            *[a for k in controllers for a in ("--controller", k)], "--trials", str(trials), "--seed", str(seed),
            "--out", str(out), "--quiet"]


def tune_all(jobs: dict[str, list[str]], parallel: int, progress: bool = True) -> None:
    """Runs the ``pneumarm tune`` command lines of ``jobs`` (label -> argv), ``parallel`` at
    a time, with a progress bar; a failed one raises naming its label. Interrupted, the
    running ones are stopped."""
    pending, running = list(jobs.items()), {}
    bar = tqdm(total=len(jobs), desc="tuning", unit="lab", disable=not progress)
    try:
        while pending or running:
            while pending and len(running) < parallel:
                label, cmd = pending.pop(0)
                running[label] = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
            for label, proc in list(running.items()):
                try:
                    code = proc.wait(timeout=1.0)
                except subprocess.TimeoutExpired:
                    continue
                del running[label]
                bar.update()
                if code != 0:
                    raise RuntimeError(f"identify compare: the tuning of {label} ended with exit code {code}")
    finally:
        for proc in running.values():
            proc.terminate()
            proc.wait()
        bar.close()


def _rows(folder: Path) -> list[dict]:
    """The scorecard's rows (``evaluate.parquet``) of one run."""
    import pyarrow.parquet as pq
    return pq.read_table(folder / "evaluate.parquet").to_pylist()


def _joint_max(row: dict, joints: list[str]) -> float | None:
    values = [row[f"{n}.max_abs_error_deg"] for n in joints]
    return None if any(v is None or not math.isfinite(v) for v in values) else max(values)


def statistics(rows: list[dict]) -> dict:
    """Stable fraction, and the median, p95 and worst of each metric over the stable rows
    (the scorecard's statistics); ``inf_aware``: the median and p95 of the end-effector
    error over every row, an unstable one counting as infinite."""
    ok = [r for r in rows if r["stable"]]
    out = {"cases": len(rows), "stable": len(ok), "stable_fraction": len(ok) / len(rows) if rows else None,
           "unstable": sorted(r["case"] for r in rows if not r["stable"])}
    for name in METRICS:
        v = np.array([r[name] for r in ok if r[name] is not None and math.isfinite(r[name])], dtype=float)
        out[name] = ({"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "worst": float(v.max())}
                     if len(v) else None)
    scores = np.array([r["end_effector_max_mm"] if r["stable"] else math.inf for r in rows], dtype=float)
    out["inf_aware_end_effector_mm"] = {"median": _percentile(scores, 50), "p95": _percentile(scores, 95)}
    return out


def _percentile(values: np.ndarray, q: float) -> float | None:
    """The q-th percentile by nearest rank (the ceil(q n / 100)-th smallest: defined with
    infinities, no interpolation)."""
    if not len(values):
        return None
    return float(np.percentile(values, q, method="inverted_cdf"))


def no_worse(a: dict, b: dict) -> dict:
    """Lab B (``b``) at least as good as lab A (``a``): stable fraction, and the median and
    p95 of the infinity-aware end-effector error."""
    checks = {"stable_fraction": b["stable_fraction"] >= a["stable_fraction"]}
    for q in ("median", "p95"):
        x, y = a["inf_aware_end_effector_mm"][q], b["inf_aware_end_effector_mm"][q]
        checks[f"end_effector_{q}"] = y <= x
    return {**checks, "all": all(checks.values())}


def figure(per_case: dict, controllers: list[str], path: Path,
           how: str = "each lab tuned on its own model") -> Path:
    """End-effector error per case and hidden plant, lab A against lab B (unstable: a cross
    on the top edge); ``how`` says where the gains came from."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(controllers), 1, figsize=(11, 3.2 * len(controllers)), squeeze=False)
    for ax, kind in zip(axes[:, 0], controllers):
        labels = [f"{p}:{r['case'].split('/')[1]}" for p, rows in per_case.items() for r in rows[kind]["datasheet"]]
        x = np.arange(len(labels))
        finite = [r["end_effector_max_mm"] for p in per_case.values() for lab in LABS for r in p[kind][lab]
                  if r["stable"] and r["end_effector_max_mm"] is not None]
        top = 2 * max(finite) if finite else 1.0
        for lab, marker, dx in (("datasheet", "o", -0.15), ("identified", "s", 0.15)):
            rows = [r for p in per_case.values() for r in p[kind][lab]]
            ok = np.array([r["stable"] for r in rows])
            y = np.array([r["end_effector_max_mm"] if r["stable"] else np.nan for r in rows], dtype=float)
            line = ax.plot(x[ok] + dx, y[ok], marker, label=f"lab {'A' if lab == 'datasheet' else 'B'}: {lab} model")
            ax.plot(x[~ok] + dx, np.full((~ok).sum(), top), "x", color=line[0].get_color(), ms=9)
        ax.set_yscale("log")
        ax.set_xlim(-0.5, len(labels) - 0.5)
        ax.set_ylabel("end-effector max error (mm)")
        ax.set_title(f"{kind}: {how}, scored on the hidden plant (x: stopped)")
        ax.set_xticks(x, labels, rotation=70, fontsize=7)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def compare(seeds: list[int], controllers: list[str], cases: list[str], trials: int, out: Path,
            jobs: int = 2, tune_seed: int = 0, hidden: dict[int, dict[str, float]] | None = None,
            work: Path | None = None, progress: bool = True, ablate: bool = False,
            gains: str | Path = "own", b0_margin: float = 1.0) -> dict:
    """The whole comparison (see the module doc); ``hidden`` replaces :func:`hidden_plant`
    for the seeds it names; ``gains``: ``"own"`` (each lab tunes on its own model),
    ``"shipped"`` (both labs the description's gains), ``"third"`` (both labs the gains tuned
    once on :func:`third_model`) or a ``gains.toml`` both labs use.
    Writes ``out`` (JSON) and the figure beside it; returns the summary.
    ``work`` keeps the logs, models, tunings and scorecards (default: a temporary folder) and
    lets an interrupted run resume: a step whose output is there is not run again (clear the
    folder after changing the code, the budget or the cases). ``ablate`` adds step 4.
    ``b0_margin``: lab B's b0 margin (step 2 of the module doc; shared gains, no ablation)."""
    if b0_margin != 1.0 and (gains == "own" or ablate):
        raise ValueError(f"--b0-margin {b0_margin:g}: only with shared gains (--gains shipped, third or a file) "
                         "and without --ablate")
    hidden = {s: (hidden or {}).get(s) or hidden_plant(s) for s in seeds}
    with tempfile.TemporaryDirectory() if work is None else contextlib.nullcontext(work) as tmp:
        work = Path(tmp)
        model = {}
        for s in tqdm(seeds, desc="identifying", unit="plant", disable=not progress):
            model[s] = work / f"plant_{s}" / "identified" / "model.toml"
            if not _done(model[s], hidden[s]):
                identify(work / f"plant_{s}", hidden[s])
                write_json(work / f"plant_{s}" / "hidden.json", hidden[s])
            _same_plant(s, description.load(None, _sets(hidden[s])), description.load(model[s], _sets(hidden[s])))
        if gains == "own":
            tuning, configs = _tune_labs(seeds, model, controllers, trials, tune_seed, work, jobs, progress)
        elif gains == "third":
            third = [a for k, v in third_model().items() for a in ("--set", f"{k}={v!r}")]
            if not (work / "tune_third" / "gains.toml").is_file():
                tune_all({"third": [*_tune_command([], controllers, trials, tune_seed, work / "tune_third"), *third]},
                         1, progress)
            tuning = {"third": {k: _tuning(work / "tune_third", k) for k in controllers}}
            configs = {s: {"datasheet": [work / "tune_third" / "gains.toml"],
                           "identified": [model[s], work / "tune_third" / "gains.toml"]} for s in seeds}
        else:
            shared = [] if gains == "shipped" else [Path(gains)]
            tuning = {"shared": {k: {"gains": _shared_gains(shared, k)} for k in controllers}}
            configs = {s: {"datasheet": shared, "identified": [model[s], *shared]} for s in seeds}
        margin = "" if b0_margin == 1.0 else f"_b0x{b0_margin:g}"
        if margin:
            layer = b0_margin_layer(work, b0_margin)
            for s in seeds:
                configs[s]["identified"].insert(1, layer)   # after the model, before the gains
        per_case = {}
        for s in seeds:
            per_case[str(s)] = {k: {} for k in controllers}
            for lab in LABS:
                folder = work / f"evaluate_{lab}{margin if lab == 'identified' else ''}_{s}"
                for kind, rows in _score(configs[s][lab], _sets(hidden[s]), controllers, cases,
                                         folder, jobs, progress).items():
                    per_case[str(s)][kind][lab] = rows
        truth = {str(s): _truth_table(model[s], hidden[s]) for s in seeds}
        b0 = {str(s): {lab: {j: d["input_gain"] for j, d in design(description.load(configs[s][lab], _sets(hidden[s]))).items()}
                       for lab in LABS} for s in seeds}   # NPSMC's, per joint (while the work folder is there)
        ablation = (_ablation(seeds, configs, hidden, controllers, cases, work, jobs, progress,
                              swap_gains=gains == "own") if ablate else None)
    shared_name = gains if gains in ("own", "shipped", "third") else str(gains)
    summary = {"experiment": ("issue 13: two labs on hidden plants, each building and tuning its controllers from "
                              "its own model (A: the datasheet, B: identified on the plant's logs), scored on the plant"
                              if gains == "own" else
                              "issue 13: two labs on hidden plants, each building its controllers from its own model "
                              "(A: the datasheet, B: identified on the plant's logs) with the same gains "
                              f"({shared_name}), scored on the plant"),
               "gains": shared_name, "b0_margin": b0_margin,
               "b0_input_gain": b0,
               "hidden_plants": {str(s): hidden[s] for s in seeds}, "cases": cases, "controllers": controllers,
               "tuning": tuning, "identified_vs_truth": truth,
               "identification_worst_error_percent": {s: _worst_error(t) for s, t in truth.items()}, "per_case": per_case, "per_plant": {},
               "pooled": {}, "identified_no_worse": {},
               "in_sample": ("no: neither lab tuned on the hidden plant; each tuning's own scores (tuning) are on "
                             "its own model" if gains == "own" else
                             "no: the shared gains were not tuned on the hidden plants (the shipped ones on the "
                             "datasheet model, lab A's own: in-sample for lab A's model, held-out for lab B's)"
                             if gains == "shipped" else
                             "no: the shared gains were not tuned on the hidden plants")}
    if gains == "third":
        summary["third_model"] = third_model()
    if gains in ("own", "third"):
        summary["tuning_budget"] = {"trials_per_joint": trials, "sampler_seed": tune_seed,
                                    "command": "pneumarm tune [--config model.toml] --controller KIND --trials N --seed S"}
    for kind in controllers:
        for s in map(str, seeds):
            cell = {lab: statistics(per_case[s][kind][lab]) for lab in LABS}
            summary["per_plant"].setdefault(s, {})[kind] = {**cell, "identified_no_worse": no_worse(*cell.values())}
        pooled = {lab: statistics([r for s in per_case for r in per_case[s][kind][lab]]) for lab in LABS}
        summary["pooled"][kind] = pooled
        summary["identified_no_worse"][kind] = no_worse(pooled["datasheet"], pooled["identified"])
    summary["identified_no_worse"]["every_controller"] = all(summary["identified_no_worse"][k]["all"]
                                                             for k in controllers)
    if ablation is not None:
        summary["ablation"] = ablation
    write_json(out, summary)
    figure(per_case, controllers, out.with_suffix(".png"),
           "each lab tuned on its own model" if gains == "own" else f"both labs the {shared_name} gains"
           + ("" if b0_margin == 1.0 else f", lab B's b0 x {b0_margin:g}"))
    if ablation is not None:
        ablation_figure(ablation, controllers, out.with_name(out.stem + "_ablation.png"))
    return summary


def ablation_figure(ablation: dict, controllers: list[str], path: Path) -> Path:
    """Stable runs per variant of the ablation (pooled over the hidden plants), per controller:
    each lab's own model, lab B's with one group set back to the datasheet's, lab A's with it
    set to the identified values."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(ablation["pooled"])
    fig, axes = plt.subplots(1, len(controllers), figsize=(5.5 * len(controllers), 4.2), squeeze=False)
    for ax, kind in zip(axes[0], controllers):
        stable = [ablation["pooled"][n][kind]["stable"] for n in names]
        total = ablation["pooled"][names[0]][kind]["cases"]
        colours = ["tab:blue" if n.startswith("datasheet") else "tab:orange" for n in names]
        ax.barh(range(len(names)), stable, color=colours)
        ax.set_yticks(range(len(names)), [n.replace("_", " ") for n in names], fontsize=8)
        ax.invert_yaxis()
        ax.set_xlim(0, total)
        ax.set_xlabel(f"stable runs of {total}")
        ax.set_title(f"{kind}: each lab's model with one thing swapped\n(blue: datasheet model, orange: identified)",
                     fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def _gains(path: Path, kind: str) -> dict:
    """The per-joint gains of ``kind`` a tuning chose (its ``gains.toml``)."""
    return tomllib.loads(path.read_text())["controllers"][kind]["gains"]


def _tune_labs(seeds: list[int], model: dict[int, Path], controllers: list[str], trials: int, tune_seed: int,
               work: Path, jobs: int, progress: bool) -> tuple[dict, dict]:
    """Step 2 with each lab tuning on its own model: the tunings (choice, candidates, gains)
    and each plant's two labs' descriptions (``[gains A]``, ``[model B, gains B]``)."""
    tunes = {"datasheet": _tune_command([], controllers, trials, tune_seed, work / "tune_datasheet")}
    tunes.update({f"identified_{s}": _tune_command([model[s]], controllers, trials, tune_seed,
                                                   work / f"tune_identified_{s}") for s in seeds})
    tune_all({k: v for k, v in tunes.items() if not (work / f"tune_{k}" / "gains.toml").is_file()}, jobs, progress)
    tuning = {label: {k: _tuning(work / f"tune_{label}", k) for k in controllers} for label in tunes}
    configs = {s: {"datasheet": [work / "tune_datasheet" / "gains.toml"],
                   "identified": [model[s], work / f"tune_identified_{s}" / "gains.toml"]} for s in seeds}
    return tuning, configs


def _tuning(folder: Path, kind: str) -> dict:
    """One ``pneumarm tune`` run's choice, candidates and chosen gains of ``kind``."""
    record = json.loads((folder / kind / "tuning.json").read_text())
    return {"chosen": record["chosen"], "candidates": record["candidates"], "gains": _gains(folder / "gains.toml", kind)}


def _shared_gains(files: list[Path], kind: str) -> dict:
    """The per-joint gains of ``kind`` both labs share: the description's with ``files`` (none:
    the shipped ones), as the description holds them."""
    gains = description.load(files).controllers.gains[kind]
    return {joint: dataclasses.asdict(g) for joint, g in gains.items()}


def _same_plant(seed: int, a: description.Description, b: description.Description) -> None:
    """Raises naming the keys where two descriptions' plants differ (the hidden plant must
    pin every key a lab's model changes)."""
    if a.plant.canonical != b.plant.canonical:
        differ = sorted(k for k, v in description.leaves(a.plant.canonical).items()
                        if description.leaves(b.plant.canonical).get(k) != v)
        raise RuntimeError(f"identify compare: hidden plant {seed}: the two labs' plants differ in "
                           f"{', '.join(differ)}: pin them in the hidden plant")


def _score(configs: list[Path], sets: list[str], controllers: list[str], cases: list[str], folder: Path,
           jobs: int, progress: bool) -> dict[str, list[dict]]:
    """The scorecard of the description ``configs`` + ``sets`` in ``folder`` (run unless it is
    there): per controller, one row per case."""
    desc = description.load(configs, sets)
    if not (folder / "evaluate.parquet").is_file():
        evaluate.run(desc, controllers, folder, cases=cases, workers=jobs, progress=progress)
    out = {k: [] for k in controllers}
    for r in _rows(folder):
        out[r["controller"]].append({"case": r["case"], "stable": bool(r["stable"]), "stopped": r.get("stopped"),
                                     "end_effector_max_mm": _finite(r["end_effector.max_error_mm"]),
                                     "joint_max_deg": _joint_max(r, list(desc.names))})
    return out


def design(desc: description.Description) -> dict[str, dict[str, float]]:
    """NPSMC's model-dependent design per joint on the coupled arm (what the scorecard's MuJoCo
    runs build): b0, the LESO's valve lag and delay, the spring compensation g_s."""
    out = {}
    for name in desc.names:
        a = models.controller_args(desc, "npsmc", name, coupled=True)
        out[name] = {"input_gain": a["input_gain"], "input_lag_s": a["input_lag"], "input_delay_s": a["input_delay"],
                     "spring_compensation": a["spring_compensation"]}
    return out


def _ablation(seeds: list[int], configs: dict, hidden: dict, controllers: list[str], cases: list[str],
              work: Path, jobs: int, progress: bool, swap_gains: bool = True) -> dict:
    """Step 4 of the module doc: per hidden plant and group of :data:`GROUPS`, lab B's model
    with the group set back to the datasheet's (``identified_less_GROUP``) and lab A's with
    it set to lab B's values (``datasheet_with_GROUP``), each scored with its lab's gains on
    the plant; each lab's model with the other lab's tuned gains (``identified_with_datasheet_gains``,
    ``datasheet_with_identified_gains``: the tuning's share against the model's; only with
    ``swap_gains``, the labs' gains being their own); and NPSMC's design per joint for every variant."""
    sheet = description.load().model
    result = {"groups": {g: list(keys) for g, keys in GROUPS.items()}, "per_plant": {}, "pooled": {},
              "design": {}, "per_case": {}}
    pooled: dict[str, dict[str, list]] = {}
    for s in seeds:
        sets = _sets(hidden[s])
        ident = description.load(configs[s]["identified"], sets).model
        a, b = configs[s]["datasheet"], configs[s]["identified"]   # [gains A] and [model B, gains B]
        variants = {"datasheet": (a, []), "identified": (b, [])}
        for g, keys in GROUPS.items():
            variants[f"identified_less_{g}"] = (b, [f"{k}={_READ[k](sheet)!r}" for k in keys])
            variants[f"datasheet_with_{g}"] = (a, [f"{k}={_READ[k](ident)!r}" for k in keys])
        if swap_gains:
            variants["identified_with_datasheet_gains"] = ([*b[:-1], a[-1]], [])   # lab B's model, lab A's tuning
            variants["datasheet_with_identified_gains"] = ([b[-1]], [])            # lab A's model, lab B's tuning
        cell, designs, cases_of = {}, {}, {}
        for name, (files, swap) in variants.items():
            desc = description.load(files, sets + swap)
            _same_plant(s, description.load(a, sets), desc)
            designs[name] = design(desc)
            folder = work / (f"evaluate_{name}_{s}" if name in LABS else f"ablate_{name}_{s}")
            rows = _score(files, sets + swap, controllers, cases, folder, jobs, progress)
            cell[name] = {k: statistics(rows[k]) for k in controllers}
            cases_of[name] = {k: [{"case": r["case"], "stable": r["stable"], "stopped": r["stopped"],
                                   "end_effector_max_mm": r["end_effector_max_mm"]} for r in rows[k]]
                              for k in controllers}
            for k in controllers:
                pooled.setdefault(name, {}).setdefault(k, []).extend(rows[k])
        result["per_plant"][str(s)], result["design"][str(s)] = cell, designs
        result["per_case"][str(s)] = cases_of
    result["pooled"] = {name: {k: statistics(rows) for k, rows in by_kind.items()} for name, by_kind in pooled.items()}
    return result


def _worst_error(table: dict) -> float:
    """The largest |error| (%) of one plant's identified values and input gains."""
    errors = [r["identified_error_percent"] for k, r in table.items() if k != "input_gain"]
    errors += [r["identified_error_percent"] for r in table["input_gain"].values()]
    return max(abs(e) for e in errors if e is not None)


def _done(model_toml: Path, hidden: dict[str, float]) -> bool:
    """Whether ``model_toml`` was identified on this hidden plant by an earlier run."""
    record = model_toml.parent.parent / "hidden.json"
    return model_toml.is_file() and record.is_file() and json.loads(record.read_text()) == hidden


def _finite(v) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)
