//! The wire format's test vectors, written out by hand from docs/runtime.md's table, and the
//! generator for the fuzz and stream tests: shared by `tests/protocol.rs` and `tests/serial.rs`.

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), bit by bit: independent of the
/// crate the protocol uses.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// A one-joint command: sequence 7, echo 5, 0.1 s, flags 0, voltages 5 V and 2.5 V.
pub fn command_bytes() -> Vec<u8> {
    let mut v = vec![
        b'P', b'N', b'A', b'R', 1, 1, 1, 0, // magic, version, kind (command), joints, flags
        7, 0, 0, 0, 5, 0, 0, 0, // sequence, echo
        0x00, 0xE1, 0xF5, 0x05, 0, 0, 0, 0, // 100_000_000 ns
        0, 0, 0, 0, 0, 0, 0x14, 0x40, // 5.0
        0, 0, 0, 0, 0, 0, 0x04, 0x40, // 2.5
    ];
    let crc = crc32(&v);
    v.extend_from_slice(&crc.to_le_bytes());
    v
}

/// A two-joint measurement: sequence 258, echo 1, 1 ns, the safe flag; counts -3 and
/// 65536, pressures 3e5 / 3e5 Pa and NaN / 1.0 Pa.
pub fn measurement_bytes() -> Vec<u8> {
    let mut v = vec![b'P', b'N', b'A', b'R', 1, 2, 2, 2, 2, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
    v.extend_from_slice(&[0xFD, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]); // -3
    v.extend_from_slice(&[0, 0, 0, 0, 0x80, 0x4F, 0x12, 0x41]); // 3e5 = 0x41124F8000000000
    v.extend_from_slice(&[0, 0, 0, 0, 0x80, 0x4F, 0x12, 0x41]);
    v.extend_from_slice(&[0, 0, 1, 0, 0, 0, 0, 0]); // 65536
    v.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0xF8, 0x7F]); // NaN (quiet)
    v.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0xF0, 0x3F]); // 1.0
    let crc = crc32(&v);
    v.extend_from_slice(&crc.to_le_bytes());
    v
}

/// xorshift64*, for the generated inputs.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
}
