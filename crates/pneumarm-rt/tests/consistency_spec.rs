//! The spec's `safety.consistency` and `safety.controlled_stop_time` (the supervisor's
//! model-consistency monitor and controlled stop, `[safety] consistency_*`,
//! `controlled_stop_time`): absent or 0, no supervisor has them (the committed fixture);
//! given, every joint's has them with its own input gain; a bad value is refused naming it.

use pneumarm_rt::spec::{ConsistencySpec, Spec};

fn fixture() -> Spec {
    Spec::parse(include_str!("data/arm6_npsmc.json")).expect("fixture parses")
}

fn monitor(n: usize) -> ConsistencySpec {
    // b = 0.001 (k + 1) rad/s² per unit for joint k; the pairs' valves 30 ms and 2 ms.
    ConsistencySpec {
        threshold: 0.5, persistence: 0.06, time_constant: 3.0, bandwidth: 50.0,
        input_gains: (0..n).map(|k| 1e-3 * (k + 1) as f64).collect(),
        input_lags: (0..n).map(|k| if k == 0 { 0.0 } else { 0.03 }).collect(),
        input_delays: (0..n).map(|k| if k == 0 { 0.0 } else { 0.002 }).collect(),
        stiffnesses: (0..n).map(|k| if k == 0 { 0.0 } else { 100.0 }).collect(),
        dampings: (0..n).map(|k| if k == 0 { 5.0 } else { 0.0 }).collect(),
    }
}

#[test]
fn without_them_no_supervisor_monitors_or_stops_under_control() {
    let arm = fixture().build().unwrap();
    assert!(arm.supervisors[..arm.n].iter().all(|s| s.consistency_monitor().is_none() && s.controlled_stop_periods() == 0));
}

#[test]
fn with_them_every_supervisor_has_its_own_limit_and_the_stop_periods() {
    let mut spec = fixture();
    let n = spec.joints.len();
    spec.safety.consistency = Some(monitor(n));
    spec.safety.controlled_stop_time = 0.25;
    let arm = spec.build().unwrap();
    // The fixture's base is a motor (±24 V), the others pairs (ΔP within ±3e5 Pa): the
    // limit is 0.5 · b · U, the persistence 60 periods at 1 ms, the stop 250 periods; the
    // supervisor's observer settles in round(10 / (50 · 1e-3)) = 200 periods.
    let units = [24.0, 3e5, 3e5, 3e5, 3e5, 3e5];
    for (k, s) in arm.supervisors[..arm.n].iter().enumerate() {
        let m = s.consistency_monitor().unwrap();
        let want = 0.5 * 1e-3 * (k + 1) as f64 * units[k];
        assert!((m.limit() - want).abs() <= 1e-9 * want, "joint {k}: {} against {want}", m.limit());
        assert_eq!((m.periods(), s.controlled_stop_periods(), m.settle_periods()), (60, 250, 200));
        assert_eq!(m.observer().input_delay(), if k == 0 { 0 } else { 2 });
    }
}

#[test]
fn bad_settings_are_refused_by_name() {
    let mut spec = fixture();
    let n = spec.joints.len();
    spec.safety.consistency = Some(ConsistencySpec { threshold: 0.0, ..monitor(n) });
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("safety (joint 0)") && e.contains("consistency_threshold"), "{e}");
    spec.safety.consistency = Some(monitor(n - 1));
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("input_gains"), "{e}");
    spec.safety.consistency = Some(ConsistencySpec { input_lags: vec![0.0; n - 1], ..monitor(n) });
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("input_lags"), "{e}");
    spec.safety.consistency = Some(ConsistencySpec { bandwidth: 2500.0, ..monitor(n) });
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("consistency_bandwidth"), "{e}");
    spec.safety.consistency = None;
    spec.safety.controlled_stop_time = -1.0;
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("controlled_stop_time"), "{e}");
}
