//! Cost of the safety supervisor per joint step: the supervisor alone (around a controller
//! that costs nothing), a LESO-NPSMC step alone, and the NPSMC behind its supervisor without
//! and with the model-consistency monitor (its own LESO with the valves' lag and delay), each
//! over 1000 periods of a moving measurement. `benchmarks/safety_supervisor.py` reads the
//! medians and writes BENCHMARKS.md's section. Run: `cargo bench -p pneumarm-core --bench safety`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad};
use pneumarm_core::actuation::muscle::MuscleParams;
use pneumarm_core::control::controller::{Controller, OutputLimits, Reference, Terms};
use pneumarm_core::control::npsmc::NpsmcParams;
use pneumarm_core::control::observer::LesoParams;
use pneumarm_core::safety::consistency::ConsistencyConfig;
use pneumarm_core::safety::supervisor::{ActuatorCommand, SafetyConfig, SupervisorParams};
use std::hint::black_box;

const T: f64 = 1e-3;
const STEPS: usize = 1000;

/// A controller that returns its reference's position and keeps no state: the supervisor's
/// own cost is what remains.
struct Passthrough(OutputLimits);

impl Controller for Passthrough {
    type State = ();
    fn initial_state(&self, _: f64) {}
    fn step(&self, _: &mut (), r: &Reference, _: f64) -> f64 {
        r.position
    }
    fn terms(&self, _: &()) -> Terms {
        Terms::default()
    }
    fn limits(&self) -> &OutputLimits {
        &self.0
    }
}

fn inputs() -> (Vec<Reference>, Vec<f64>) {
    let refs = (0..STEPS).map(|k| Reference { position: 0.3 * (k as f64 * T).sin(), velocity: 0.3 * (k as f64 * T).cos(), acceleration: 0.0 }).collect();
    let ys = (0..STEPS).map(|k| 0.3 * ((k as f64 - 5.0) * T).sin()).collect();
    (refs, ys)
}

fn bench(c: &mut Criterion) {
    let load = JointLoad::new(0.05, 1.0, 0.0, 0.3, 0.05).unwrap();
    let pair = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
    let sup = SupervisorParams::pma(&SafetyConfig::default(), &pair, (-1.2, 1.2), T).unwrap();
    let limits = OutputLimits::symmetric(3e5).unwrap();
    // The NPSMC of `benches/joint.rs`'s `npsmc_leso_step`, so the two figures compare.
    let leso = LesoParams::new(60.0, 2.0e-3, T).unwrap();
    let npsmc = NpsmcParams::new(400.0, 40.0, 8.0, 60.0, leso, limits).unwrap();
    // The elbow's shipped monitor: b the NPSMC's, the valves' 30 ms lag and 5 ms delay, a spring.
    let monitor = ConsistencyConfig { input_gain: 2.0e-3, threshold: 0.5, persistence: 0.06, time_constant: 3.0, bandwidth: 50.0,
                                      input_lag: 0.03, input_delay: 0.005, stiffness: 1000.0, damping: 0.0 };
    let monitored = sup.with_consistency_monitor(&monitor).unwrap();
    let (refs, ys) = inputs();
    let mut g = c.benchmark_group("safety");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.bench_function("supervisor_1000_steps", |b| {
        let pass = Passthrough(limits);
        b.iter(|| {
            let mut s = sup.initial_state([3e5, 3e5]);
            let mut last = ActuatorCommand::Voltage(0.0);
            for k in 0..STEPS {
                last = sup.step(&mut s, &pass, &mut (), &refs[k], black_box(ys[k]), k as f64 * T, false);
            }
            black_box(last)
        })
    });
    g.bench_function("npsmc_1000_steps", |b| {
        b.iter(|| {
            let mut cs = npsmc.initial_state(0.0);
            let mut last = 0.0;
            for k in 0..STEPS {
                last = npsmc.step(&mut cs, &refs[k], black_box(ys[k]));
            }
            black_box(last)
        })
    });
    for (name, sup) in [("supervised_npsmc_1000_steps", &sup), ("supervised_npsmc_monitor_1000_steps", &monitored)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut s = sup.initial_state([3e5, 3e5]);
                let mut cs = npsmc.initial_state(0.0);
                let mut last = ActuatorCommand::Voltage(0.0);
                for k in 0..STEPS {
                    last = sup.step(&mut s, &npsmc, &mut cs, &refs[k], black_box(ys[k]), k as f64 * T, false);
                }
                black_box(last)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
