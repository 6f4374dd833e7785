"""The arm's plants behind one call: MuJoCo multibody dynamics or the decoupled Rust model.

Both run the same Rust decentralized loop (``ArmLoop``: every joint's encoder and controller,
the valves, muscles with hysteresis, and motors). The controllers are designed from the
description's model, the simulated arm is its plant. With ``mujoco`` the controllers run every
period T and the loop hands MuJoCo the actuator torques every sub-step (``qfrc_applied``,
MuJoCo's timestep T / substeps, the valves and muscles advanced in between, so a stiff muscle
pair acts on the current angle rather than one held for 1 ms); MuJoCo adds gravity, coupling,
joint friction, armature and hard stops. Rigid-body dynamics are MuJoCo's, none of ours.
With ``decoupled`` each joint integrates the paper's Eq. 2 alone (coupling absent unless
given as a disturbance), fast enough for sweeps.
"""

from __future__ import annotations

import ctypes
import functools
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pneumarm import models, trajectory
from pneumarm._core import ArmLoop
from pneumarm.description import Description

PLANTS = ("mujoco", "decoupled")


def mujoco_model(desc: Description, arm=None):
    """The compiled MuJoCo model of ``arm`` (default: the plant)."""
    import mujoco

    from pneumarm.export import mjcf
    return mujoco.MjModel.from_xml_string(mjcf(desc, arm))


def arm_loop(desc: Description, controller: str, reference: np.ndarray, seed: int,
             coupled: bool = True, gains: dict | None = None, abort_error: float | None = None) -> ArmLoop:
    """A controller of kind ``controller`` per joint (designed from the model, b0 from the
    apparent inertia when ``coupled``; ``gains`` per joint name overrides the description's),
    each behind its safety supervisor (``[safety]``), on the plant's joints, starting at rest at the first reference sample, stopping past
    ``abort_error`` (rad; default ``experiments.tracking.abort_error``)."""
    ctrls = [models.controller(desc, controller, n, coupled=coupled,
                               joint_gains=None if gains is None else gains.get(n))
             for n in desc.names]
    abort = desc.experiments.tracking.abort_error if abort_error is None else abort_error
    return ArmLoop(models.arm_plant(desc), ctrls, models.supervisors(desc), reference, list(reference[0, :, 0]),
                   seed, abort_error=abort, names=list(desc.names))


#: The time (s) over which a run's reference moves from where the plant rests to its own first
#: angles (:func:`rest_angles`, :func:`pneumarm.trajectory.from_rest`): the set-point cases' rest.
REST_BLEND_TIME = 0.5

#: Largest pair torque (N m) left unbalanced at the reference's first angles that still counts
#: as rest there.
REST_TOLERANCE = 1e-9


def rest_angles(desc: Description, start: np.ndarray, model=None) -> np.ndarray:
    """Where the plant's MuJoCo arm rests with both muscles of every pair at the bias pressure
    P0: the end of the supervisor's soft start, which ramps a pair's two pressures together,
    so slowly that the joint follows its static balance. Each pair's torque F_L r_L - F_R r_R
    (Eqs. 1-2 of the plant) balances MuJoCo's bias force at rest (gravity through the whole
    chain); motor joints stay at ``start`` (no torque at 0 V). Returns ``start`` itself when it
    balances within :data:`REST_TOLERANCE`, as on every plant whose pairs are symmetric with
    the arm upright, so such runs start exactly where their reference does. A balance past a
    joint's limits is clamped inside the supervisor's ``angle_margin`` (the joint would rest on
    its stop). ``model``: the plant's compiled MuJoCo model, if at hand (:func:`mujoco_model`).
    (The decoupled plant's gravity is each joint's linearisation about its operating angle,
    whose balance is no rest of the arm; its runs start where the reference does.)"""
    import mujoco

    start = np.asarray(start, dtype=float)
    pma = [i for i, n in enumerate(desc.names) if not desc.plant.joint(n).is_motor]
    joints = [models.pma_joint(desc, desc.names[i], desc.plant) for i in pma]
    p0 = desc.plant.pneumatics.bias_pressure
    model = mujoco_model(desc) if model is None else model
    data = mujoco.MjData(model)

    def gravity(q: np.ndarray) -> np.ndarray:
        data.qpos[:] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        return data.qfrc_bias[pma].copy()

    def unbalance(x: np.ndarray) -> np.ndarray:
        q = start.copy()
        q[pma] = x
        return np.array([j.muscle_torque(q[i], p0, p0) for i, j in zip(pma, joints)]) - gravity(q)

    if not pma or np.abs(unbalance(start[pma])).max() <= REST_TOLERANCE:
        return start
    from scipy.optimize import root
    found = root(unbalance, start[pma], method="hybr")
    if not found.success:
        raise ValueError(f"plant: no rest of the arm at P0 near {np.degrees(start).round(2).tolist()} deg: {found.message}")
    x = found.x
    lo, hi = np.array(models.joint_limits(desc.plant))[pma].T
    margin = 2 * desc.safety.angle_margin
    out = start.copy()
    out[pma] = np.clip(x, lo + margin, hi - margin)
    return out


@functools.cache
def mj_step_address() -> int:
    """The address of ``mj_step`` in the MuJoCo library the ``mujoco`` wheel has loaded
    (``libmujoco`` beside ``mujoco/__init__.py``), for :meth:`ArmLoop.run_mujoco`.

    Opened with ``RTLD_NOLOAD``: the copy already in the process or an error, never a second
    one (its globals, callbacks and allocator would be another library's)."""
    import mujoco

    folder = Path(mujoco.__file__).parent
    names = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not names:
        raise RuntimeError(f"no libmujoco beside {folder / '__init__.py'}: the native MuJoCo loop needs the mujoco wheel's library")
    lib = ctypes.CDLL(str(names[0]), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    return ctypes.cast(lib.mj_step, ctypes.c_void_p).value


def run_mujoco(loop: ArmLoop, model, data, periods: int, substeps: int, progress=None) -> int:
    """Up to ``periods`` control periods of ``loop`` on MuJoCo's ``model``/``data`` (timestep
    T / ``substeps``): the controllers and the first sub-step's torques, then ``substeps - 1``
    more sub-steps, one ``mj_step`` each. The whole loop runs in Rust with the GIL released
    (:meth:`ArmLoop.run_mujoco`, MuJoCo's own ``mj_step``), in chunks of 1000 periods between
    which Ctrl-C is seen and ``progress(periods_done)`` called. Stops when the loop does;
    returns the periods run."""
    return loop.run_mujoco(model, data, periods, substeps, mj_step_address(), progress)


def simulate(desc: Description, plant: str, controller: str, reference: np.ndarray,
             seed: int = 0, progress: bool = True, disturbance: np.ndarray | None = None,
             gains: dict | None = None, abort_error: float | None = None,
             cancelled: Callable[[], bool] | None = None) -> dict:
    """Runs ``controller`` on every joint along ``reference`` (N, n, 3).

    The controllers know ``desc.model``; the simulated arm is ``desc.plant``, so a perturbed
    plant (:func:`pneumarm.description.perturbed`) runs under the nominal design. The arm
    starts at rest where the plant's pairs at P0 hold it (:func:`rest_angles`, the end of a
    soft start), the reference moving from there to its own over :data:`REST_BLEND_TIME`
    (the returned ``reference`` is the one tracked); a plant that rests at the reference's
    first angles runs the reference as given. On
    ``decoupled`` the controllers' b0 uses each joint's own inertia (the model they face); on
    ``mujoco`` the apparent one.

    A run is stopped where it goes unstable: a non-finite state, or a joint error beyond
    ``abort_error`` (rad; default ``experiments.tracking.abort_error``). Returns the loop's logged columns ((K, n) arrays,
    kept up to the stop; ``safety_mode`` the supervisors' mode codes), ``time`` (K,),
    ``completed`` (K), ``safety`` (every supervisor transition, :func:`safety_outcome`),
    ``stable`` (whether the run went the whole way with no joint held or stopped by its
    supervisor) and ``stopped`` (why it did not, or None). On MuJoCo, ``cancelled`` is asked
    between chunks of periods; once it returns True the run raises ``KeyboardInterrupt``
    (how a run in a thread, which sees no signal, is stopped).
    """
    if plant not in PLANTS:
        raise ValueError(f"unknown plant {plant!r}: expected one of {', '.join(PLANTS)}")
    n = len(reference)
    if plant == "mujoco":
        import mujoco
        model = mujoco_model(desc)
        rest = rest_angles(desc, reference[0, :, 0], model)
        if not np.array_equal(rest, reference[0, :, 0]):
            reference = trajectory.from_rest(reference, rest, int(round(REST_BLEND_TIME / desc.control.period)),
                                             desc.control.period)
    loop = arm_loop(desc, controller, reference, seed, coupled=plant == "mujoco", gains=gains,
                    abort_error=abort_error)
    if plant == "decoupled":
        loop.run_decoupled(np.zeros((n, len(desc.names))) if disturbance is None else disturbance)
    else:
        data = mujoco.MjData(model)
        data.qpos[:] = reference[0, :, 0]
        mujoco.mj_forward(model, data)
        bar = tqdm(total=n, desc=f"mujoco {controller}", unit="step", disable=not progress,
                   mininterval=0.5, leave=False)
        def chunk(periods: int) -> None:
            if cancelled is not None and cancelled():
                raise KeyboardInterrupt(f"mujoco {controller}: cancelled")
            bar.update(periods)

        run_mujoco(loop, model, data, n, desc.control.substeps, chunk)
        bar.close()
    out = loop.results()
    completed = loop.steps
    out["time"] = np.arange(completed) * desc.control.period
    out["completed"] = completed
    out["safety"] = supervision(desc, loop)
    stopped = loop.stopped
    if stopped is None and out["safety"]["first_fault"] is not None:
        f = out["safety"]["first_fault"]
        stopped = f"joint {f['joint']} supervisor: {f['to']} ({f['reason']}) at period {f['period']}"
    out["stopped"] = stopped
    out["stable"] = bool(completed == n and stopped is None)
    return out


def simulate_joint(desc: Description, joint: str, controller: str, reference: np.ndarray,
                   external_torque: np.ndarray, seed: int = 0, initial_angle: float = 0.0,
                   gains=None) -> dict:
    """Runs ``controller`` on the single joint ``joint`` of the plant (its own Eq. 2, no
    arm), behind its supervisor, along ``reference`` (N, 3) with ``external_torque`` (N,)
    (N m) acting on it, from rest at ``initial_angle`` (rad), with ``gains`` (a gains object
    of the kind; default the description's). The same loop as
    :func:`simulate` with one joint: the columns are (K,) arrays, ``external_torque`` the
    torque applied, ``time``, ``completed`` (periods run), ``safety``
    (:func:`safety_outcome`) and ``stopped`` (why the run was cut short or the supervisor
    stepped in, or None)."""
    ctrl = models.controller(desc, controller, joint, joint_gains=gains)
    loop = ArmLoop(models.arm_plant(desc, names=[joint]), [ctrl], [models.supervisor(desc, joint)],
                   np.ascontiguousarray(reference[:, None, :]), [initial_angle], seed, names=[joint])
    loop.run_decoupled(np.ascontiguousarray(external_torque[:, None], dtype=float))
    out = {k: v[:, 0] for k, v in loop.results().items()}
    out["external_torque"] = out.pop("torque")
    out["time"] = np.arange(loop.steps) * desc.control.period
    out["completed"] = loop.steps
    out["safety"] = safety_outcome(loop.transitions())
    f = out["safety"]["first_fault"]
    out["stopped"] = loop.stopped or (None if f is None else
                                      f"joint {f['joint']} supervisor: {f['to']} ({f['reason']}) at period {f['period']}")
    return out


#: Transition reasons that are not faults: the soft start ending, a deliberate reset.
ROUTINE = ("ramp_done", "reset")


def supervision(desc: Description, loop: ArmLoop) -> dict:
    """:func:`safety_outcome` of ``loop``'s transitions, with the model-consistency monitor's
    record ``consistency_peak`` (joint name to the largest |residual| over its limit,
    ``ArmLoop.consistency_peaks``) when ``[safety] consistency_monitor`` is on."""
    out = safety_outcome(loop.transitions())
    if desc.safety.consistency_monitor:
        out["consistency_peak"] = dict(zip(desc.names, loop.consistency_peaks()))
    return out


def safety_outcome(transitions: list[dict]) -> dict:
    """The supervisors' outcome of a run from its transitions (``ArmLoop.transitions()``):
    all of them, the first fault (the first transition for another reason than the soft
    start ending or a reset, or None), whether any joint reached ``safe_stop`` and how
    many times each joint was held."""
    faults = [t for t in transitions if t["reason"] not in ROUTINE]
    held: dict[str, int] = {}
    for t in transitions:
        if t["to"] == "holding":
            held[t["joint"]] = held.get(t["joint"], 0) + 1
    return {"transitions": transitions, "first_fault": faults[0] if faults else None,
            "safe_stop": any(t["to"] == "safe_stop" for t in transitions), "held": held}


def motor_current(desc: Description, joint: str, run: dict, seed: int = 0) -> np.ndarray:
    """The plant's ``[current_sensor]`` reading of motor joint ``joint`` in a
    :func:`simulate_joint` run: row k is the mean armature current over period k, ``(V_k -
    N k_t (θ_{k+1} - θ_k) / T) / R`` with the plant's gear ratio, torque constant and
    resistance (armature inductance neglected, as ``actuation/motor.rs``; over a period of
    constant voltage the mean back-EMF is the angle's increment), then the sensor's white
    noise (``numpy``'s generator seeded ``(seed, 1)``, apart from the encoder's), its step
    and its range. The last period's end angle is taken at its start velocity (the
    excitations end at rest)."""
    sensor = desc.plant.current_sensor
    if sensor is None:
        raise ValueError(f"joint {joint!r}: the plant has no current sensor ([plant.current_sensor] present = false)")
    j = desc.plant.joint(joint)
    if not j.is_motor:
        raise ValueError(f"joint {joint!r} is a muscle pair: the current sensor is on motor joints")
    period = desc.control.period
    angle = np.append(run["angle"], run["angle"][-1] + period * run["velocity"][-1])
    ke = j.gear_ratio * j.torque_constant
    current = (run["voltage_left"] - ke * np.diff(angle) / period) / j.resistance
    current = current + np.random.default_rng((seed, 1)).normal(0.0, sensor.noise_std, len(current))
    if sensor.resolution > 0:
        current = np.round(current / sensor.resolution) * sensor.resolution
    return np.clip(current, -sensor.range, sensor.range)
