//! What the control options (feed-forward, b0 scheduling, valve compensation; control/options.rs)
//! add to one NPSMC step on a PMA joint: the same controller and moving reference without and
//! with each option. Thread CPU time (see `cpu_time.rs`), as the joint bench whose step it
//! extends. Run: `cargo bench -p pneumarm-core --bench options`.

#[path = "cpu_time.rs"]
mod cpu_time;

use cpu_time::ThreadCpuTime;
use criterion::{criterion_group, criterion_main, Criterion};
use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad};
use pneumarm_core::actuation::muscle::MuscleParams;
use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
use pneumarm_core::control::feedforward::PairModel;
use pneumarm_core::control::npsmc::NpsmcParams;
use pneumarm_core::control::observer::LesoParams;
use pneumarm_core::control::options::ControlOptions;
use pneumarm_core::control::valve_compensation::ValveCompensation;
use std::hint::black_box;

fn steps(c: &mut Criterion<ThreadCpuTime>) {
    let load = JointLoad::new(0.054, 2.45, 0.0, 0.3, 0.05).unwrap();
    let joint = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3.0e5, 6.0e5, load).unwrap();
    let model = PairModel::new(joint, 0.01).unwrap();
    let valve = ValveCompensation::new(0.03, 0.005, 3.0, 1e-3).unwrap();
    let leso = LesoParams::new(400.0, 2.0e-3, 1e-3).unwrap().with_input_model(0.03, 0.005).unwrap()
        .with_spring_compensation(1.0e5).unwrap();
    let base = NpsmcParams::new(1259.0, 107.0, 22.0, 10.7, leso, OutputLimits::symmetric(3.0e5).unwrap()).unwrap();
    let variants = [
        ("none", ControlOptions::NONE),
        ("feedforward", ControlOptions::new(Some(model), true, false, None, 0.03, 1e-3).unwrap()),
        ("b0_schedule", ControlOptions::new(Some(model), false, true, None, 0.03, 1e-3).unwrap()),
        ("valve_preview", ControlOptions::new(None, false, false, Some(valve), 0.03, 1e-3).unwrap()),
        ("all", ControlOptions::new(Some(model), true, true, Some(valve), 0.03, 1e-3).unwrap()),
    ];
    let mut group = c.benchmark_group("npsmc_options");
    for (name, options) in variants {
        let ctrl = base.with_options(options);
        let mut s = ctrl.initial_state(0.0);
        let mut k = 0u32;
        group.bench_function(name, |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let t = (k % 4000) as f64 * 1e-3;
                let r = Reference { position: 0.3 * t, velocity: 0.3, acceleration: 0.1 };
                black_box(ctrl.step(&mut s, black_box(&r), black_box(0.3 * t - 1e-3)))
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = steps
}
criterion_main!(benches);
