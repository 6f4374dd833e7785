//! The spec's motor `current_sensor` (`[current_sensor]`): absent (the committed fixture), no
//! motor has one and the in-process backend reads NaN currents; given, the backend reads the
//! motor's mean armature current over the period just driven, worked out here from the true
//! angles as `(V - N k_t Δθ / T) / R` with the spec's own N, k_t and R; a bad value is refused
//! naming the joint and the field.

use pneumarm_core::sim::arm::JointPlant;
use pneumarm_rt::hal::{Hardware, Inputs, Outputs, SimIo};
use pneumarm_rt::spec::{CurrentSensorSpec, PlantSpec, Spec};

fn fixture() -> Spec {
    Spec::parse(include_str!("data/arm6_npsmc.json")).expect("fixture parses")
}

fn with_sensor(mut spec: Spec, sensor: CurrentSensorSpec) -> Spec {
    match &mut spec.plant[0] {
        PlantSpec::Motor { current_sensor, .. } => *current_sensor = Some(sensor),
        PlantSpec::Pma { .. } => panic!("the fixture's base is a motor"),
    }
    spec
}

/// Drives the base at `volts` for `periods` periods, the pairs at rest; the last reading and
/// the current worked out from the true angles of the last period.
fn drive(spec: &Spec, volts: f64, periods: usize) -> (Inputs, f64) {
    let arm = spec.build().unwrap();
    let PlantSpec::Motor { gear_ratio, torque_constant, resistance, .. } = spec.plant[0] else { unreachable!() };
    let mut io = SimIo::new(arm.plant, &arm.initial_angles, 5);
    io.configure().unwrap();
    io.activate().unwrap();
    let mut out = Outputs::default();
    out.voltages[0] = [volts, 0.0];
    let mut inputs = Inputs::default();
    let mut expected = f64::NAN;
    for _ in 0..periods {
        let before = io.true_angles()[0];
        io.write(0, &out).unwrap();
        let increment = io.true_angles()[0] - before;
        expected = (volts - gear_ratio * torque_constant * increment / spec.period) / resistance;
        io.read(0, &mut inputs).unwrap();
    }
    (inputs, expected)
}

#[test]
fn without_a_sensor_the_currents_read_nan() {
    let spec = fixture();
    let arm = spec.build().unwrap();
    assert!(matches!(arm.plant.joint(0), JointPlant::Motor(m) if m.current_sensor().is_none()));
    let (inputs, _) = drive(&spec, 6.0, 20);
    assert!(inputs.currents.iter().all(|c| c.is_nan()), "{:?}", inputs.currents);
}

#[test]
fn with_a_sensor_the_backend_reads_the_mean_current_of_the_last_period() {
    let spec = with_sensor(fixture(), CurrentSensorSpec { range: 20.0, noise_std: 0.0, resolution: 0.0 });
    for (volts, periods) in [(6.0, 1), (6.0, 200), (-12.0, 50)] {
        let (inputs, expected) = drive(&spec, volts, periods);
        assert!((inputs.currents[0] - expected).abs() < 1e-9, "{volts} V, {periods}: {} against {expected}", inputs.currents[0]);
        assert!(expected.abs() > 0.1, "the motor was driven");
        assert!(inputs.currents[1..spec.plant.len()].iter().all(|c| c.is_nan()), "pairs have no current");
    }
    // The range clamps: 24 V at stall is 24 / R A, past a 1 A range.
    let tight = with_sensor(fixture(), CurrentSensorSpec { range: 1.0, noise_std: 0.0, resolution: 0.0 });
    assert_eq!(drive(&tight, 24.0, 1).0.currents[0], 1.0);
    assert_eq!(drive(&tight, 0.0, 1).0.currents[0], 0.0);   // at rest, no voltage: none
}

#[test]
fn bad_sensor_values_are_refused_by_name() {
    for (sensor, field) in [
        (CurrentSensorSpec { range: 0.0, noise_std: 0.0, resolution: 0.0 }, "range"),
        (CurrentSensorSpec { range: 5.0, noise_std: 6.0, resolution: 0.0 }, "noise_std"),
        (CurrentSensorSpec { range: 5.0, noise_std: 0.0, resolution: f64::NAN }, "resolution"),
    ] {
        let e = with_sensor(fixture(), sensor).build().unwrap_err().to_string();
        assert!(e.contains("plant[0]") && e.contains(field), "{e}");
    }
    let text = include_str!("data/arm6_npsmc.json").replacen("\"kind\": \"motor\"", "\"kind\": \"motor\", \"current_sensor\": {\"range\": 5, \"gain\": 1}", 1);
    assert!(text.contains("\"gain\""), "the fixture spells its motor as expected");
    assert!(Spec::parse(&text).unwrap_err().to_string().contains("gain"));
}
