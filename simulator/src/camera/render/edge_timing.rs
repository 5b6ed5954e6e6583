//! When, within a sample interval, a gate's silhouette crossed each pixel it swept.
//!
//! Between two render samples a moving gate covers pixels it did not cover before (behind its
//! leading edges) and uncovers others (behind its trailing edges). Left at that, the DVS
//! would spread each such pixel's change over the whole interval, so a silhouette that moves
//! several pixels per sample would fire all of them at the same interpolated times: a
//! staircase in the event stream. Here each swept pixel gets the part of the interval in
//! which the silhouette crossed it ([`super::Frame::ramp_start`] and `ramp_end`):
//!
//! - the pixel ray's signed distance to the tube, `sd` (px, negative inside), is computed for
//!   the gate as it was at the previous sample and as it is now;
//! - a gate moves little between samples, so `sd` is taken as linear in time: the silhouette
//!   passes the pixel's centre at `f = sd₀/(sd₀ − sd₁)` of the interval;
//! - sweeping the pixel's 1-px footprint takes `w = 1/|sd₁ − sd₀|` of it, so the change ramps
//!   over `[f − w/2, f + w/2]`, shortened where that leaves the interval to the longest ramp
//!   inside [0, 1] still centred on `f` (the samples are point samples: the pixel changed
//!   within this interval, whatever its footprint did before and after). Keeping the centre
//!   is what keeps the events' mean time right: shifting the ramp inside instead, as an
//!   earlier version did (and spreading the change over the whole interval once the
//!   silhouette moved ≤ 1 px), put an edge's events up to half an interval off. The
//!   `edge_timing` tests measure it: with an evenly shaded tube (edges only), the per-pixel
//!   mean event time against a stream sampled every 0.1 px is off by a median 47 µs at
//!   346×260 with the default 1.2 px per sample (568 µs before) and 23 µs at 1280×720 with
//!   4 px (54 µs before).
//!
//! `sd` is the straight-cylinder distance of [`super::ring_span`]'s one-step regime: where
//! the ray crosses the ring plane at radial offset `e` from the centre circle, the ray passes
//! `|d_z·e|/√(d_r² + d_z²)` from the tube's axis (`d_r`, `d_z`: the ray's radial and axial
//! components), minus the tube radius, scaled to pixels by `f_x/depth`. It is only used for
//! timing, not for the hit test. A swept pixel goes untimed (whole interval, counted in
//! [`super::RenderStats::untimed_px`]) when that distance cannot be formed (camera in the
//! ring's slab, ray parallel to the ring plane) or disagrees in sign with the hit test (a ray
//! grazing the silhouette, left to the exact path), and after a change of the gate set.

use super::Frame;
use super::ring_span::RingRays;
use crate::camera::span::Span;

/// Swept pixels computed together.
const BLOCK: usize = 16;

/// The swept pixels' state between renders.
#[derive(Debug, Clone, Default)]
pub struct EdgeTiming {
    /// Per pixel, one bit each (pixel `i` is bit `i % 64` of word `i / 64`): a gate covered
    /// it at the last render.
    hit: Vec<u64>,
    /// The same for this render, set by [`Self::mark`] while the gates are cast (when the
    /// pixels are in cache) and cleared again by [`Self::update`].
    covered: Vec<u64>,
    /// Pixels whose ramp the last render set (reset to the whole interval at the next).
    timed: Vec<u32>,
    /// The gates as the last render saw them, and as this one does.
    prev: Vec<GateLanes>,
    now: Vec<GateLanes>,
    /// This render's swept pixels: index, column, row, and whether a gate now covers it.
    swept: Swept,
}

#[derive(Debug, Clone, Default)]
struct Swept {
    index: Vec<u32>,
    x: Vec<f32>,
    y: Vec<f32>,
    covered: Vec<bool>,
}

/// What one [`EdgeTiming::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SweptPixels {
    /// Pixels that changed between gate and background and got a ramp.
    pub timed: u64,
    /// Pixels that changed so but kept the whole interval.
    pub untimed: u64,
}

impl EdgeTiming {
    /// Prepares for a render of `n` pixels: every pixel uncovered until [`Self::mark`]ed.
    pub fn begin(&mut self, n: usize) {
        if self.hit.len() != n / 64 + 2 {
            self.hit = vec![0; n / 64 + 2];
            self.covered = vec![0; n / 64 + 2];
        }
    }

    /// Puts the ramps the last update set in `frame` back to the whole interval.
    fn clear_ramps(&mut self, frame: &mut Frame) {
        for &i in &self.timed {
            frame.ramp_start[i as usize] = 0.0;
            frame.ramp_end[i as usize] = 1.0;
        }
        self.timed.clear();
    }

    /// Forgets everything (for a render without timing): the ramps this set in `frame` go back
    /// to the whole interval, and the next [`Self::update`] times nothing (it has no previous
    /// render to compare with).
    pub fn reset(&mut self, frame: &mut Frame) {
        self.clear_ramps(frame);
        // Bits are only ever set while some gate is in the scene, and then `prev` holds it.
        if !self.prev.is_empty() {
            self.hit.fill(0);
            self.covered.fill(0);
            self.prev.clear();
        }
    }

    /// Marks the pixels `start .. start + depth.len()` that a gate covers: where `depth` (the
    /// frame's, after casting a gate) is nearer than `bg_depth` (the background's).
    #[inline]
    pub fn mark(&mut self, start: usize, depth: &[f32], bg_depth: &[f32]) {
        mark_simd(&mut self.covered, start, depth, bg_depth);
    }

    /// Sets `frame`'s ramps after a render whose covered pixels were [`Self::mark`]ed:
    /// `swept` covers every pixel a gate covered at the last render or covers now
    /// (normalised spans), `rays` are the gates as now seen (in scene order), `fx` the
    /// camera's focal length, px.
    pub fn update(&mut self, swept: &[Span], frame: &mut Frame, rays: &[RingRays], fx: f64) -> SweptPixels {
        self.clear_ramps(frame);
        find_swept(swept, frame.width, &mut self.hit, &mut self.covered, &mut self.swept);
        self.now.clear();
        self.now.extend(rays.iter().map(|r| GateLanes::new(r, fx)));
        let mut out = SweptPixels::default();
        if self.prev.len() == self.now.len() {
            out.timed = ramps_simd(&self.swept, &self.prev, &self.now, frame, &mut self.timed) as u64;
        }
        out.untimed = self.swept.index.len() as u64 - out.timed;
        std::mem::swap(&mut self.prev, &mut self.now);
        out
    }
}

/// Bits handled at a time.
const COMPARE: usize = 16;

/// Collects the pixels of `spans` whose bit in `covered` (now) differs from theirs in `hit`
/// (the last render); then `hit` takes `covered`'s bits there and `covered` is cleared. Every
/// bit set in either lies in `spans`.
fn find_swept(spans: &[Span], width: u32, hit: &mut [u64], covered: &mut [u64], out: &mut Swept) {
    out.index.clear();
    out.x.clear();
    out.y.clear();
    out.covered.clear();
    for s in spans {
        let (x0, y0) = (s.start % width, s.start / width);
        let mut base = s.start as usize;
        while base < s.end as usize {
            let m = 32.min(s.end as usize - base);
            let now = swap_bits(covered, base, m, 0);
            let mut changed = swap_bits(hit, base, m, now);
            while changed != 0 {
                let j = changed.trailing_zeros() as usize;
                changed &= changed - 1;
                let i = (base + j) as u32;
                // Spans lie within a row except in the every-pixel case.
                let col = x0 + (i - s.start);
                let (x, y) = if col < width { (col, y0) } else { (col % width, y0 + col / width) };
                out.index.push(i);
                out.x.push(x as f32);
                out.y.push(y as f32);
                out.covered.push(now >> j & 1 == 1);
            }
            base += m;
        }
    }
}

crate::camera::simd::dispatch! {
    /// [`mark_body`], vectorised for this CPU ([`crate::camera::simd`]).
    fn mark_simd(bits: &mut [u64], start: usize, depth: &[f32], bg_depth: &[f32]) => mark_body
}

/// Sets the bits of the pixels from `start` on whose `depth` is nearer than `bg_depth`.
#[inline(always)]
fn mark_body(bits: &mut [u64], start: usize, depth: &[f32], bg_depth: &[f32]) {
    let n = depth.len();
    let mut k = 0;
    while k < n {
        let m = COMPARE.min(n - k);
        let r = k..k + m;
        let mask = if m == COMPARE {
            covered::<COMPARE>(
                depth[r.clone()].try_into().expect("block"),
                bg_depth[r].try_into().expect("block"),
            )
        } else {
            covered_slice(&depth[r.clone()], &bg_depth[r])
        };
        or_bits(bits, start + k, mask);
        k += m;
    }
}

/// Stores the `m ≤ 32` bits `new` at bit `at` of the bitset; returns those that changed.
#[inline(always)]
fn swap_bits(bits: &mut [u64], at: usize, m: usize, new: u32) -> u32 {
    let (w, off) = (at / 64, (at % 64) as u32);
    let mask = (u64::MAX >> (64 - m)) as u128;
    // Two words as one, so that a run crossing a word boundary needs no special case.
    let pair = bits[w] as u128 | (bits[w + 1] as u128) << 64;
    let old = ((pair >> off) & mask) as u32;
    let pair = (pair & !(mask << off)) | ((new as u128) << off);
    bits[w] = pair as u64;
    bits[w + 1] = (pair >> 64) as u64;
    old ^ new
}

/// Sets the bits `new` (up to 32) at bit `at` of the bitset.
#[inline(always)]
fn or_bits(bits: &mut [u64], at: usize, new: u32) {
    let (w, off) = (at / 64, (at % 64) as u32);
    let wide = (new as u128) << off;
    bits[w] |= wide as u64;
    bits[w + 1] |= (wide >> 64) as u64;
}

/// The mask of the `N` pixels a gate covers (nearer than the background). The comparisons
/// go to bytes (a vector compare and store) and the bytes to bits by multiplication: eight
/// 0/1 bytes times `0x0102…80` gather in the top byte (LLVM extracts bit by bit otherwise).
#[inline(always)]
fn covered<const N: usize>(depth: &[f32; N], bg: &[f32; N]) -> u32 {
    const { assert!(N.is_multiple_of(8) && N <= 32, "whole bytes of one mask") };
    const GATHER: u64 = 0x0102_0408_1020_4080;
    let mut bytes = [0u8; N];
    for j in 0..N {
        bytes[j] = (depth[j] < bg[j]) as u8;
    }
    let mut mask = 0u32;
    for (k, eight) in bytes.chunks_exact(8).enumerate() {
        let word = u64::from_le_bytes(eight.try_into().expect("eight bytes"));
        mask |= ((word.wrapping_mul(GATHER) >> 56) as u32) << (8 * k);
    }
    mask
}

/// [`covered`] for fewer than [`COMPARE`] pixels.
#[inline(always)]
fn covered_slice(depth: &[f32], bg: &[f32]) -> u32 {
    let mut mask = 0u32;
    for (j, (&d, &b)) in depth.iter().zip(bg).enumerate() {
        mask |= ((d < b) as u32) << j;
    }
    mask
}

/// One gate as a pixel's rays see it, in f32 (see [`signed_distance_px`]): the camera centre
/// and ray directions in the torus' local frame, the radii, `fx`.
#[derive(Debug, Clone, Copy)]
struct GateLanes {
    o: [f32; 3],
    d00: [f32; 3],
    d_col: [f32; 3],
    d_row: [f32; 3],
    major_m: f32,
    minor_m: f32,
    fx: f32,
    /// The distance can be formed at all (camera outside the tube's slab).
    ok: bool,
}

impl GateLanes {
    fn new(r: &RingRays, fx: f64) -> Self {
        let v = |v: &nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        GateLanes {
            o: v(&r.o),
            d00: v(&r.d00),
            d_col: v(&r.d_col),
            d_row: v(&r.d_row),
            major_m: r.torus.major_m as f32,
            minor_m: r.torus.minor_m as f32,
            fx: fx as f32,
            ok: r.fast_ok(),
        }
    }

    /// The signed distance of each pixel `(x, y)` of a block to this tube, px, into `sd` where
    /// smaller (`INFINITY` where it cannot be formed: no ray of this gate comes near).
    #[inline(always)]
    fn nearest(&self, x: &[f32; BLOCK], y: &[f32; BLOCK], sd: &mut [f32; BLOCK]) {
        if !self.ok {
            return;
        }
        let GateLanes { o, d00, d_col, d_row, major_m, minor_m, fx, .. } = *self;
        for j in 0..BLOCK {
            let dx = d00[0] + x[j] * d_col[0] + y[j] * d_row[0];
            let dy = d00[1] + x[j] * d_col[1] + y[j] * d_row[1];
            let dz = d00[2] + x[j] * d_col[2] + y[j] * d_row[2];
            let tp = -o[2] / dz;
            let (qx, qy) = (o[0] + dx * tp, o[1] + dy * tp);
            let rho = (qx * qx + qy * qy).sqrt();
            let d_r = (dx * qx + dy * qy) / rho;
            let dist = (dz * (rho - major_m)).abs() / (d_r * d_r + dz * dz).sqrt();
            let v = (dist - minor_m) * fx / tp;
            // NaN (ray parallel to the plane, through the ring's centre) fails these too.
            let valid = (tp > 0.0) & (tp < f32::INFINITY) & (rho > 1e-6) & (v > -f32::INFINITY);
            sd[j] = if valid & (v < sd[j]) { v } else { sd[j] };
        }
    }
}

crate::camera::simd::dispatch! {
    /// [`ramps_body`], vectorised for this CPU ([`crate::camera::simd`]).
    fn ramps_simd(
        swept: &Swept,
        prev: &[GateLanes],
        now: &[GateLanes],
        frame: &mut Frame,
        timed: &mut Vec<u32>,
    ) -> usize => ramps_body
}

/// Sets the ramps of the `swept` pixels whose distances to the gates `prev` (last render) and
/// `now` give one, and lists them in `timed`; returns how many.
#[inline(always)]
fn ramps_body(
    swept: &Swept,
    prev: &[GateLanes],
    now: &[GateLanes],
    frame: &mut Frame,
    timed: &mut Vec<u32>,
) -> usize {
    let n = swept.index.len();
    let mut count = 0;
    for b in (0..n).step_by(BLOCK) {
        let m = BLOCK.min(n - b);
        let mut x = [0.0f32; BLOCK];
        let mut y = [0.0f32; BLOCK];
        let mut covered = [false; BLOCK];
        x[..m].copy_from_slice(&swept.x[b..b + m]);
        y[..m].copy_from_slice(&swept.y[b..b + m]);
        covered[..m].copy_from_slice(&swept.covered[b..b + m]);
        let mut sd0 = [f32::INFINITY; BLOCK];
        let mut sd1 = [f32::INFINITY; BLOCK];
        for g in prev {
            g.nearest(&x, &y, &mut sd0);
        }
        for g in now {
            g.nearest(&x, &y, &mut sd1);
        }
        let mut start = [0.0f32; BLOCK];
        let mut end = [1.0f32; BLOCK];
        let mut ok = [false; BLOCK];
        for j in 0..BLOCK {
            (start[j], end[j], ok[j]) = ramp(sd0[j], sd1[j], covered[j]);
        }
        for j in 0..m {
            if ok[j] {
                let i = swept.index[b + j];
                frame.ramp_start[i as usize] = start[j];
                frame.ramp_end[i as usize] = end[j];
                timed.push(i);
                count += 1;
            }
        }
    }
    count
}

/// The one-step signed distance of pixel `(x, y)`'s ray to the tube of `r`, px (see the
/// module docs), in f64; `None` where it cannot be formed.
pub fn signed_distance_px(r: &RingRays, x: u32, y: u32, fx: f64) -> Option<f64> {
    if !r.fast_ok() {
        return None;
    }
    let (d, o) = (r.dir(x, y), r.o);
    let tp = -o.z / d.z;
    if !(tp.is_finite() && tp > 0.0) {
        return None;
    }
    let (qx, qy) = (o.x + d.x * tp, o.y + d.y * tp);
    let rho = (qx * qx + qy * qy).sqrt();
    if rho < 1e-9 {
        return None;
    }
    let e = rho - r.torus.major_m;
    let d_r = (d.x * qx + d.y * qy) / rho;
    let dist_m = (d.z * e).abs() / (d_r * d_r + d.z * d.z).sqrt();
    Some((dist_m - r.torus.minor_m) * fx / tp)
}

/// The ramp `(start, end, valid)` of a pixel whose signed distance went from `sd0` to `sd1`
/// (px) and which a gate now covers (`covered`) or has left; not valid (and the whole
/// interval) if the distances do not say so. Branch-free, for the lanes of a block.
#[inline(always)]
fn ramp(sd0: f32, sd1: f32, covered: bool) -> (f32, f32, bool) {
    // Entering: outside (≥ 0) before, inside (≤ 0) now; leaving the other way round.
    let entering = (sd0 >= 0.0) & (sd1 <= 0.0);
    let leaving = (sd0 <= 0.0) & (sd1 >= 0.0);
    let moved = sd0 - sd1;
    let valid = if covered { entering } else { leaving } & (moved != 0.0) & (moved.abs() < f32::INFINITY);
    // Where the centre is crossed, and half the footprint's sweep, shortened to fit.
    let f = (sd0 / moved).clamp(0.0, 1.0);
    let half = (0.5 / moved.abs()).min(f).min(1.0 - f);
    let (start, end) = (f - half, f + half);
    if valid { (start, end, true) } else { (0.0, 1.0, false) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_lanes_give_the_f64_distance() {
        use crate::camera::ring::LocalTorus;
        use nalgebra::Vector3;
        // A 346×260 camera 2 m in front of the ring, a little off its axis and tilted.
        let (fx, cx, cy) = (243.0, 173.0, 130.0);
        let tilt = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.1);
        let rays = RingRays {
            torus: LocalTorus { major_m: 0.85, minor_m: 0.05 },
            o: Vector3::new(0.2, -0.1, -2.0),
            d00: tilt * Vector3::new((0.5 - cx) / fx, (0.5 - cy) / fx, 1.0),
            d_col: tilt * Vector3::new(1.0 / fx, 0.0, 0.0),
            d_row: tilt * Vector3::new(0.0, 1.0 / fx, 0.0),
            light: Vector3::z(),
        };
        let lanes = GateLanes::new(&rays, fx);
        let (mut worst, mut near) = (0.0f64, 0);
        for y in (0..260).step_by(3) {
            for x0 in (0..346).step_by(BLOCK) {
                let xs: [f32; BLOCK] = std::array::from_fn(|j| (x0 + j) as f32);
                let ys = [y as f32; BLOCK];
                let mut sd = [f32::INFINITY; BLOCK];
                lanes.nearest(&xs, &ys, &mut sd);
                for (j, &got) in sd.iter().enumerate() {
                    let want = signed_distance_px(&rays, (x0 + j) as u32, y, fx).expect("in front");
                    // Only near the silhouette does the value matter (a few px).
                    if want.abs() < 10.0 {
                        near += 1;
                        worst = worst.max((got as f64 - want).abs());
                    }
                }
            }
        }
        assert!(near > 1000, "{near} pixels near the silhouette");
        assert!(worst < 1e-3, "f32 lanes off by {worst} px");
    }

    #[test]
    fn coverage_masks_and_bit_swaps_are_exact() {
        let mut rng = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng
        };
        for _ in 0..1000 {
            let depth: [f32; COMPARE] = std::array::from_fn(|_| (next() % 4) as f32);
            let bg: [f32; COMPARE] = std::array::from_fn(|_| (next() % 4) as f32);
            let want = (0..COMPARE).fold(0u32, |m, j| m | ((depth[j] < bg[j]) as u32) << j);
            assert_eq!(covered(&depth, &bg), want);
            assert_eq!(covered_slice(&depth[..5], &bg[..5]), want & 0x1F);
        }
        let mut bits = vec![0u64; 4];
        let mut plain = vec![false; 4 * 64];
        for _ in 0..1000 {
            let (at, m) = ((next() % 180) as usize, 1 + (next() % 32) as usize);
            let new = next() as u32 & (u64::MAX >> (64 - m)) as u32;
            let want = (0..m).fold(0u32, |c, j| c | (((new >> j & 1 == 1) != plain[at + j]) as u32) << j);
            assert_eq!(swap_bits(&mut bits, at, m, new), want, "at {at}, {m} bits");
            let mut ored = bits.clone();
            let extra = next() as u32 & (u64::MAX >> (64 - m)) as u32;
            or_bits(&mut ored, at, extra);
            for i in 0..4 * 64 {
                let set = |b: &[u64]| b[i / 64] >> (i % 64) & 1 == 1;
                let added = i >= at && i < at + m && extra >> (i - at) & 1 == 1;
                assert_eq!(set(&ored), set(&bits) || added, "or_bits: bit {i}");
            }
            for j in 0..m {
                plain[at + j] = new >> j & 1 == 1;
            }
            for (i, &p) in plain.iter().enumerate() {
                assert_eq!(bits[i / 64] >> (i % 64) & 1 == 1, p, "bit {i}");
            }
        }
    }

    #[test]
    fn ramps_are_centred_on_the_crossing_and_at_most_one_pixel_of_motion_long() {
        // 4 px of motion, the centre crossed at a quarter of the interval.
        let (a, b, ok) = ramp(1.0, -3.0, true);
        assert!(ok && (a - 0.125).abs() < 1e-7 && (b - 0.375).abs() < 1e-7, "{a} {b}");
        // Leaving: the same geometry reversed.
        let (a, b, ok) = ramp(-1.0, 3.0, false);
        assert!(ok && (a - 0.125).abs() < 1e-7 && (b - 0.375).abs() < 1e-7, "{a} {b}");
        // Near the interval's ends the ramp is shortened, still centred on the crossing.
        assert_eq!(ramp(0.5, -3.5, true), (0.0, 0.25, true));
        assert_eq!(ramp(0.0, -4.0, true), (0.0, 0.0, true));
        let (a, b, ok) = ramp(-3.6, 0.4, false);
        assert!(ok && (a - 0.8).abs() < 1e-6 && (b - 1.0).abs() < 1e-6, "{a} {b}");
        // Less than 1 px of motion: as long as the interval allows around the crossing.
        assert_eq!(ramp(0.3, -0.5, true), (0.0, 0.75, true));
        assert_eq!(ramp(0.4, -0.4, true), (0.0, 1.0, true));
        // Distances that contradict the hit test, or cannot be formed, give no timing.
        assert_eq!(ramp(-1.0, -3.0, true), (0.0, 1.0, false));
        assert_eq!(ramp(1.0, -3.0, false), (0.0, 1.0, false));
        assert_eq!(ramp(0.0, 0.0, true), (0.0, 1.0, false));
        assert_eq!(ramp(f32::INFINITY, -3.0, true), (0.0, 1.0, false));
        assert_eq!(ramp(f32::NAN, -3.0, true), (0.0, 1.0, false));
    }
}
