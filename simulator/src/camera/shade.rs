//! Shading of the gates' tube as a log intensity, cheap enough for the vectorised hit loop.
//!
//! The renderer needs `ln(albedo·(ambient + diffuse·max(n·l, 0)))` for every tube pixel of
//! every render. A table lookup is a gather, which keeps the hit loop from vectorising, so
//! the logarithm is computed instead with straight-line f32 arithmetic ([`ln_f32`]: exponent
//! from the bits, `2·atanh` series on the mantissa, within 2e-7 of `f32::ln`), branch-free.
//! (A degree-12 polynomial in `n·l` fitted per lighting was tried: no division, but more
//! operations, and measured slower.) Not a general shading model: constant lighting,
//! Lambertian tube only.

use super::scene::Lighting;

/// `ln(albedo·(ambient + diffuse·max(cos, 0)))` of the gates for one lighting.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GateShade {
    /// albedo·ambient and albedo·diffuse, linear (f32: the result is an f32 log intensity).
    ambient: f32,
    diffuse: f32,
}

impl GateShade {
    pub fn new(lt: &Lighting) -> Self {
        GateShade {
            ambient: (lt.gate_albedo * lt.ambient) as f32,
            diffuse: (lt.gate_albedo * lt.diffuse) as f32,
        }
    }

    /// The exact value, through `f64` and `f32::ln` (the reference of the tests).
    pub fn exact(lt: &Lighting, cos: f64) -> f32 {
        ((lt.gate_albedo * (lt.ambient + lt.diffuse * cos.max(0.0))) as f32).ln()
    }

    /// Log intensity for the shading cosine `cos = n·l` (branch-free; vectorises).
    #[inline(always)]
    pub fn log_i(&self, cos: f32) -> f32 {
        ln_f32(self.ambient + self.diffuse * cos.max(0.0))
    }

    /// [`Self::log_i`] over a block.
    #[inline(always)]
    pub fn log_i_block<const N: usize>(&self, cos: &[f32; N], out: &mut [f32; N]) {
        for i in 0..N {
            out[i] = self.log_i(cos[i]);
        }
    }
}

/// Natural logarithm of `x`, within 2e-7 absolute of `f32::ln` for normal `x` in
/// `[1e-30, 1e30]`; `-∞` for `x` below `f32::MIN_POSITIVE` (zero intensity). Branch-free
/// straight-line code, so that loops calling it vectorise.
#[inline(always)]
pub fn ln_f32(x: f32) -> f32 {
    // x = 2^k·m with m in [√½, √2): subtracting the bits of √½ moves the mantissa range.
    const SQRT_HALF_BITS: u32 = 0x3f35_04f3;
    let ix = x.to_bits().wrapping_sub(SQRT_HALF_BITS);
    let k = ((ix as i32) >> 23) as f32;
    let m = f32::from_bits((ix & 0x007f_ffff).wrapping_add(SQRT_HALF_BITS));
    // ln m = 2·atanh(s), s = (m − 1)/(m + 1) ∈ [−0.172, 0.172]: the first omitted term,
    // 2s⁹/9, is below 3e-8.
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    let series = s * (2.0 + z * (2.0 / 3.0 + z * (2.0 / 5.0 + z * (2.0 / 7.0))));
    let ln = k * std::f32::consts::LN_2 + series;
    if x >= f32::MIN_POSITIVE { ln } else { f32::NEG_INFINITY }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shading_matches_the_exact_logarithm() {
        let lt = Lighting::default();
        let shade = GateShade::new(&lt);
        let mut worst: f64 = 0.0;
        // cos = n·l of unit vectors: ≤ 1, negative values shade as 0.
        for k in -100..=10_000 {
            let cos = k as f64 / 10_000.0;
            let err = (shade.log_i(cos as f32) - GateShade::exact(&lt, cos)).abs() as f64;
            worst = worst.max(err);
        }
        // ln_f32 error plus the f32 rounding of albedo·(ambient + diffuse·cos).
        assert!(worst < 4e-7, "worst error {worst}");
    }

    #[test]
    fn several_lightings_are_shaded_within_the_bound() {
        for (ambient, diffuse) in [(0.35, 0.65), (0.1, 0.9), (0.02, 0.98), (0.8, 0.2), (0.5, 0.0)] {
            let lt = Lighting { ambient, diffuse, ..Lighting::default() };
            let shade = GateShade::new(&lt);
            for k in -100..=10_000 {
                let cos = k as f64 / 10_000.0;
                let err = (shade.log_i(cos as f32) - GateShade::exact(&lt, cos)).abs();
                assert!(err < 4e-7, "{ambient}/{diffuse}: {cos}: {err}");
            }
        }
    }

    #[test]
    fn ln_f32_over_many_binades_and_zero() {
        let mut x = 1e-30f32;
        while x < 1e30 {
            // f32 rounding of the result (|ln x| up to 69) on top of the 2e-7.
            let bound = 2e-7 + 1.2e-7 * x.ln().abs();
            assert!((ln_f32(x) - x.ln()).abs() <= bound, "{x}: {} vs {}", ln_f32(x), x.ln());
            x *= 1.000_37;
        }
        // Where the gates' intensities lie.
        for x in [0.3325f32, 0.5, std::f32::consts::FRAC_1_SQRT_2, 0.95, 1.0, std::f32::consts::SQRT_2] {
            assert!((ln_f32(x) - x.ln()).abs() < 2e-7, "{x}: {} vs {}", ln_f32(x), x.ln());
        }
        assert_eq!(ln_f32(0.0), f32::NEG_INFINITY);
    }

    #[test]
    fn dark_ambient_gives_zero_intensity_where_unlit() {
        let lt = Lighting { ambient: 0.0, diffuse: 1.0, ..Lighting::default() };
        let shade = GateShade::new(&lt);
        assert_eq!(shade.log_i(-0.3), GateShade::exact(&lt, -0.3));
        assert_eq!(shade.log_i(-0.3), f32::NEG_INFINITY);
        assert!((shade.log_i(0.3) - GateShade::exact(&lt, 0.3)).abs() < 2e-7);
    }
}
