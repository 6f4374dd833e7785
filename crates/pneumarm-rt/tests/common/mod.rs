#![allow(dead_code)] // each test binary uses its part of these helpers
//! The fixture arm (the reference arm's six joints under NPSMC, written by
//! `pneumarm.runtime.spec` from `data/defaults.toml`; `tests/test_runtime.py` checks it is
//! still what the Python side writes) along a smooth joint-space reference made here.

pub mod wire;

use pneumarm_rt::rt::{LogItem, Record};
use pneumarm_rt::spec::{Arm, Spec};
use std::f64::consts::TAU;
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

/// Every joint moves `a (1 - cos ωt)` (0.15 rad, 0.5 Hz; the base 0.05 rad) for `periods`
/// cycles: from rest, with the analytic velocity and acceleration.
pub fn arm(periods: usize) -> Arm {
    arm_with(periods, |_| {})
}

/// [`arm`] with the spec changed by `edit` first.
pub fn arm_with(periods: usize, edit: impl FnOnce(&mut Spec)) -> Arm {
    let mut spec = Spec::parse(include_str!("../data/arm6_npsmc.json")).expect("fixture parses");
    edit(&mut spec);
    let w = TAU * 0.5;
    let n = spec.joints.len();
    spec.reference.clear();
    for k in 0..periods {
        let t = k as f64 * spec.period;
        for i in 0..n {
            let a = if i == 0 { 0.05 } else { 0.15 };
            spec.reference.extend_from_slice(&[a * (1.0 - (w * t).cos()), a * w * (w * t).sin(), a * w * w * (w * t).cos()]);
        }
    }
    spec.build().expect("fixture builds")
}

/// A log channel and a thread that keeps every cycle record it gets.
pub fn collector() -> (SyncSender<LogItem>, JoinHandle<(Vec<Record>, Vec<String>)>) {
    let (tx, rx) = sync_channel(1 << 14);
    let h = std::thread::spawn(move || {
        let (mut cycles, mut events) = (Vec::new(), Vec::new());
        for item in rx {
            match item {
                LogItem::Cycle(r) => cycles.push(r),
                LogItem::Event(e) => events.push(e.text),
            }
        }
        (cycles, events)
    });
    (tx, h)
}

/// Largest |measured - reference| per joint over the records, rad.
pub fn max_errors(records: &[Record], n: usize) -> Vec<f64> {
    (0..n).map(|i| records.iter().map(|r| (r.measured[i] - r.reference[i].position).abs()).fold(0.0, f64::max)).collect()
}

/// Root-mean-square of measured - reference per joint over the records, rad.
pub fn rms_errors(records: &[Record], n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| (records.iter().map(|r| (r.measured[i] - r.reference[i].position).powi(2)).sum::<f64>() / records.len() as f64).sqrt())
        .collect()
}
