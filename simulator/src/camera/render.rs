//! The ray caster: log intensity and depth per pixel of one camera.
//!
//! Output per pixel: `log_i` (natural log of linear intensity, which is what a DVS pixel
//! responds to; [`Frame::intensity`] gives the linear value) and `depth_m` (z along the optical
//! axis, `f32::INFINITY` where nothing is hit). Floor and walls are intersected analytically
//! and textured ([`super::texture`]); the gates go through [`super::ring`].
//!
//! Speed comes from not re-rendering what cannot have changed. The static part (floor,
//! walls, lighting) is rendered into a background cache whenever the camera has moved by more
//! than `bg_tolerance_px` of image motion since the cache was made; otherwise only the pixels
//! a gate covered in the previous frame or may cover now are redone. "May cover" is found by
//! stamping squares along the projected tube centre circle, each as wide as the tube's image
//! plus the spacing of the samples, so that no tube pixel is missed. [`Renderer::render`]
//! reports which pixels changed so that the DVS only visits those.

use nalgebra::{UnitQuaternion, Vector3};

use super::background::Background;
use super::model::CameraModel;
use super::ring::LocalTorus;
use super::scene::Scene;
use super::shade::ShadeLut;
use super::span::{Span, push_merged};

/// One rendered image.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// ln(linear intensity), row-major.
    pub log_i: Vec<f32>,
    /// Depth along the optical axis, m; `INFINITY` where no surface is hit.
    pub depth_m: Vec<f32>,
}

impl Frame {
    pub(super) fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Frame { width, height, log_i: vec![0.0; n], depth_m: vec![f32::INFINITY; n] }
    }

    /// A frame with the given log intensities and no depth (for driving the DVS directly).
    pub fn from_log(width: u32, height: u32, log_i: Vec<f32>) -> Self {
        assert_eq!(log_i.len(), width as usize * height as usize, "frame size");
        let n = log_i.len();
        Frame { width, height, log_i, depth_m: vec![f32::INFINITY; n] }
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
    pub ring_rays: u64,
}

/// Renderer state for one camera: buffers reused from frame to frame.
#[derive(Debug, Clone)]
pub struct Renderer {
    model: CameraModel,
    xn: Vec<f64>,
    yn: Vec<f64>,
    frame: Frame,
    bg: Frame,
    background: Background,
    bg_pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    bg_min_depth_m: f64,
    bg_tolerance_px: f64,
    prev_hits: Vec<u32>,
    hits: Vec<u32>,
    candidates: Vec<(u16, u16)>,
    shade_lut: ShadeLut,
    changed: Vec<u32>,
    changed_spans: Vec<Span>,
    cand_stamp: Vec<u32>,
    chg_stamp: Vec<u32>,
    stamp_id: u32,
    samples: Vec<(f64, f64, f64)>,
    stats: RenderStats,
    last_full: bool,
    depth_only: bool,
}

/// Closest depth at which the gate fast path trusts its sampled outline, m.
const NEAR_M: f64 = 0.05;

impl Renderer {
    /// A renderer for `model`; the background is re-rendered whenever the camera has moved by
    /// more than `bg_tolerance_px` pixels of image motion (0 = on any motion).
    pub fn new(model: CameraModel, bg_tolerance_px: f64) -> Self {
        let k = model.intrinsics;
        let xn = (0..model.width).map(|i| (i as f64 + 0.5 - k.cx) / k.fx).collect();
        let yn = (0..model.height).map(|j| (j as f64 + 0.5 - k.cy) / k.fy).collect();
        let n = model.pixel_count();
        Renderer {
            model,
            xn,
            yn,
            frame: Frame::new(model.width, model.height),
            bg: Frame::new(model.width, model.height),
            background: Background::new(&model),
            bg_pose: None,
            bg_min_depth_m: f64::INFINITY,
            bg_tolerance_px: bg_tolerance_px.max(0.0),
            prev_hits: Vec::new(),
            hits: Vec::new(),
            candidates: Vec::new(),
            shade_lut: ShadeLut::default(),
            changed: Vec::new(),
            changed_spans: Vec::new(),
            cand_stamp: vec![0; n],
            chg_stamp: vec![0; n],
            stamp_id: 0,
            samples: Vec::new(),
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
        self.bg_pose = None;
    }

    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    pub fn stats(&self) -> RenderStats {
        self.stats
    }

    /// Forgets the background cache: the next render is a full one.
    pub fn invalidate(&mut self) {
        self.bg_pose = None;
    }

    /// The last frame and which of its pixels the last render changed.
    pub fn output(&self) -> (&Frame, Changed<'_>) {
        (&self.frame, if self.last_full { Changed::All } else { Changed::Spans(&self.changed_spans) })
    }

    /// Renders the scene from the camera pose `(pos_ned, q_cam_to_ned)`; true if every pixel
    /// was rendered afresh (see [`Self::output`]).
    pub fn render(&mut self, pose: &(Vector3<f64>, UnitQuaternion<f64>), scene: &Scene) -> bool {
        let full = match &self.bg_pose {
            None => true,
            Some((p0, q0)) => {
                let angle = q0.angle_to(&pose.1);
                let shift = (pose.0 - p0).norm() / self.bg_min_depth_m.max(1e-3);
                self.model.intrinsics.fx.max(self.model.intrinsics.fy) * (angle + shift)
                    > self.bg_tolerance_px
                    || (self.bg_tolerance_px == 0.0 && (p0 != &pose.0 || q0 != &pose.1))
            }
        };
        if full {
            self.bg_min_depth_m = self.background.render(pose, scene, self.depth_only, &mut self.bg);
            self.bg_pose = Some(*pose);
            self.frame.log_i.copy_from_slice(&self.bg.log_i);
            self.frame.depth_m.copy_from_slice(&self.bg.depth_m);
            self.stats.full_renders += 1;
        } else {
            self.stats.incremental_renders += 1;
        }
        // Restore what the gates covered last time; remember which pixels that touched.
        self.next_stamp();
        let chg_id = self.stamp_id;
        self.changed.clear();
        std::mem::swap(&mut self.prev_hits, &mut self.hits);
        self.hits.clear();
        if !full {
            for &p in &self.prev_hits {
                let i = p as usize;
                self.frame.log_i[i] = self.bg.log_i[i];
                self.frame.depth_m[i] = self.bg.depth_m[i];
                if self.chg_stamp[i] != chg_id {
                    self.chg_stamp[i] = chg_id;
                    self.changed.push(p);
                }
            }
        }
        let (o, q) = pose;
        let q_ned_to_cam = q.inverse();
        for g in &scene.gates {
            let c = q_ned_to_cam * (g.torus.center_ned - o);
            let a = q_ned_to_cam * g.torus.axis_ned.into_inner();
            let light = q_ned_to_cam * scene.lighting.to_light_ned.into_inner();
            self.render_gate(c, a, light, g.torus.major_radius_m, g.torus.minor_radius_m, scene, chg_id);
        }
        self.changed.sort_unstable();
        self.changed_spans.clear();
        for &p in &self.changed {
            push_merged(&mut self.changed_spans, Span::new(p, p + 1));
        }
        self.last_full = full;
        full
    }

    fn next_stamp(&mut self) {
        self.stamp_id = self.stamp_id.wrapping_add(1);
        if self.stamp_id == 0 {
            self.cand_stamp.fill(0);
            self.chg_stamp.fill(0);
            self.stamp_id = 1;
        }
    }

    /// Stamps candidate pixels along the projected tube and ray-casts them.
    #[allow(clippy::too_many_arguments)]
    fn render_gate(
        &mut self,
        c: Vector3<f64>,
        a: Vector3<f64>,
        light_cam: Vector3<f64>,
        major_m: f64,
        minor_m: f64,
        scene: &Scene,
        chg_id: u32,
    ) {
        let k = self.model.intrinsics;
        let (wi, hi) = (self.model.width as i64, self.model.height as i64);
        // Local frame of the torus, expressed in camera coordinates.
        let e1 =
            a.cross(&Vector3::y()).try_normalize(1e-9).unwrap_or_else(|| a.cross(&Vector3::x()).normalize());
        let e2 = a.cross(&e1);
        let torus = LocalTorus { major_m, minor_m };
        let to_local = |v: &Vector3<f64>| Vector3::new(v.dot(&e1), v.dot(&e2), v.dot(&a));
        let o_l = to_local(&(-c));
        let light_l = to_local(&light_cam);
        let lt = &scene.lighting;
        // Sample the centre circle densely enough that consecutive samples are ≲ a tube apart.
        let z_near = (c.z - major_m).max(NEAR_M);
        let circ_px = std::f64::consts::TAU * major_m * k.fx.max(k.fy) / z_near;
        let tube_px_far = k.fx.max(k.fy) * minor_m / (c.z + major_m).max(NEAR_M);
        let n = (circ_px / tube_px_far.max(2.0)).ceil().clamp(32.0, 16384.0) as usize;
        self.samples.clear();
        let mut all_pixels = false;
        for s in 0..n {
            let phi = std::f64::consts::TAU * s as f64 / n as f64;
            let p = c + (e1 * phi.cos() + e2 * phi.sin()) * major_m;
            if p.z - minor_m < NEAR_M {
                all_pixels = true;
                break;
            }
            let tube_px = k.fx.max(k.fy) * minor_m / (p.z - minor_m);
            self.samples.push((k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy, tube_px));
        }
        self.next_stamp();
        let id = self.stamp_id;
        self.candidates.clear();
        if all_pixels {
            for y in 0..hi as u16 {
                self.candidates.extend((0..wi as u16).map(|x| (x, y)));
            }
        } else {
            // Consecutive squares overlap: columns inside the previous square were stamped by
            // it, so only the rest of each row is visited (same candidates, same order).
            let mut prev = (0i64, -1i64, 0i64, -1i64);
            for s in 0..self.samples.len() {
                let (u, v, tube) = self.samples[s];
                let (un, vn, _) = self.samples[(s + 1) % self.samples.len()];
                let (up, vp, _) = self.samples[(s + self.samples.len() - 1) % self.samples.len()];
                let gap =
                    ((un - u).powi(2) + (vn - v).powi(2)).max((up - u).powi(2) + (vp - v).powi(2)).sqrt();
                let h = tube + 0.5 * gap + 1.5;
                let (x0, x1) = (((u - h).floor() as i64).max(0), ((u + h).ceil() as i64).min(wi - 1));
                let (y0, y1) = (((v - h).floor() as i64).max(0), ((v + h).ceil() as i64).min(hi - 1));
                let (px0, px1, py0, py1) = prev;
                for y in y0..=y1 {
                    let row = (y * wi) as usize;
                    let (skip0, skip1) = if y >= py0 && y <= py1 { (px0, px1) } else { (x1 + 1, x1) };
                    let left = x0..=x1.min(skip0 - 1);
                    let right = x0.max(skip1 + 1)..=x1;
                    for x in left.chain(right) {
                        let idx = row + x as usize;
                        if self.cand_stamp[idx] != id {
                            self.cand_stamp[idx] = id;
                            self.candidates.push((x as u16, y as u16));
                        }
                    }
                }
                prev = (x0, x1, y0, y1);
            }
        }
        // Ray direction in the local frame is affine in (xn, yn): d = xn·dx + yn·dy + dz.
        let (dx, dy, dz) = (to_local(&Vector3::x()), to_local(&Vector3::y()), to_local(&Vector3::z()));
        let w = self.model.width as usize;
        self.stats.ring_rays += self.candidates.len() as u64;
        self.shade_lut.prepare(lt);
        for &(col, row) in &self.candidates {
            let i = row as usize * w + col as usize;
            let d = dx * self.xn[col as usize] + dy * self.yn[row as usize] + dz;
            let Some(hit) = torus.intersect(&o_l, &d) else { continue };
            if hit.t as f32 >= self.frame.depth_m[i] {
                continue;
            }
            self.frame.log_i[i] = self.shade_lut.log_i(lt, hit.normal.dot(&light_l));
            self.frame.depth_m[i] = hit.t as f32;
            let p = i as u32;
            self.hits.push(p);
            if self.chg_stamp[i] != chg_id {
                self.chg_stamp[i] = chg_id;
                self.changed.push(p);
            }
        }
    }
}
