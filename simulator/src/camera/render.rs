//! The ray caster: log intensity and depth per pixel of one camera.
//!
//! Output per pixel: `log_i` (natural log of linear intensity, which is what a DVS pixel
//! responds to; [`Frame::intensity`] gives the linear value) and `depth_m` (z along the optical
//! axis, `f32::INFINITY` where nothing is hit). Floor and walls are intersected analytically
//! and textured ([`super::texture`]); the gates go through [`super::ring`].
//!
//! Speed comes from not re-rendering what cannot have changed. The static part (floor,
//! walls, lighting) is rendered into a background cache, row by row: a row is rendered again
//! once the camera has moved by more than `bg_tolerance_px` of image motion for it since it
//! was rendered ([`bg_cache`]; near rows go stale first). Beyond that, only the pixels a gate
//! may have covered in the previous frame or may cover now are redone, as spans:
//!
//! 1. [`gate_spans`] turns each gate's projected geometry into candidate spans per row (a
//!    provably conservative union of discs, within ~15 % of the pixels actually hit);
//! 2. [`ring_span`] ray-casts them row by row (all of a gate's spans in a row as one stream
//!    of lanes) in an f32 loop that vectorises, leaving only the rays it cannot vouch for to
//!    the exact f64 path of [`super::ring`];
//! 3. the previous render's spans are restored from the background cache by slice copies,
//!    and [`Renderer::output`] reports `previous ∪ current` spans and the re-rendered
//!    background rows ([`Changed::Spans`]), or [`Changed::All`] after a full render, so that
//!    the DVS visits only those pixels;
//! 4. [`edge_timing`] finds the pixels whose coverage by a gate changed since the previous
//!    render and sets the part of the interval in which the silhouette crossed each
//!    ([`Frame::ramp_start`], [`Frame::ramp_end`]), so that a gate may move several pixels
//!    between samples without its events losing their timing.
//!
//! # Performance
//!
//! `cargo bench -p neuronav-sim --bench render_core` (gate head-on at 2 m sliding 2 mm per
//! render, camera still; x86-64-v3; best of five on a 2-core VM shared with other builds,
//! ±20 %; per ray = the whole render over its candidate rays):
//!
//! | preset   | candidates / render | gate pixels | ratio | spans / ray | hit loop / ray | render / ray |
//! |----------|---------------------|-------------|-------|-------------|----------------|--------------|
//! | davis346 | 9 780               | 8 600       | 1.14  | 0.8 ns      | 5.2–5.5 ns     | 6.4–7.3 ns   |
//! | hd1280   | 106 700             | 93 300      | 1.14  | 0.17 ns     | 4.1–4.4 ns     | 5.2–5.7 ns   |
//!
//! (Round 1, span by span: hit loop 6.6–6.9 / 5.2–5.5 ns, render 7.6–7.9 / 6.3–7.8 ns per ray.
//! Before that: stamped squares, f64 casting, sorting: 42 / 62 ns per ray.) In the `cameras`
//! bench at 346×260 hover the hit loop with its row set-up costs ~7 ns per ray (was ~9).
//! Depth-only renders save the shading, ~1.5 ns per ray. About 0.1 % of the rays take the
//! exact path when the gate is seen from in front (up to ~80 per render at 346×260 when the
//! gate is 1.2–1.6 m off to the side: rays past the one-step regime near the image corners).
//! The ≤ 4 ns per ray target is not met: the lanes are instruction-bound (~110 f32
//! operations, three divisions and two square roots each).

use nalgebra::{UnitQuaternion, Vector3};

// Parts of the gate rendering, in files of their own next to this one (`camera/`).
pub mod bg_cache;
pub mod edge_timing;
pub mod gate_spans;
pub mod ring_span;

use self::bg_cache::{BgCache, MAX_EPOCHS};
use self::edge_timing::EdgeTiming;
use self::gate_spans::{GateSpans, RingView};
use self::ring_span::{RingRays, RowLanes};
use super::background::Background;
use super::model::CameraModel;
use super::ring::LocalTorus;
use super::scene::Scene;
use super::shade::GateShade;
use super::span::{Span, pixel_count, union_into};

/// One rendered image.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// ln(linear intensity), row-major.
    pub log_i: Vec<f32>,
    /// Depth along the optical axis, m; `INFINITY` where no surface is hit.
    pub depth_m: Vec<f32>,
    /// When, within the interval since the previous render, each pixel's change happened:
    /// from fraction `ramp_start` to `ramp_end` of it (`0 ≤ start ≤ end ≤ 1`; 0 and 1, the
    /// whole interval, except where a gate's silhouette swept the pixel, see
    /// [`edge_timing`]). The DVS interpolates the pixel's log intensity over that part only.
    pub ramp_start: Vec<f32>,
    pub ramp_end: Vec<f32>,
}

impl Frame {
    pub(super) fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Frame::from_log(width, height, vec![0.0; n])
    }

    /// A frame with the given log intensities and no depth (for driving the DVS directly).
    pub fn from_log(width: u32, height: u32, log_i: Vec<f32>) -> Self {
        assert_eq!(log_i.len(), width as usize * height as usize, "frame size");
        let n = log_i.len();
        Frame {
            width,
            height,
            log_i,
            depth_m: vec![f32::INFINITY; n],
            ramp_start: vec![0.0; n],
            ramp_end: vec![1.0; n],
        }
    }

    /// Linear intensity at `(x, y)` (> 0).
    pub fn intensity(&self, x: u32, y: u32) -> f32 {
        self.log_i[(y * self.width + x) as usize].exp()
    }

    /// Depth at `(x, y)`, m.
    pub fn depth(&self, x: u32, y: u32) -> f32 {
        self.depth_m[(y * self.width + x) as usize]
    }
}

/// Which pixels a render changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Changed<'a> {
    /// Every pixel was rendered afresh.
    All,
    /// Only the pixels of these spans (normalised, see [`super::span`]) may have changed.
    Spans(&'a [Span]),
}

/// Counters, for profiling and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RenderStats {
    pub full_renders: u64,
    pub incremental_renders: u64,
    /// Pixels ray-cast against gates.
    pub ring_rays: u64,
    /// Of those, the ones the f32 fast path left to the exact f64 path.
    pub exact_rays: u64,
    /// Background rows re-rendered in incremental renders ([`bg_cache`]).
    pub bg_rows: u64,
    /// Pixels a gate's silhouette swept between two renders, and of those the ones left
    /// without a crossing time ([`edge_timing`]).
    pub swept_px: u64,
    pub untimed_px: u64,
}

/// Renderer state for one camera: buffers reused from frame to frame.
#[derive(Debug, Clone)]
pub struct Renderer {
    model: CameraModel,
    frame: Frame,
    bg: Frame,
    background: Background,
    /// Which rows of `bg` are good from which pose.
    bg_cache: BgCache,
    /// The rows to re-render, and the pixels they cover (this render).
    stale_rows: Vec<(u32, u32)>,
    bg_spans: Vec<Span>,
    bg_tolerance_px: f64,
    gate_spans: GateSpans,
    /// Candidate spans of each gate this render (gate g at `gate_ranges[g]`) and its rays.
    ring_spans: Vec<Span>,
    gate_ranges: Vec<(usize, usize)>,
    gate_rays: Vec<RingRays>,
    /// Candidate spans of all gates this render, of the last render, and scratch.
    cur_spans: Vec<Span>,
    prev_spans: Vec<Span>,
    spare_spans: Vec<Span>,
    changed_spans: Vec<Span>,
    /// The current row's candidate columns of one gate, and the hit loop's scratch.
    row_cols: Vec<(u32, u32)>,
    row_lanes: RowLanes,
    /// When the silhouettes crossed the pixels they swept (not for depth-only renders).
    edge_timing: EdgeTiming,
    timing_on: bool,
    stats: RenderStats,
    last_full: bool,
    depth_only: bool,
}

impl Renderer {
    /// A renderer for `model`; the background is re-rendered whenever the camera has moved by
    /// more than `bg_tolerance_px` pixels of image motion (0 = on any motion).
    pub fn new(model: CameraModel, bg_tolerance_px: f64) -> Self {
        Renderer {
            model,
            frame: Frame::new(model.width, model.height),
            bg: Frame::new(model.width, model.height),
            background: Background::new(&model),
            bg_cache: BgCache::new(model.height),
            stale_rows: Vec::new(),
            bg_spans: Vec::new(),
            bg_tolerance_px: bg_tolerance_px.max(0.0),
            gate_spans: GateSpans::default(),
            ring_spans: Vec::new(),
            gate_ranges: Vec::new(),
            gate_rays: Vec::new(),
            cur_spans: Vec::new(),
            prev_spans: Vec::new(),
            spare_spans: Vec::new(),
            changed_spans: Vec::new(),
            row_cols: Vec::new(),
            row_lanes: RowLanes::default(),
            edge_timing: EdgeTiming::default(),
            timing_on: true,
            stats: RenderStats::default(),
            last_full: true,
            depth_only: false,
        }
    }

    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// Skip texture and shading (`log_i` is left at 0): for the depth camera.
    pub fn set_depth_only(&mut self, depth_only: bool) {
        self.depth_only = depth_only;
        self.bg_cache.invalidate();
    }

    /// Time the gates' silhouettes within the render interval (default on; off: every
    /// pixel's change spans the whole interval, as with no [`edge_timing`]). For comparisons.
    pub fn set_edge_timing(&mut self, on: bool) {
        self.timing_on = on;
    }

    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    pub fn stats(&self) -> RenderStats {
        self.stats
    }

    /// Forgets the background cache: the next render is a full one.
    pub fn invalidate(&mut self) {
        self.bg_cache.invalidate();
    }

    /// The last frame and which of its pixels the last render changed.
    pub fn output(&self) -> (&Frame, Changed<'_>) {
        (&self.frame, if self.last_full { Changed::All } else { Changed::Spans(&self.changed_spans) })
    }

    /// Renders the scene from the camera pose `(pos_ned, q_cam_to_ned)`; true if every pixel
    /// was rendered afresh (see [`Self::output`]).
    pub fn render(&mut self, pose: &(Vector3<f64>, UnitQuaternion<f64>), scene: &Scene) -> bool {
        let full = self.refresh_background(pose, scene);
        self.collect_gate_candidates(pose, scene);
        if !full {
            self.restore_background();
        }
        let timing = !self.depth_only && self.timing_on;
        self.cast_gates(scene, timing);
        self.collect_changed_spans(timing);
        self.last_full = full;
        full
    }

    /// Re-renders the background rows the camera has moved too far for into `bg` and the
    /// frame (every row: a full render, when that is all of them or too many poses are kept);
    /// returns whether it was a full render. `bg_spans` are then the rows' pixels.
    fn refresh_background(&mut self, pose: &(Vector3<f64>, UnitQuaternion<f64>), scene: &Scene) -> bool {
        let f_px = self.model.intrinsics.fx.max(self.model.intrinsics.fy);
        let h = self.model.height;
        let stale = self.bg_cache.stale_rows(pose, f_px, self.bg_tolerance_px, &mut self.stale_rows);
        let full =
            self.bg_cache.is_empty() || stale == h || (stale > 0 && self.bg_cache.epochs() >= MAX_EPOCHS);
        self.bg_spans.clear();
        if full {
            self.stale_rows.clear();
            self.stale_rows.push((0, h));
        }
        if stale > 0 || full {
            let rows = &self.stale_rows;
            self.background.render_rows(
                pose,
                scene,
                self.depth_only,
                rows,
                &mut self.bg,
                &mut self.bg_cache.row_min_depth_m,
            );
            self.bg_cache.rendered(pose, rows);
            let w = self.model.width;
            for &(first, end) in rows {
                let r = (first * w) as usize..(end * w) as usize;
                self.frame.log_i[r.clone()].copy_from_slice(&self.bg.log_i[r.clone()]);
                self.frame.depth_m[r.clone()].copy_from_slice(&self.bg.depth_m[r]);
                self.bg_spans.push(Span::new(first * w, end * w));
            }
        }
        if full {
            self.stats.full_renders += 1;
        } else {
            self.stats.incremental_renders += 1;
            self.stats.bg_rows += stale as u64;
        }
        full
    }

    /// Every gate's candidate spans (`ring_spans`, gate g at `gate_ranges[g]`, their union in
    /// `cur_spans`) and rays (`gate_rays`).
    fn collect_gate_candidates(&mut self, pose: &(Vector3<f64>, UnitQuaternion<f64>), scene: &Scene) {
        let (o, q) = pose;
        let q_ned_to_cam = q.inverse();
        let light = q_ned_to_cam * scene.lighting.to_light_ned.into_inner();
        self.ring_spans.clear();
        self.gate_ranges.clear();
        self.gate_rays.clear();
        self.cur_spans.clear();
        for g in &scene.gates {
            let c = q_ned_to_cam * (g.torus.center_ned - o);
            let a = q_ned_to_cam * g.torus.axis_ned.into_inner();
            let start = self.ring_spans.len();
            let rays = self.gate_candidates(c, a, light, g.torus.major_radius_m, g.torus.minor_radius_m);
            let gate = &self.ring_spans[start..];
            self.stats.ring_rays += pixel_count(gate) as u64;
            union_into(&self.cur_spans, gate, &mut self.spare_spans);
            std::mem::swap(&mut self.cur_spans, &mut self.spare_spans);
            self.gate_ranges.push((start, self.ring_spans.len()));
            self.gate_rays.push(rays);
        }
    }

    /// Outside the last render's spans the frame is the background. The first gate writes
    /// every pixel of its spans (hit or background), so only the rest of the last render's
    /// spans is copied back.
    fn restore_background(&mut self) {
        let first = self.gate_ranges.first().map_or(&[][..], |&(a, b)| &self.ring_spans[a..b]);
        difference_into(&self.prev_spans, first, &mut self.spare_spans);
        for s in &self.spare_spans {
            copy_run(&mut self.frame.log_i[s.range()], &self.bg.log_i[s.range()]);
            copy_run(&mut self.frame.depth_m[s.range()], &self.bg.depth_m[s.range()]);
        }
    }

    /// Ray-casts every gate's candidate spans into the frame, one row's spans at a time as
    /// one stream of lanes (spans may cross rows in the every-pixel case: they are cut at row
    /// ends); with `timing`, marks the silhouettes for [`edge_timing`].
    fn cast_gates(&mut self, scene: &Scene, timing: bool) {
        let shade = GateShade::new(&scene.lighting);
        let w = self.model.width;
        if timing {
            self.edge_timing.begin(self.frame.depth_m.len());
        } else {
            self.edge_timing.reset(&mut self.frame);
        }
        for (g, &(a, b)) in self.gate_ranges.iter().enumerate() {
            let mut row = RowCast {
                frame: &mut self.frame,
                bg: (g == 0).then_some(&self.bg),
                bg_depth: &self.bg.depth_m,
                timing: timing.then_some(&mut self.edge_timing),
                rays: &self.gate_rays[g],
                shade: &shade,
                lanes: &mut self.row_lanes,
                depth_only: self.depth_only,
                width: w,
            };
            let cols = &mut self.row_cols;
            cols.clear();
            let mut row_y = 0;
            for s in &self.ring_spans[a..b] {
                let mut start = s.start;
                while start < s.end {
                    let (y, x0) = (start / w, start % w);
                    let end = s.end.min((y + 1) * w);
                    if y != row_y && !cols.is_empty() {
                        self.stats.exact_rays += row.cast(row_y, cols) as u64;
                        cols.clear();
                    }
                    row_y = y;
                    cols.push((x0, x0 + (end - start)));
                    start = end;
                }
            }
            if !cols.is_empty() {
                self.stats.exact_rays += row.cast(row_y, cols) as u64;
            }
        }
    }

    /// The pixels this render changed (`changed_spans`): those a gate covers now or covered
    /// last time, and the re-rendered background rows; with `timing`, the swept pixels' ramps.
    fn collect_changed_spans(&mut self, timing: bool) {
        // Only the pixels a gate covers differ from the background: the candidates' misses at
        // both ends of each span (the conservative margin of `gate_spans`) are trimmed off, so
        // neither the DVS (which would find them unchanged) nor the next render's restoring
        // copies visit them.
        trim_to_hits(&self.cur_spans, &self.frame.depth_m, &self.bg.depth_m, &mut self.spare_spans);
        std::mem::swap(&mut self.cur_spans, &mut self.spare_spans);
        union_into(&self.prev_spans, &self.cur_spans, &mut self.changed_spans);
        if !self.bg_spans.is_empty() {
            union_into(&self.changed_spans, &self.bg_spans, &mut self.spare_spans);
            std::mem::swap(&mut self.changed_spans, &mut self.spare_spans);
        }
        if timing {
            let swept = self.edge_timing.update(
                &self.changed_spans,
                &mut self.frame,
                &self.gate_rays,
                self.model.intrinsics.fx,
            );
            self.stats.swept_px += swept.timed + swept.untimed;
            self.stats.untimed_px += swept.untimed;
        }
        std::mem::swap(&mut self.prev_spans, &mut self.cur_spans);
    }

    /// Appends one gate's candidate spans to `ring_spans`; returns its rays.
    fn gate_candidates(
        &mut self,
        c: Vector3<f64>,
        a: Vector3<f64>,
        light_cam: Vector3<f64>,
        major_m: f64,
        minor_m: f64,
    ) -> RingRays {
        let k = self.model.intrinsics;
        let (w, h) = (self.model.width, self.model.height);
        // Local frame of the torus, expressed in camera coordinates.
        let e1 =
            a.cross(&Vector3::y()).try_normalize(1e-9).unwrap_or_else(|| a.cross(&Vector3::x()).normalize());
        let e2 = a.cross(&e1);
        let view = RingView { center: c, e1, e2, major_m, minor_m };
        self.gate_spans.build(&view, &k, w, h, &mut self.ring_spans);
        let to_local = |v: &Vector3<f64>| Vector3::new(v.dot(&e1), v.dot(&e2), v.dot(&a));
        // Ray direction of pixel (x, y) in the local frame: xn·dx + yn·dy + dz.
        let (dx, dy, dz) = (to_local(&Vector3::x()), to_local(&Vector3::y()), to_local(&Vector3::z()));
        RingRays {
            torus: LocalTorus { major_m, minor_m },
            o: to_local(&(-c)),
            d00: dx * ((0.5 - k.cx) / k.fx) + dy * ((0.5 - k.cy) / k.fy) + dz,
            d_col: dx / k.fx,
            d_row: dy / k.fy,
            light: to_local(&light_cam),
        }
    }
}

/// `dst.copy_from_slice(src)` without a `memmove` call for the short runs the restoring
/// copies mostly are (a few pixels a row where a gate moved off): fixed-size copies of the
/// first and last 8 (or 4) elements, overlapping.
#[inline]
fn copy_run(dst: &mut [f32], src: &[f32]) {
    let n = dst.len();
    assert_eq!(n, src.len(), "copy_run lengths");
    if n > 16 {
        dst.copy_from_slice(src);
    } else if n >= 8 {
        dst[..8].copy_from_slice(&src[..8]);
        dst[n - 8..].copy_from_slice(&src[n - 8..]);
    } else if n >= 4 {
        dst[..4].copy_from_slice(&src[..4]);
        dst[n - 4..].copy_from_slice(&src[n - 4..]);
    } else {
        for (d, s) in dst.iter_mut().zip(src) {
            *d = *s;
        }
    }
}

/// One gate's rows being ray-cast into the frame.
struct RowCast<'a> {
    frame: &'a mut Frame,
    /// The background, for the first gate (which writes every pixel of its spans).
    bg: Option<&'a Frame>,
    /// The background's depth, and where to mark the pixels a gate covers (for the DVS).
    bg_depth: &'a [f32],
    timing: Option<&'a mut EdgeTiming>,
    rays: &'a RingRays,
    shade: &'a GateShade,
    lanes: &'a mut RowLanes,
    depth_only: bool,
    width: u32,
}

impl RowCast<'_> {
    /// Casts columns `cols` of row `y`; returns how many rays took the exact path.
    fn cast(&mut self, y: u32, cols: &[(u32, u32)]) -> usize {
        let row = (y * self.width) as usize..((y + 1) * self.width) as usize;
        let base = self.bg.map(|bg| (&bg.depth_m[row.clone()], &bg.log_i[row.clone()]));
        let (depth, log_i) = (&mut self.frame.depth_m[row.clone()], &mut self.frame.log_i[row.clone()]);
        let exact = if self.depth_only {
            self.rays.cast_row::<false>(y, cols, base, depth, log_i, self.shade, self.lanes)
        } else {
            self.rays.cast_row::<true>(y, cols, base, depth, log_i, self.shade, self.lanes)
        };
        if let Some(t) = self.timing.as_deref_mut() {
            // While the row is in cache.
            for &(x0, x1) in cols {
                let r = row.start + x0 as usize..row.start + x1 as usize;
                t.mark(r.start, &self.frame.depth_m[r.clone()], &self.bg_depth[r]);
            }
        }
        exact
    }
}

/// Copies the normalised `spans` to `out` (cleared first), each trimmed to its first and last
/// pixel whose `depth` is nearer than the background's `bg_depth` (a gate hit there); spans
/// without a hit are dropped. The result is normalised.
fn trim_to_hits(spans: &[Span], depth: &[f32], bg_depth: &[f32], out: &mut Vec<Span>) {
    out.clear();
    for s in spans {
        let r = s.range();
        let hit = |i: &usize| depth[*i] < bg_depth[*i];
        let Some(first) = r.clone().find(hit) else { continue };
        let last = r.rev().find(hit).expect("a first hit, so a last one");
        out.push(Span::new(first as u32, last as u32 + 1));
    }
}

/// Appends `a \ b` to `out` (cleared first); both normalised, and so is the result.
fn difference_into(a: &[Span], b: &[Span], out: &mut Vec<Span>) {
    out.clear();
    let mut j = 0;
    for s in a {
        let mut start = s.start;
        while j < b.len() && b[j].end <= start {
            j += 1;
        }
        let mut k = j;
        while start < s.end {
            if k < b.len() && b[k].start < s.end {
                if b[k].start > start {
                    out.push(Span::new(start, b[k].start));
                }
                start = start.max(b[k].end);
                k += 1;
            } else {
                out.push(Span::new(start, s.end));
                start = s.end;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::camera::span::is_normalized;

    fn spans() -> impl Strategy<Value = Vec<Span>> {
        proptest::collection::vec((0u32..200, 1u32..20), 0..20).prop_map(|v| {
            let mut out = Vec::new();
            let mut sorted: Vec<Span> = v.into_iter().map(|(s, l)| Span::new(s, s + l)).collect();
            sorted.sort_by_key(|s| s.start);
            union_into(&sorted, &[], &mut out);
            out
        })
    }

    proptest! {
        #[test]
        fn difference_removes_exactly_the_second_set(a in spans(), b in spans()) {
            let mut out = Vec::new();
            difference_into(&a, &b, &mut out);
            prop_assert!(is_normalized(&out), "{out:?}");
            let inside = |v: &[Span], p: u32| v.iter().any(|s| s.start <= p && p < s.end);
            for p in 0..260 {
                prop_assert_eq!(inside(&out, p), inside(&a, p) && !inside(&b, p), "pixel {}", p);
            }
        }
    }
}
