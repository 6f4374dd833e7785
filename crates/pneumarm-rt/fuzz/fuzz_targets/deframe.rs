//! cargo-fuzz target of the serial line's deframer: `cargo +nightly fuzz run deframe` from
//! `crates/pneumarm-rt/fuzz`. No byte stream may panic; every frame decodes to at most the
//! longest encoding and goes through the protocol's decoders without panicking either.
//! (`tests/serial.rs` runs a million generated streams on stable in the test suite.)

#![no_main]
use libfuzzer_sys::fuzz_target;
use pneumarm_rt::protocol::{decode_command, decode_measurement};
use pneumarm_rt::serial::{Deframer, MAX_ENCODED};

fuzz_target!(|data: &[u8]| {
    let mut d = Deframer::default();
    let mut out = [0u8; MAX_ENCODED];
    for &b in data {
        if let Some(n) = d.push(b, &mut out) {
            assert!(n <= MAX_ENCODED);
            let _ = decode_command(&out[..n], 1);
            let _ = decode_measurement(&out[..n], 1);
        }
    }
});
