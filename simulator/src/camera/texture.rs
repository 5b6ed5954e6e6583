//! Procedural, seeded surface texture for the floor and walls.
//!
//! Value noise (two octaves) mixed with a soft checkerboard, evaluated in world coordinates
//! on the surface, so the pattern is fixed to the world and the vehicle's own motion makes it
//! move in the image (and so produces events, as on a real drone). Octaves whose cells would
//! be smaller than about two pixels fade out (a cheap level of detail standing in for the
//! pixel's area integration), so distant surfaces do not alias into flicker. Deterministic:
//! the same seed and point give the same albedo. Not a general material system.

/// Albedo range of textured surfaces (linear reflectance).
pub const ALBEDO_MIN: f64 = 0.08;
pub const ALBEDO_MAX: f64 = 0.6;

/// Cell sizes of the octaves and of the checkerboard, m.
const COARSE_CELL_M: f64 = 0.5;
const FINE_CELL_M: f64 = 0.12;
const CHECKER_M: f64 = 1.0;

#[inline(always)]
fn hash2(seed: u64, ix: i64, iy: i64) -> f64 {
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
        n += w_coarse * 0.6 * (value_noise(seed, s * (1.0 / COARSE_CELL_M), t * (1.0 / COARSE_CELL_M)) - 0.5);
    }
    if w_fine > 0.0 {
        n +=
            w_fine * 0.4 * (value_noise(seed ^ 0xF1, s * (1.0 / FINE_CELL_M), t * (1.0 / FINE_CELL_M)) - 0.5);
    }
    if w_check > 0.0 {
        let cs = floor_fast(s * (1.0 / CHECKER_M)) as i64 + floor_fast(t * (1.0 / CHECKER_M)) as i64;
        n += w_check * if cs & 1 == 0 { 0.15 } else { -0.15 };
    }
    ALBEDO_MIN + (ALBEDO_MAX - ALBEDO_MIN) * n.clamp(0.0, 1.0)
}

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
    fn far_away_texture_fades_to_mean() {
        assert_eq!(albedo(3, 12.3, 4.5, 10.0), ALBEDO_MIN + (ALBEDO_MAX - ALBEDO_MIN) * 0.5);
    }
}
