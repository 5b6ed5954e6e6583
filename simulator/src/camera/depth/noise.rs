//! The depth camera's per-pixel randomness: seeded, counter-based, vectorisable.
//!
//! Every pixel of every frame gets one 32-bit hash of (seed, frame number, pixel index):
//! Wellons' `lowbias32` multiply–xorshift mixer (a bijection with full avalanche) of the
//! pixel index offset by a per-frame key from SplitMix64, integer operations that LLVM
//! vectorises on SSE2. Its low [`DROP_BITS`] bits decide dropout (probability resolution
//! 2⁻²⁰ ≈ 1e-6), its top [`GAUSS_BITS`] bits pick a standard normal value from a table of the
//! 4096 mid-quantiles `Φ⁻¹((i + ½)/4096)`, rescaled so that the table's variance is exactly 1
//! (mean 0 by symmetry): σ is exact and the tails reach ±3.5σ, which is all a depth noise
//! model needs. Counter-based means no generator state is consumed pixel by pixel, so the
//! image does not depend on which pixels were valid and the frame can be processed in chunks
//! in any order. Deterministic: same seed, frame number and depths give the same image.
//!
//! Arithmetic on depths is f32: the renderer's depths are f32 already, and at the 65 m the
//! u16 millimetre format allows one f32 ulp is 4 µm, far below the 1 mm output step.

use neuronav_protocol::depth::DEPTH_INVALID;

/// Bits of the pixel hash used for dropout and for the Gaussian table index.
pub const DROP_BITS: u32 = 20;
pub const GAUSS_BITS: u32 = 12;
const GAUSS_N: usize = 1 << GAUSS_BITS;
/// Pixels per chunk (the scratch stays in L1).
const CHUNK: usize = 1024;

/// What to do to each depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseParams {
    /// Valid range, m.
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// σ = k·z², /m.
    pub noise_k_per_m: f64,
    /// Probability that a pixel is dropped.
    pub dropout_prob: f64,
}

/// Seeded noise source of one depth camera.
#[derive(Debug, Clone)]
pub struct DepthNoise {
    seed: u64,
    gauss: Vec<f32>,
}

/// Wellons' `lowbias32` mixer (bijective on u32).
#[inline(always)]
fn mix32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7FEB_352D);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846C_A68B);
    x ^= x >> 16;
    x
}

/// SplitMix64 finaliser, for the per-frame keys.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Inverse of the standard normal CDF (Acklam's rational approximation, relative error
/// < 1.2e-9), for `p ∈ (0, 1)`.
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    }
}

impl DepthNoise {
    pub fn new(seed: u64) -> Self {
        let half: Vec<f64> =
            (0..GAUSS_N / 2).map(|i| normal_quantile((i as f64 + 0.5) / GAUSS_N as f64)).collect();
        // Symmetric table (mean exactly 0), rescaled to variance exactly 1.
        let var = 2.0 * half.iter().map(|x| x * x).sum::<f64>() / GAUSS_N as f64;
        let s = 1.0 / var.sqrt();
        let mut gauss: Vec<f32> = half.iter().map(|x| (x * s) as f32).collect();
        gauss.extend(half.iter().rev().map(|x| (-x * s) as f32));
        DepthNoise { seed, gauss }
    }

    /// The Gaussian table (standard normal values, equiprobable).
    pub fn table(&self) -> &[f32] {
        &self.gauss
    }

    /// Noisy millimetre depths of frame `frame` from the true depths `depth_m` into `out`
    /// (resized): [`DEPTH_INVALID`] where the depth is not finite, the pixel drops out, or the
    /// noisy depth falls outside the range; otherwise the noisy depth rounded to mm (≥ 1).
    pub fn apply(&self, frame: u32, depth_m: &[f32], p: &NoiseParams, out: &mut Vec<u16>) {
        apply_simd(self, frame, depth_m, p, out);
    }
}

crate::camera::simd::dispatch! {
    /// [`apply_body`], vectorised for this CPU ([`crate::camera::simd`]).
    fn apply_simd(noise: &DepthNoise, frame: u32, depth_m: &[f32], p: &NoiseParams, out: &mut Vec<u16>) => apply_body
}

/// The body of [`DepthNoise::apply`].
#[inline(always)]
fn apply_body(noise: &DepthNoise, frame: u32, depth_m: &[f32], p: &NoiseParams, out: &mut Vec<u16>) {
    let key = mix64(noise.seed ^ mix64(frame as u64 ^ 0x6A09_E667_F3BC_C909));
    let (k1, k2) = (key as u32, (key >> 32) as u32);
    let drop_thr = (p.dropout_prob.clamp(0.0, 1.0) * (1u64 << DROP_BITS) as f64).round() as u32;
    let drop_mask = (1u32 << DROP_BITS) - 1;
    let (lo, hi, k) = (p.range_min_m as f32, p.range_max_m as f32, p.noise_k_per_m as f32);
    out.clear();
    out.resize(depth_m.len(), 0);
    let table = &noise.gauss[..GAUSS_N];
    let mut hash = [0u32; CHUNK];
    let mut n = [0f32; CHUNK];
    for (c, (z_ch, o_ch)) in depth_m.chunks(CHUNK).zip(out.chunks_mut(CHUNK)).enumerate() {
        let len = z_ch.len();
        let first = (c * CHUNK) as u32;
        // Pass 1 (vectorised): the pixels' hashes.
        for (i, h) in hash[..len].iter_mut().enumerate() {
            let idx = first.wrapping_add(i as u32);
            *h = mix32(idx.wrapping_add(k1)) ^ k2;
        }
        // Pass 2 (scalar loads): the Gaussian values.
        for (v, &h) in n[..len].iter_mut().zip(&hash[..len]) {
            *v = table[(h >> (32 - GAUSS_BITS)) as usize];
        }
        // Pass 3 (vectorised): noise, dropout, range, rounding.
        for i in 0..len {
            let z = z_ch[i];
            let noisy = z + k * z * z * n[i];
            let dropped = (hash[i] & drop_mask) < drop_thr;
            // `z < ∞` also rejects NaN; a non-finite z makes `noisy` non-finite too.
            let ok = (z < f32::INFINITY) & !dropped & (noisy >= lo) & (noisy <= hi);
            // Round to mm: for 0 ≤ v < 2²³, v + 2²³ has ulp 1, so its mantissa bits are v
            // rounded to the nearest integer (an integer conversion that vectorises; only
            // used where `ok`, i.e. v ≤ 65 000).
            let mm = ((noisy * 1000.0 + 8_388_608.0).to_bits() & 0x7F_FFFF).max(1);
            o_ch[i] = if ok { mm as u16 } else { DEPTH_INVALID };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_function_matches_known_values() {
        for (p, x) in [
            (0.5, 0.0),
            (0.8413447460685429, 1.0),
            (0.022750131948179195, -2.0),
            (0.998_650_101_968_369_9, 3.0),
        ] {
            assert!((normal_quantile(p) - x).abs() < 1e-6, "{p}: {}", normal_quantile(p));
        }
    }

    #[test]
    fn gaussian_table_has_unit_variance_zero_mean_and_normal_shape() {
        let t = DepthNoise::new(1).table().to_vec();
        assert_eq!(t.len(), GAUSS_N);
        let mean = t.iter().map(|&x| x as f64).sum::<f64>() / t.len() as f64;
        let var = t.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / t.len() as f64;
        assert!(mean.abs() < 1e-9 && (var - 1.0).abs() < 1e-6, "mean {mean} var {var}");
        let within = |s: f32| t.iter().filter(|x| x.abs() < s).count() as f64 / t.len() as f64;
        assert!((within(1.0) - 0.682_689).abs() < 1e-3 && (within(2.0) - 0.954_500).abs() < 1e-3);
        assert!(t.windows(2).all(|w| w[0] <= w[1]), "sorted quantiles");
    }

    #[test]
    fn hash_bits_are_uniform_and_frames_differ() {
        let noise = DepthNoise::new(7);
        let p = NoiseParams { range_min_m: 0.0, range_max_m: 65.0, noise_k_per_m: 0.01, dropout_prob: 0.0 };
        let z = vec![5.0f32; 50_000];
        let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
        noise.apply(0, &z, &p, &mut a);
        noise.apply(1, &z, &p, &mut b);
        noise.apply(0, &z, &p, &mut c);
        assert_eq!(a, c, "deterministic");
        let same = a.iter().zip(&b).filter(|(x, y)| x == y).count();
        // σ = 0.25 m = 250 mm: two independent draws agree to the mm ~0.1 % of the time.
        assert!(same < 200, "frames are independent: {same} equal pixels");
        let other = {
            let mut o = Vec::new();
            DepthNoise::new(8).apply(0, &z, &p, &mut o);
            o
        };
        assert_ne!(a, other, "seed matters");
    }
}
