//! The photoreceptor low-pass gain per sample, `1 − exp(−k·clamp(e^L, 0.05, 1))`, computed
//! with straight-line f32 arithmetic so that the DVS kernel's loop over a span vectorises
//! (a table would need a gather, which SSE2 does not have).
//!
//! `k = 2π·f_c·dt` is the sample interval over the time constant at full intensity; `L` is
//! the pixel's log intensity. Both exponentials are `2^y` with a degree-4 minimax
//! polynomial (relative error 2.6e-6), evaluated in Estrin's form: the kernel is bound by
//! the latency of this chain, so a short one matters more than the last digit. f32 is
//! enough: the gain multiplies a difference of log intensities that are f32 already, and the
//! result is within 4e-6 of the exact formula (tested against f64 over the whole input range
//! and several `dt`), against the 1e-5 the table it replaces had.

/// ln 0.05: below it the cutoff stays at 5 % of nominal (v2e's floor).
const LN_MIN_INTENSITY: f32 = -2.995_732_3;
const LOG2_E: f32 = std::f32::consts::LOG2_E;
/// 1.5·2²³: adding it to |y| < 2²² leaves round(y) in the low mantissa bits.
const ROUND_MAGIC: f32 = 12_582_912.0;
/// Exponents below this give a result < 1e-30, which is 0 for every use here; clamping keeps
/// the scale factor a normal float (denormals are slow).
const EXP2_MIN: f32 = -100.0;
/// Minimax fit of 2^f on |f| ≤ ½ (max relative error 2.6e-6).
const P0: f32 = 0.999_999_3;
const P1: f32 = 0.693_121_8;
const P2: f32 = 0.240_247_45;
const P3: f32 = 0.055_917_86;
const P4: f32 = 0.009_570_102;

/// 2^y for −100 ≤ y ≤ 0 (outside that range the result is meaningless). Branch-free.
#[inline(always)]
pub(crate) fn exp2_core(y: f32) -> f32 {
    let t = y + ROUND_MAGIC;
    let n = t - ROUND_MAGIC;
    let f = y - n;
    let f2 = f * f;
    let p = (P0 + P1 * f) + f2 * ((P2 + P3 * f) + P4 * f2);
    // 2^n from n's two's-complement bits (t's low mantissa bits hold n + 0x40_0000).
    let scale = f32::from_bits(t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits()).wrapping_add(127) << 23);
    p * scale
}

/// The low-pass gain of one sample for log intensity `log_i` when the full-intensity
/// `dt/τ` is `k` (≥ 0): `1 − exp(−k·clamp(e^L, 0.05, 1))`.
#[inline(always)]
pub(crate) fn lowpass_gain(log_i: f32, k: f32) -> f32 {
    let l = if log_i < LN_MIN_INTENSITY { LN_MIN_INTENSITY } else { log_i };
    let l = if l > 0.0 { 0.0 } else { l };
    let y = (-k * LOG2_E) * exp2_core(l * LOG2_E);
    let y = if y < EXP2_MIN { EXP2_MIN } else { y };
    1.0 - exp2_core(y)
}

/// `1 − exp(−k)` for `k ≥ 0`, the gain of a constant low-pass over `k` time constants, by the
/// same polynomial.
#[inline(always)]
pub(crate) fn constant_gain(k: f32) -> f32 {
    let y = -k * LOG2_E;
    1.0 - exp2_core(if y < EXP2_MIN { EXP2_MIN } else { y })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp2_is_accurate_over_its_range() {
        let mut worst = 0.0f64;
        for j in 0..=1_000_000 {
            let y = -100.0 + j as f64 * 1e-4;
            let got = exp2_core(y as f32) as f64;
            let want = (y as f32 as f64).exp2();
            worst = worst.max((got / want - 1.0).abs());
        }
        assert!(worst < 2.8e-6, "worst relative error {worst}");
        assert!((exp2_core(0.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn gain_matches_the_exact_formula_for_all_intensities_and_intervals() {
        for dt_us in [1u64, 7, 50, 333, 500, 1000, 2000, 5000, 20_000, 1_000_000, 1_000_000_000] {
            for cutoff_hz in [30.0f64, 300.0, 3000.0] {
                let k = std::f64::consts::TAU * cutoff_hz * dt_us as f64 * 1e-6;
                let mut worst = 0.0f64;
                for j in 0..=20_000 {
                    let l = -12.0 + j as f64 * 1e-3; // −12 … 8: far beyond both clamps
                    let want = 1.0 - (-k * l.exp().clamp(0.05, 1.0)).exp();
                    let got = lowpass_gain(l as f32, k as f32) as f64;
                    worst = worst.max((got - want).abs());
                }
                assert!(worst < 4e-6, "dt {dt_us} µs, f_c {cutoff_hz} Hz: |error| {worst}");
            }
        }
        assert!(lowpass_gain(-1.0, 0.0).abs() < 1e-6, "no time, (almost) no change");
        for k in [0.0f64, 1e-4, 0.01, 0.3, 1.0, 5.0, 80.0, 1e4] {
            let want = 1.0 - (-k).exp();
            assert!((constant_gain(k as f32) as f64 - want).abs() < 4e-6, "k {k}");
        }
    }
}
