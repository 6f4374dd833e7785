//! Cost of one controller step and of one closed-loop period on a single PMA joint.
//! Thread CPU time (see `cpu_time.rs`). Run: `cargo bench -p pneumarm-core --bench joint`.

#[path = "cpu_time.rs"]
mod cpu_time;

use cpu_time::ThreadCpuTime;
use criterion::{criterion_group, criterion_main, Criterion};
use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
use pneumarm_core::actuation::encoder::EncoderParams;
use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad};
use pneumarm_core::actuation::muscle::MuscleParams;
use pneumarm_core::control::npsmc::NpsmcParams;
use pneumarm_core::control::observer::LesoParams;
use pneumarm_core::control::pid::PidParams;
use pneumarm_core::sim::plant::{run_closed_loop, PmaJointPlant};
use pneumarm_core::actuation::valve::ValveParams;
use std::hint::black_box;

fn npsmc() -> NpsmcParams {
    let leso = LesoParams::new(60.0, 2.0e-3, 1e-3).unwrap();
    NpsmcParams::new(400.0, 40.0, 8.0, 60.0, leso, OutputLimits::symmetric(3.0e5).unwrap()).unwrap()
}

fn plant(substeps: u32) -> PmaJointPlant {
    let load = JointLoad::new(0.054, 2.45, 0.0, 0.3, 0.05).unwrap();
    let joint = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3.0e5, 6.0e5, load).unwrap();
    let valve = ValveParams::new(6.0e5, 10.0, 0.03, 0.005).unwrap();
    PmaJointPlant::new(joint, valve, EncoderParams::new(10_000, 1e-5).unwrap(), 1e-3, substeps).unwrap()
}

fn controller_step(c: &mut Criterion<ThreadCpuTime>) {
    let ctrl = npsmc();
    let mut s = ctrl.initial_state(0.0);
    let mut k = 0u32;
    c.bench_function("npsmc_leso_step", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let y = 0.2 * ((k % 1000) as f64 * 1e-3);
            black_box(ctrl.step(&mut s, black_box(&Reference::hold(0.25)), black_box(y)))
        })
    });
    let pid = PidParams::new(2.0e5, 1.0e5, 2.0e4, 2e-3, 1e-3, OutputLimits::symmetric(3.0e5).unwrap()).unwrap();
    let mut ps = pid.initial_state(0.0);
    c.bench_function("pid_step", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let y = 0.2 * ((k % 1000) as f64 * 1e-3);
            black_box(pid.step(&mut ps, black_box(&Reference::hold(0.25)), black_box(y)))
        })
    });
}

fn closed_loop(c: &mut Criterion<ThreadCpuTime>) {
    let ctrl = npsmc();
    for substeps in [1u32, 4] {
        let p = plant(substeps);
        c.bench_function(&format!("closed_loop_1000_periods_substeps_{substeps}"), |b| {
            b.iter(|| {
                let mut ps = p.initial_state(0.0, 7);
                let mut cs = ctrl.initial_state(0.0);
                let mut last = 0.0;
                run_closed_loop(&p, &mut ps, &ctrl, &mut cs, 1000, |_| Reference::hold(0.25), |_| 0.0, |s| last = s.command);
                black_box(last)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = controller_step, closed_loop
}
criterion_main!(benches);
