//! What the unit tests' property tests share (test builds only).

use proptest::prelude::*;

/// A sensor's reading as a fault may deliver it, for the property tests that every output
/// stays finite and in range: within `plausible` 4 times in 9, else (1 in 9 each) NaN, +∞,
/// -∞, any `f64` at all (huge jumps), or `stuck` (a value that repeats).
pub(crate) fn hostile_reading(plausible: core::ops::Range<f64>, stuck: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => plausible,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => prop::num::f64::ANY,
        1 => Just(stuck),
    ]
}
