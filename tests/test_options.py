"""The controller options beyond the paper (docs/options.md): the description's
``[controllers.options]``, what ``models`` builds from it, the bindings and the loop's preview.
The options' arithmetic is tested against the muscle, joint and valve models in the core
(``control/feedforward.rs``, ``valve_compensation.rs``, ``options.rs``)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pneumarm import models, plants, runtime
from pneumarm._core import ArmLoop, ArmPlant, JointController
from pneumarm.description import DescriptionError, apply_overrides

ALL = ["controllers.options.feedforward=true", "controllers.options.b0_schedule=true",
       "controllers.options.valve_preview=true"]


def test_every_option_is_off_by_default_and_then_nothing_changes(desc):
    o = desc.controllers.options
    assert (o.feedforward, o.b0_schedule, o.valve_preview, o.any) == (False, False, False, False)
    assert all(models.control_options(desc, k, n) is None for k in models.CONTROLLERS for n in desc.names)


@pytest.mark.parametrize("item, message", [
    ("controllers.options.lead_ratio=0.5", "lead_ratio = 0.5"),
    ("controllers.options.lead_ratio=21", "lead_ratio = 21"),
    ("controllers.options.friction_velocity=0", "friction_velocity = 0"),
    ("controllers.options.feedforward=1", "must be true or false"),
    ("controllers.options.preview=true", "preview"),
])
def test_bad_options_are_one_located_line(desc, item, message):
    with pytest.raises(DescriptionError) as e:
        apply_overrides(desc, [item])
    line = str(e.value)
    assert message in line and "controllers.options" in line and "\n" not in line


def test_the_command_line_refuses_a_bad_option_with_exit_2():
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "describe", "--set", "controllers.options.lead_ratio=50",
                        "--quiet"], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert "lead_ratio" in p.stderr and "20" in p.stderr


def test_options_reach_the_lesos_of_muscle_pairs_only(desc):
    on = apply_overrides(desc, ALL)
    pma = next(j.name for j in on.model.joints if not j.is_motor)
    motor = next(j.name for j in on.model.joints if j.is_motor)
    args = models.control_options(on, "npsmc", pma)
    valve = on.model.joint(pma).left.valve
    assert args["feedforward"] and args["b0_schedule"] and args["lead_ratio"] == 1.0
    assert args["valve_time_constant"] == valve.time_constant and args["valve_transport_delay"] == valve.transport_delay
    for kind in ("npsmc", "adrc"):
        assert models.controller(on, kind, pma).preview_samples == round(valve.transport_delay / on.control.period)
        assert models.controller(on, kind, motor).preview_samples == 0
    for kind in ("pid", "psmc"):
        assert models.control_options(on, kind, pma) is None
    with pytest.raises(ValueError, match="LESO-based"):
        models.controller(on, "pid", pma).with_options(feedforward=False)
    with pytest.raises(ValueError, match="invalid feedforward"):
        models.controller(on, "npsmc", pma).with_options(feedforward=True)


def test_the_runtime_refuses_options_it_does_not_carry(desc):
    on = apply_overrides(desc, ["controllers.options.b0_schedule=true"])
    with pytest.raises(DescriptionError, match=r"\[controllers.options\] b0_schedule"):
        runtime.joint_spec(on, "npsmc", coupled=True)


def test_the_loop_previews_the_reference_by_the_valve_delay(desc):
    """With preview only (lead ratio 1), the loop's controller gets the reference n = T_d / T
    samples ahead: its commands are exactly those of the plain controller given the reference
    shifted by hand (held at the end); the logged reference, and so the errors, stay the
    present one."""
    joint = next(j.name for j in desc.model.joints if not j.is_motor)
    plain = models.controller(desc, "npsmc", joint)
    previewed = plain.with_options(valve_time_constant=0.03, valve_transport_delay=0.005, lead_ratio=1.0)
    n = previewed.preview_samples
    assert n == 5
    t = np.arange(3000) * desc.control.period
    ref = np.stack([0.2 * np.sin(2 * t), 0.4 * np.cos(2 * t), -0.8 * np.sin(2 * t)], axis=1)
    shifted = np.concatenate([ref[n:], np.repeat(ref[-1:], n, axis=0)])

    def run(controller, reference):
        loop = ArmLoop(ArmPlant([models.joint_plant(desc, joint)]), [controller], [models.supervisor(desc, joint)],
                       np.ascontiguousarray(reference[:, None, :]), [0.0], 3, names=[joint])
        loop.run_decoupled(np.zeros((len(reference), 1)))
        return loop.results()

    a, b = run(previewed, ref), run(plain, shifted)
    np.testing.assert_array_equal(a["command"], b["command"])
    np.testing.assert_array_equal(a["reference"][:, 0], ref[:, 0])
    assert np.abs(a["command"]).max() > 0


def test_feedforward_lowers_the_disturbance_the_leso_must_carry(desc):
    """On the decoupled plant (Eq. 2 of the model's own joints), the feed-forward takes
    gravity, the pair's spring and the reference's acceleration off the LESO: its F̂ along the
    tracking path shrinks, for NPSMC and ADRC alike."""
    from pneumarm.experiments.evaluate import reference
    ref = reference(desc, "default").reference
    on = apply_overrides(desc, ["controllers.options.feedforward=true"])
    for kind in ("npsmc", "adrc"):
        plain = plants.simulate(desc, "decoupled", kind, ref, progress=False)
        ff = plants.simulate(on, "decoupled", kind, ref, progress=False)
        assert plain["stable"] and ff["stable"]
        pma = [i for i, j in enumerate(desc.model.joints) if not j.is_motor]
        d_plain = np.abs(plain["disturbance"][:, pma]).mean()
        d_ff = np.abs(ff["disturbance"][:, pma]).mean()
        assert d_ff < 0.5 * d_plain, (kind, d_plain, d_ff)
