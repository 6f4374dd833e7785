//! The wire format against byte vectors written out by hand from docs/runtime.md's table, a
//! bitwise CRC-32 written in `common/wire.rs` (checked on the standard check value), corruption of every
//! bit, and a fuzz run of the decoders.

mod common;

use common::wire::{command_bytes, crc32, measurement_bytes, Rng};
use pneumarm_rt::protocol::*;

#[test]
fn bitwise_crc_is_the_standard_one() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

#[test]
fn command_round_trips_through_the_hand_built_bytes() {
    let bytes = command_bytes();
    assert_eq!(bytes.len(), command_len(1));
    let c = decode_command(&bytes, 1).unwrap();
    assert_eq!(c.header, Header { joints: 1, flags: 0, sequence: 7, echo: 5, timestamp_ns: 100_000_000 });
    assert_eq!(c.voltages[0], [5.0, 2.5]);
    let mut buf = [0u8; MAX_MESSAGE];
    let len = encode_command(&c, &mut buf);
    assert_eq!(&buf[..len], &bytes[..]);
}

#[test]
fn measurement_round_trips_through_the_hand_built_bytes() {
    let bytes = measurement_bytes();
    assert_eq!(bytes.len(), measurement_len(2));
    let m = decode_measurement(&bytes, 2).unwrap();
    assert_eq!(m.header, Header { joints: 2, flags: FLAG_SAFE, sequence: 258, echo: 1, timestamp_ns: 1 });
    assert_eq!(&m.counts[..2], &[-3, 65536]);
    assert_eq!(m.pressures[0], [3e5, 3e5]);
    assert!(m.pressures[1][0].is_nan() && m.pressures[1][1] == 1.0);
    let mut buf = [0u8; MAX_MESSAGE];
    let len = encode_measurement(&m, &mut buf);
    assert_eq!(&buf[..len], &bytes[..]);
}

/// Any single flipped bit is caught: in the magic as bad magic, anywhere else by the CRC.
#[test]
fn every_single_bit_flip_is_refused() {
    for bytes in [command_bytes(), measurement_bytes()] {
        for at in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[at] ^= 1 << bit;
                let (c, m) = (decode_command(&b, 1), decode_measurement(&b, 2));
                let expect = if at < 4 { DecodeError::Magic } else { DecodeError::Checksum };
                let got = if bytes.len() == command_len(1) { c.unwrap_err() } else { m.unwrap_err() };
                assert_eq!(got, expect, "byte {at} bit {bit}");
            }
        }
    }
}

/// With a valid CRC, each header field that does not fit is named: version, kind, joint
/// count; a truncated or padded datagram is a length error.
#[test]
fn wrong_version_kind_joints_and_length_are_named() {
    let reseal = |mut b: Vec<u8>| {
        let n = b.len() - 4;
        let crc = crc32(&b[..n]);
        b[n..].copy_from_slice(&crc.to_le_bytes());
        b
    };
    let mut v2 = command_bytes();
    v2[4] = 2;
    assert_eq!(decode_command(&reseal(v2), 1), Err(DecodeError::Version(2)));
    assert_eq!(decode_measurement(&command_bytes(), 1), Err(DecodeError::Kind(1)));
    assert_eq!(decode_command(&command_bytes(), 2), Err(DecodeError::Joints(1)));
    let mut zero = command_bytes();
    zero[6] = 0;
    assert_eq!(decode_command(&reseal(zero), 1), Err(DecodeError::Joints(0)));
    assert_eq!(decode_command(&command_bytes()[..27], 1), Err(DecodeError::Length(27)));
    let mut long = command_bytes();
    long.splice(40..40, [0u8; 8]);
    assert_eq!(decode_command(&reseal(long), 1), Err(DecodeError::Length(52)));
    assert!(DecodeError::Version(2).to_string().contains("version 2"));
}

/// A million inputs, none panics: random lengths and bytes, and valid messages with random
/// bytes overwritten (so the deeper checks are reached). Every accepted one re-encodes to
/// exactly its bytes. (`fuzz/` holds the cargo-fuzz target of the same decoders.)
#[test]
fn a_million_fuzzed_datagrams_never_panic() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let valid = [command_bytes(), measurement_bytes()];
    let mut accepted = 0;
    for i in 0..1_000_000u32 {
        let mut b: Vec<u8> = if i % 2 == 0 {
            let len = (rng.next() % (MAX_MESSAGE as u64 + 16)) as usize;
            (0..len).map(|_| rng.next() as u8).collect()
        } else {
            let mut b = valid[(i / 2 % 2) as usize].clone();
            for _ in 0..1 + rng.next() % 3 {
                let at = (rng.next() % b.len() as u64) as usize;
                b[at] = rng.next() as u8;
            }
            b
        };
        if i % 7 == 0 && b.len() >= 4 {
            b[..4].copy_from_slice(&MAGIC);
        }
        for joints in 1..=2 {
            if let Ok(c) = decode_command(&b, joints) {
                let mut out = [0u8; MAX_MESSAGE];
                let len = encode_command(&c, &mut out);
                assert_eq!(&out[..len], &b[..]);
                accepted += 1;
            }
            if let Ok(m) = decode_measurement(&b, joints) {
                let mut out = [0u8; MAX_MESSAGE];
                let len = encode_measurement(&m, &mut out);
                assert_eq!(&out[..len], &b[..]);
                accepted += 1;
            }
        }
    }
    // Overwriting a byte with itself leaves a valid message now and then.
    assert!(accepted > 0);
}
