//! Procedural, seeded surface texture for the floor and walls.
//!
//! Value noise (two octaves) mixed with a soft checkerboard, evaluated in world coordinates
//! on the surface, so the pattern is fixed to the world and the vehicle's own motion makes it
//! move in the image (and so produces events, as on a real drone). Octaves whose cells would
//! be smaller than about two pixels fade out (a cheap level of detail standing in for the
//! pixel's area integration), so distant surfaces do not alias into flicker. Deterministic:
//! the same seed and point give the same albedo. Not a general material system.
//!
//! [`albedo`] is the exact reference (f64, hashes every lattice corner). The background
//! renderer uses [`lattice`] instead: the same lattice values, hashed once into tables and
//! evaluated in f32, and [`fast_ln`] for the log intensity.

pub mod lattice;

/// Albedo range of textured surfaces (linear reflectance).
pub const ALBEDO_MIN: f64 = 0.08;
pub const ALBEDO_MAX: f64 = 0.6;

/// Cell sizes of the octaves and of the checkerboard, m.
pub const COARSE_CELL_M: f64 = 0.5;
pub const FINE_CELL_M: f64 = 0.12;
pub const CHECKER_M: f64 = 1.0;
/// Amplitudes of the octaves and of the checkerboard (in units of the albedo range).
pub const COARSE_AMP: f64 = 0.6;
pub const FINE_AMP: f64 = 0.4;
pub const CHECKER_AMP: f64 = 0.15;
/// Seed perturbation of the fine octave.
pub const FINE_SEED_XOR: u64 = 0xF1;

/// The lattice value at integer point `(ix, iy)`, in `[0, 1)`.
#[inline(always)]
pub fn hash2(seed: u64, ix: i64, iy: i64) -> f64 {
    let mut z = seed
        ^ (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// `x.floor()` without a libm call (exact for |x| < 2^52).
#[inline(always)]
fn floor_fast(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// Smooth value noise in `[0, 1]` with unit cells.
#[inline(always)]
fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (fx, fy) = (floor_fast(x), floor_fast(y));
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (x - fx, y - fy);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let a = hash2(seed, ix, iy);
    let b = hash2(seed, ix + 1, iy);
    let c = hash2(seed, ix, iy + 1);
    let d = hash2(seed, ix + 1, iy + 1);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Weight of an octave with cells of `cell_m` when one pixel covers `1/inv_footprint` metres.
#[inline(always)]
fn lod_weight(cell_m: f64, inv_footprint: f64) -> f64 {
    ((cell_m * inv_footprint - 2.0) * 0.5).clamp(0.0, 1.0)
}

/// Albedo of a textured surface at surface coordinates `(s, t)` (m), for a pixel footprint
/// of `footprint_m` metres on the surface.
#[inline]
pub fn albedo(seed: u64, s: f64, t: f64, footprint_m: f64) -> f64 {
    let inv_fp = 1.0 / footprint_m.max(1e-9);
    let w_coarse = lod_weight(COARSE_CELL_M, inv_fp);
    let w_fine = lod_weight(FINE_CELL_M, inv_fp);
    let w_check = lod_weight(CHECKER_M, inv_fp);
    let mut n = 0.5;
    if w_coarse > 0.0 {
        n += w_coarse
            * COARSE_AMP
            * (value_noise(seed, s * (1.0 / COARSE_CELL_M), t * (1.0 / COARSE_CELL_M)) - 0.5);
    }
    if w_fine > 0.0 {
        n += w_fine
            * FINE_AMP
            * (value_noise(seed ^ FINE_SEED_XOR, s * (1.0 / FINE_CELL_M), t * (1.0 / FINE_CELL_M)) - 0.5);
    }
    if w_check > 0.0 {
        let cs = floor_fast(s * (1.0 / CHECKER_M)) as i64 + floor_fast(t * (1.0 / CHECKER_M)) as i64;
        n += w_check * if cs & 1 == 0 { CHECKER_AMP } else { -CHECKER_AMP };
    }
    ALBEDO_MIN + (ALBEDO_MAX - ALBEDO_MIN) * n.clamp(0.0, 1.0)
}

/// Natural logarithm of a positive, finite, normal `x`, written so that loops over slices
/// vectorise (bit manipulation and one division, no libm call, no branch): `x = 2^e·m` with
/// `m ∈ [√½, √2)`, `ln m = 2·atanh(s)`, `s = (m−1)/(m+1)`, `|s| ≤ 0.1716`, by its series up
/// to `s⁷/7`. Truncation error ≤ 2·s⁹/9 ≤ 3e-8; with f32 rounding the result is within
/// [`FAST_LN_MAX_ERR`] + 2.4e-7·|ln x| (two f32 ulps of the result) of `x.ln()` for
/// `x ∈ [1e-30, 1e30]`, i.e. within 1e-6 for the albedo × shade values the renderer feeds it
/// (tested). Not for 0, subnormals, infinities or NaN.
#[inline(always)]
pub fn fast_ln(x: f32) -> f32 {
    let bits = x.to_bits();
    // Bias the exponent split by √2 so the mantissa lands in [√½, √2).
    let adj = bits.wrapping_sub(0x3F35_04F3); // bits of √½
    let e = (adj as i32) >> 23;
    let m = f32::from_bits(bits.wrapping_sub((e as u32) << 23));
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let poly = 2.0 + s2 * (2.0 / 3.0 + s2 * (2.0 / 5.0 + s2 * (2.0 / 7.0)));
    e as f32 * std::f32::consts::LN_2 + s * poly
}

/// Bound on `|fast_ln(x) − ln(x)|`, ln units (1/10 000 of a typical DVS threshold).
pub const FAST_LN_MAX_ERR: f32 = 5e-7;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_bounded_and_varied() {
        let mut lo = f64::MAX;
        let mut hi = f64::MIN;
        for i in 0..1000 {
            let (s, t) = (i as f64 * 0.037, i as f64 * -0.051);
            let a = albedo(7, s, t, 0.005);
            assert_eq!(a, albedo(7, s, t, 0.005));
            assert!((ALBEDO_MIN..=ALBEDO_MAX).contains(&a));
            lo = lo.min(a);
            hi = hi.max(a);
        }
        assert!(hi - lo > 0.2, "texture has contrast: {lo}..{hi}");
        assert_ne!(albedo(7, 0.3, 0.4, 0.005), albedo(8, 0.3, 0.4, 0.005), "seed matters");
    }

    #[test]
    fn fast_floor_matches_floor() {
        for x in [-2.5, -2.0, -1e-9, 0.0, 1e-9, 0.999, 1.0, 7.3, -1e12 - 0.5, 3e12 + 0.25] {
            assert_eq!(floor_fast(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn fast_ln_is_within_its_bound() {
        let mut worst: f64 = 0.0;
        let mut x = 1e-30f32;
        while x < 1e30 {
            for k in 0..64 {
                let v = x * (1.0 + k as f32 / 64.0);
                let exact = (v as f64).ln();
                let err = (fast_ln(v) as f64 - exact).abs() - 2.4e-7 * exact.abs();
                worst = worst.max(err);
            }
            x *= 2.0;
        }
        // The albedo × shade range the renderer feeds it, densely.
        for k in 0..=100_000 {
            let v = 0.01 + 0.99 * k as f32 / 100_000.0;
            worst = worst.max((fast_ln(v) as f64 - (v as f64).ln()).abs());
        }
        assert!(worst < FAST_LN_MAX_ERR as f64, "worst {worst}");
        assert_eq!(fast_ln(1.0), 0.0);
    }

    #[test]
    fn far_away_texture_fades_to_mean() {
        assert_eq!(albedo(3, 12.3, 4.5, 10.0), ALBEDO_MIN + (ALBEDO_MAX - ALBEDO_MIN) * 0.5);
    }
}
