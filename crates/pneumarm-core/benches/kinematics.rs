//! Cost of forward kinematics (single pose, and a batch on one core) and of the closed-form
//! inverse kinematics with every branch; the structured batch kernel for the build's baseline
//! vectors and for AVX-512F. Thread CPU time (see `cpu_time.rs`). Run: `cargo bench -p pneumarm-core --bench kinematics`.

#[path = "cpu_time.rs"]
mod cpu_time;

use cpu_time::ThreadCpuTime;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pneumarm_core::kinematics::closed_form::Arm;
use pneumarm_core::kinematics::dh::modified_forward;
use std::hint::black_box;

fn configurations(n: usize) -> Vec<[f64; 6]> {
    (0..n).map(|k| core::array::from_fn(|i| ((k * 7 + i * 13) as f64 * 0.618).sin() * 3.0)).collect()
}

fn kinematics(c: &mut Criterion<ThreadCpuTime>) {
    let arm = Arm::paper(0.06, 0.30, 0.25).unwrap();
    let q = configurations(4096);
    let poses: Vec<_> = q.iter().map(|q| arm.forward(q)).collect();
    c.bench_function("forward", |b| b.iter(|| arm.forward(black_box(&q[17]))));
    // The same chain with one twist 1e-13 off Table 1's double (Arm::new accepts 1e-12): the
    // general plane rotations by cached (sin α, cos α) instead of the exact turns.
    let mut rows = *arm.rows();
    rows[1].alpha += 1e-13;
    let general = Arm::new(rows).unwrap();
    c.bench_function("forward_general_twists", |b| b.iter(|| general.forward(black_box(&q[17]))));
    c.bench_function("forward_generic_product", |b| b.iter(|| modified_forward(arm.rows(), black_box(&q[17]))));
    let mut g = c.benchmark_group("batch");
    g.throughput(Throughput::Elements(q.len() as u64));
    g.bench_function("forward_4096_one_core", |b| {
        b.iter(|| q.iter().map(|q| arm.forward(black_box(q)).p[0]).sum::<f64>())
    });
    let mut out = vec![[0.0; 16]; q.len()];
    g.bench_function("forward_batch_4096_baseline", |b| {
        b.iter(|| {
            arm.forward_batch(black_box(&q), &mut out);
            out[17][3]
        })
    });
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        g.bench_function("forward_batch_4096_avx512", |b| {
            b.iter(|| {
                // SAFETY: the CPU has AVX-512F, checked above.
                unsafe { forward_batch_avx512(&arm, black_box(&q), &mut out) };
                out[17][3]
            })
        });
    }
    g.bench_function("inverse_4096_all_branches", |b| {
        b.iter(|| poses.iter().map(|p| matches!(arm.inverse(black_box(p)), pneumarm_core::kinematics::closed_form::IkResult::Solutions { .. }) as usize).sum::<usize>())
    });
    g.finish();
}

/// The core's always-inlined batch kernel compiled for AVX-512F, as the Python binding
/// dispatches it on CPUs that have it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn forward_batch_avx512(arm: &Arm, q: &[[f64; 6]], out: &mut [[f64; 16]]) {
    arm.forward_batch(q, out)
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = kinematics
}
criterion_main!(benches);
