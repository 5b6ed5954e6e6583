//! Which pixels a ring gate may cover: candidate spans per image row, straight from the
//! projected geometry, so that only those pixels are ray-cast.
//!
//! Every point the ray caster can report as a hit lies within `r' = r + ONE_STEP_TOL_M` of
//! the tube's centre circle (the exact tube is within `r`; the one-step fast path of
//! [`crate::camera::ring`] strays at most `ONE_STEP_TOL_M` outside it). The circle is sampled at `n`
//! points; the arc between two samples lies within the sagitta `R(1 − cos(Δφ/2))` of its
//! chord, so the hit region near that arc lies in the capsule of radius `r' + sagitta` around
//! the chord, which the two end balls of radius `ρ = √((r' + sagitta)² + (chord/2)²)` cover.
//! A ball seen from the camera is a circular cone of half-angle `α = asin(ρ/|p|)`; its image
//! is an ellipse stretched radially (off-axis by `θ`, it reaches from `tan(θ−α)` to
//! `tan(θ+α)` in normalised image coordinates), so the disc of radius `tan(θ+α) − tan θ`
//! around the projected centre contains it, also off-axis. The union of these discs, per
//! row, is the candidate set. Samples are spaced one `r'` apart: `ρ ≈ 1.13·r'`, so the union
//! is a little wider than the tube's image, cost ∝ samples × rows each disc spans.
//!
//! Per row the union is kept as two intervals (min/max), one per half of the projected centre
//! circle (the image of a circle in front of the camera is an ellipse: split at its top and
//! bottom samples, each half is monotone in the row), merged when they meet. Taking the
//! min/max can only add pixels, never lose one. A ring that comes within `NEAR_M` of the
//! image plane makes every pixel a candidate; one wholly behind the camera, none.

use nalgebra::Vector3;

use crate::camera::model::Intrinsics;
use crate::camera::ring::ONE_STEP_TOL_M;
use crate::camera::span::{Span, push_merged};

/// Closest depth at which the projected outline is trusted, m (nearer: every pixel).
pub const NEAR_M: f64 = 0.05;
/// Slack on each interval end, pixels: covers the f32 rounding of the row intervals.
const EDGE_SLACK_PX: f32 = 0.01;

/// What [`GateSpans::build`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coverage {
    /// The ring is behind the camera: no pixel.
    None,
    /// The candidate spans were appended.
    Spans,
    /// Too close to trust the outline: every pixel is a candidate (also appended).
    All,
}

/// A ring as seen from the camera (optical frame, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingView {
    pub center: Vector3<f64>,
    /// Orthonormal vectors spanning the ring plane.
    pub e1: Vector3<f64>,
    pub e2: Vector3<f64>,
    pub major_m: f64,
    pub minor_m: f64,
}

/// Reusable buffers for the candidate spans of one camera.
#[derive(Debug, Clone, Default)]
pub struct GateSpans {
    /// Per sample: projected centre (u, v), semi-axes (px) and which half it is on.
    samples: Vec<(f32, f32, f32, f32)>,
    /// Per row of the ring's row range, per half: candidate interval in continuous u.
    lo: [Vec<f32>; 2],
    hi: [Vec<f32>; 2],
}

impl GateSpans {
    /// Appends the candidate spans of `ring` (sorted, normalised among themselves) to `out`,
    /// for an image of `width × height` pixels with intrinsics `k`.
    pub fn build(
        &mut self,
        ring: &RingView,
        k: &Intrinsics,
        width: u32,
        height: u32,
        out: &mut Vec<Span>,
    ) -> Coverage {
        let (big_r, r1) = (ring.major_m, ring.minor_m + ONE_STEP_TOL_M + 1e-6);
        if ring.center.z < -(big_r + r1) {
            return Coverage::None;
        }
        let all = |out: &mut Vec<Span>| {
            out.push(Span::new(0, width * height));
            Coverage::All
        };
        // Spans already in `out` (other gates) are left alone: merge only with this ring's.
        let first = out.len();
        let n = (std::f64::consts::TAU * big_r / r1).ceil().clamp(16.0, 4096.0) as usize;
        let half_dphi = std::f64::consts::PI / n as f64;
        let sag = big_r * (1.0 - half_dphi.cos());
        let half_chord = big_r * half_dphi.sin();
        let rho = ((r1 + sag).powi(2) + half_chord * half_chord).sqrt();
        self.samples.clear();
        let (mut v_top, mut v_bot, mut k_top, mut k_bot) = (f64::INFINITY, f64::NEG_INFINITY, 0, 0);
        let (mut row_lo, mut row_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        // cos/sin of the sample angles by rotation (f64: the error after 4096 steps is ~1e-13).
        let (c_step, s_step) = ((2.0 * half_dphi).cos(), (2.0 * half_dphi).sin());
        let (mut cos_phi, mut sin_phi) = (1.0f64, 0.0f64);
        for s in 0..n {
            let p = ring.center + (ring.e1 * cos_phi + ring.e2 * sin_phi) * big_r;
            (cos_phi, sin_phi) = (cos_phi * c_step - sin_phi * s_step, sin_phi * c_step + cos_phi * s_step);
            if p.z - rho < NEAR_M {
                return all(out);
            }
            let tan_a = rho / (p.norm_squared() - rho * rho).sqrt();
            let tan_t = (p.x * p.x + p.y * p.y).sqrt() / p.z;
            // tan(θ+α) − tan θ; 1 − tanθ·tanα > 0 because the ball is in front of the camera.
            let rn = tan_a * (1.0 + tan_t * tan_t) / (1.0 - tan_t * tan_a);
            let rn = (rn * (1.0 + 1e-6)).min(1e6);
            let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
            let (ax, ay) = (rn * k.fx, rn * k.fy);
            if v < v_top {
                (v_top, k_top) = (v, s);
            }
            if v > v_bot {
                (v_bot, k_bot) = (v, s);
            }
            row_lo = row_lo.min(v - ay);
            row_hi = row_hi.max(v + ay);
            self.samples.push((u as f32, v as f32, ax as f32, ay as f32));
        }
        // Rows whose pixel centre (j + 0.5) any disc reaches.
        let j0 = ((row_lo - 0.5).ceil().max(0.0)) as i64;
        let j1 = ((row_hi - 0.5).floor().min(height as f64 - 1.0)) as i64;
        if j1 < j0 {
            return Coverage::Spans;
        }
        let rows = (j1 - j0 + 1) as usize;
        for h in 0..2 {
            self.lo[h].clear();
            self.lo[h].resize(rows, f32::INFINITY);
            self.hi[h].clear();
            self.hi[h].resize(rows, f32::NEG_INFINITY);
        }
        for (s, &(u, v, ax, ay)) in self.samples.iter().enumerate() {
            // Half 0 runs forward from the top sample to the bottom one, half 1 the rest.
            let half = usize::from((s + n - k_top) % n > (k_bot + n - k_top) % n);
            let a0 = ((v - ay - 0.5).ceil() as f64).max(j0 as f64) as i64;
            let a1 = ((v + ay - 0.5).floor() as f64).min(j1 as f64) as i64;
            if a1 < a0 {
                continue;
            }
            let (r0, r1) = ((a0 - j0) as usize, (a1 - j0) as usize + 1);
            let inv_ay = 1.0 / ay;
            let v0 = a0 as f32 + 0.5 - v;
            let lo = &mut self.lo[half][r0..r1];
            let hi = &mut self.hi[half][r0..r1];
            for (i, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                let dv = (v0 + i as f32) * inv_ay;
                let w = ax * (1.0 - dv * dv).max(0.0).sqrt();
                *l = l.min(u - w);
                *h = h.max(u + w);
            }
        }
        let w_max = width as f32 - 1.0;
        for r in 0..rows {
            let base = (j0 as u32 + r as u32) * width;
            let mut iv = [(0u32, 0u32); 2];
            let mut m = 0;
            for h in 0..2 {
                let (l, hh) = (self.lo[h][r], self.hi[h][r]);
                if l > hh {
                    continue;
                }
                // Pixel x is a candidate when its centre x + 0.5 lies in [l, hh].
                let x0 = (l - 0.5 - EDGE_SLACK_PX).ceil().max(0.0);
                let x1 = (hh - 0.5 + EDGE_SLACK_PX).floor().min(w_max);
                if x0 <= x1 {
                    iv[m] = (x0 as u32, x1 as u32 + 1);
                    m += 1;
                }
            }
            if m == 2 && iv[1].0 < iv[0].0 {
                iv.swap(0, 1);
            }
            for &(a, b) in &iv[..m] {
                if out.len() > first {
                    push_merged(out, Span::new(base + a, base + b));
                } else {
                    out.push(Span::new(base + a, base + b));
                }
            }
        }
        Coverage::Spans
    }
}
