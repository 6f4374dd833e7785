//! A polynomial `exp` for the controller's muscle model (feed-forward and b0 scheduling).
//!
//! Eq. 1's `exp(μ ε)` is evaluated twice per model query (both muscles of the pair), and
//! libm's `exp` (a rational approximation with a division and branches on its argument)
//! costs more than the rest of the inversion. Here, for `|x| <=` [`POLY_LIMIT`]:
//! - `x = k ln 2 + r`, `|r| <= ln 2 / 2`, with `k` rounded by adding `1.5·2⁵²` and
//!   `ln 2 = LN2_HI + LN2_LO` split as in fdlibm (`LN2_HI` has 32 significant bits, so
//!   `k LN2_HI` is exact for `|k| < 2¹¹`);
//! - `e^r` as its Taylor polynomial to `r¹³` (Estrin's scheme, for a short dependency chain):
//!   the truncation error is below `(ln 2 / 2)¹⁴ / 14! < 5e-18`, so rounding dominates and
//!   the relative error against the exact value is a few ulp (the tests check 1e-15 against
//!   libm);
//! - `2ᵏ` built from its exponent bits (`k` in `[-1022, 1022]` for `|x| <= 708`), taken from
//!   the rounded `x log2 e + 1.5·2⁵²` itself (its low mantissa bits are `k`): no float-to-integer
//!   conversion, so that [`exp_pair`] computes both sides of a muscle pair in one vector.
//!
//! Beyond `±POLY_LIMIT` (subnormal or overflowing results, NaN, infinities) it falls back to
//! libm's `exp`.

/// The largest `|x|` the polynomial path takes: `e^±708` and `2ᵏ` are normal doubles.
pub const POLY_LIMIT: f64 = 708.0;

/// `ln 2` to 32 significant bits (fdlibm's `ln2_hi`).
const LN2_HI: f64 = 6.931_471_803_691_238_2e-1;
/// The rest of `ln 2` (fdlibm's `ln2_lo`).
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// `1.5·2⁵²`: adding it rounds to an integer.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// `1/n!` for `n = 0..=13`.
const INVERSE_FACTORIAL: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];

/// `e^x`: the polynomial path within `±POLY_LIMIT`, libm beyond.
#[inline]
pub fn exp(x: f64) -> f64 {
    if !(x.abs() <= POLY_LIMIT) {
        return libm::exp(x);
    }
    exp_poly(x)
}

/// [`exp`] of both lanes, equal to it bit for bit: the polynomial on both at once (a loop the
/// compiler vectorises), then libm for a lane beyond `±POLY_LIMIT`, if any.
#[inline(always)]
pub fn exp_pair(x: [f64; 2]) -> [f64; 2] {
    let mut y = [exp_poly(x[0]), exp_poly(x[1])];
    for l in 0..2 {
        if !(x[l].abs() <= POLY_LIMIT) {
            y[l] = libm::exp(x[l]);
        }
    }
    y
}

/// The polynomial path, for `|x| <= POLY_LIMIT` (garbage beyond: callers check).
#[inline(always)]
fn exp_poly(x: f64) -> f64 {
    let shifted = x * core::f64::consts::LOG2_E + ROUNDER;
    let k = shifted - ROUNDER;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let c = &INVERSE_FACTORIAL;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let pair = |i: usize| c[i] + r * c[i + 1];
    let low = (pair(0) + r2 * pair(2)) + r4 * (pair(4) + r2 * pair(6));
    let high = (pair(8) + r2 * pair(10)) + r4 * pair(12);
    let p = low + r8 * high;
    // The low 12 bits of `shifted`'s bits are those of `k` (two's complement), the rest of the
    // mantissa and the exponent drop out of the shift.
    p * f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Within 1e-15 relative of libm's `exp` (itself within 1 ulp of the exact value) over the
    /// muscle model's range (`μ ε` in about `[-10, 0]`), around the reduction's `k ln 2`
    /// boundaries, and across the whole polynomial range.
    #[test]
    fn matches_libm_to_1e15_relative() {
        let mut seed = 7u64;
        let mut worst: f64 = 0.0;
        let mut check = |x: f64| {
            let (got, want) = (exp(x), libm::exp(x));
            worst = worst.max(((got - want) / want).abs());
        };
        for _ in 0..100_000 {
            check(-12.0 + 13.0 * uniform(&mut seed));
            check(-POLY_LIMIT + 2.0 * POLY_LIMIT * uniform(&mut seed));
        }
        for k in -1000..=1000 {
            let x = k as f64 * core::f64::consts::LN_2 * 0.5;
            for d in [-1e-12, 0.0, 1e-12] {
                check(x + d);
            }
        }
        for x in [0.0, -0.0, 1.0, -1.0, POLY_LIMIT, -POLY_LIMIT, 1e-300, -1e-300] {
            check(x);
        }
        assert!(worst < 1e-15, "worst relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
    }

    /// The pair equals the scalar path lane by lane, bit for bit: over the model's range,
    /// the reduction's `k ln 2` boundaries, the extreme `k` of the polynomial range, and with
    /// one lane beyond it (libm's) beside one within.
    #[test]
    fn pair_equals_the_scalar_path_bit_for_bit() {
        let mut seed = 3u64;
        let mut xs: Vec<f64> = (0..20_000).map(|_| -POLY_LIMIT + 2.0 * POLY_LIMIT * uniform(&mut seed)).collect();
        xs.extend((-1000..=1000).map(|k| k as f64 * core::f64::consts::LN_2 * 0.5));
        xs.extend([0.0, -0.0, POLY_LIMIT, -POLY_LIMIT, 709.0, -720.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
        for w in xs.windows(2) {
            let y = exp_pair([w[0], w[1]]);
            for l in 0..2 {
                assert!(y[l].to_bits() == exp(w[l]).to_bits() || (y[l].is_nan() && w[l].is_nan()), "{}", w[l]);
            }
        }
    }

    /// Beyond the polynomial's range the result is libm's, bit for bit: subnormals, overflow
    /// to infinity, 0 at -infinity, NaN for NaN.
    #[test]
    fn falls_back_to_libm_beyond_the_range() {
        for x in [708.5, 709.7, 710.0, -708.5, -740.0, -745.2, -800.0, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(exp(x).to_bits(), libm::exp(x).to_bits(), "{x}");
        }
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(1000.0), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
    }
}
