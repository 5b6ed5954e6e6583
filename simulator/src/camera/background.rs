//! The static part of the scene: floor, walls and sky, ray-cast for every pixel.
//!
//! The floor is the plane `down = floor_down_m`, the walls axis-aligned boxes; both are
//! textured ([`super::texture`]) and lit by the scene's constant lighting (ambient + one
//! distant light, Lambertian). Rays that hit nothing see the sky's constant intensity and
//! get infinite depth. [`super::render::Renderer`] caches this image and re-renders it only
//! when the camera has moved.
//!
//! Row by row (`rows`): the ray direction is affine in the column, so a row needs only its
//! centre direction; the reciprocal directions and the floor are computed for the whole row,
//! then each box is slab-tested over just the columns that can hit it (found exactly, per
//! row, in f64, from per-corner coefficients set up once per render: `rows::BoxRows`),
//! nearest-surface choice by compare-and-select; all in f32, which LLVM vectorises (depth
//! ≈ 3e-7 relative). Then each run of pixels seeing one face (runs found 16 codes at a time)
//! is textured (`surface`: lattice tables instead of per-pixel hashing, `fast_ln` instead of
//! `ln`). The result is the same image as the exact f64 per-pixel reference kept in the tests
//! (`reference`): depth within 1e-5 relative, log intensity within 1e-3 (bar pixels whose
//! centre lies within ~1 µm of a checker or face edge).
//!
//! Performance (`cargo bench -p neuronav-sim --bench background_core`, CPU time on one core
//! of a shared 2-core x86-64-v3 VM (AMD EPYC, AVX2), best of seven; default room seen from
//! 1.5 m up), per pixel of a full render:
//!
//! | camera   | textured + ln              | depth only                 |
//! |----------|----------------------------|----------------------------|
//! | 346×260  | 5.5 ns (round 1: 12; was 74) | 1.4 ns (round 1: 3–4; was 28) |
//! | 1280×720 | 5.4 ns (round 1: 8–11; was 78) | 1.3 ns (round 1: 1.5–3; was 26) |
//!
//! Depth only is well inside the ~4 ns/pixel budget; the textured render is at about the
//! ~5 ns target: ≈ 1.5 ns of geometry plus ≈ 4 ns of texture, of which the table loads (two
//! octaves, lane by lane: no gathers without unsafe intrinsics) are ≈ 1.5 ns. Going further
//! would take per-cell rather than per-pixel table work along a row.

mod rows;
mod surface;

#[cfg(test)]
mod reference;

use nalgebra::{UnitQuaternion, Vector3};

use super::model::CameraModel;
use super::render::Frame;
use super::scene::Scene;
use super::simd;
use super::texture;
use surface::{Face, TexFunc};

/// Per-camera state of the background renderer: geometry, row scratch and texture tables.
#[derive(Debug, Clone)]
pub struct Background {
    model: CameraModel,
    /// Normalised image coordinates of the pixel centres' columns (f32, the row kernels'
    /// input) and rows (f64, combined with the pose per row).
    xn: Vec<f32>,
    yn: Vec<f64>,
    inv: [Vec<f32>; 3],
    t: Vec<f32>,
    code: Vec<u32>,
    boxes: Vec<BoxRel>,
    /// Index into `boxes` of wall `k`.
    box_of_code: Vec<u32>,
    funcs: Vec<TexFunc>,
    faces: Vec<Face>,
    scratch: Box<surface::Scratch>,
    /// Per-row nearest depths of a whole render (scratch of [`Self::render`]).
    row_min: Vec<f32>,
}

/// A wall box relative to the camera, for one render.
#[derive(Debug, Clone, Copy)]
struct BoxRel {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Code of its first face, `2 + 6·k`.
    code: u32,
    /// Its per-row column ranges.
    rows: rows::BoxRows,
}

impl Background {
    pub fn new(model: &CameraModel) -> Self {
        let k = model.intrinsics;
        let xn = (0..model.width).map(|i| ((i as f64 + 0.5 - k.cx) / k.fx) as f32).collect();
        let yn = (0..model.height).map(|j| (j as f64 + 0.5 - k.cy) / k.fy).collect();
        let w = model.width as usize;
        Background {
            model: *model,
            xn,
            yn,
            inv: [vec![0.0; w], vec![0.0; w], vec![0.0; w]],
            t: vec![0.0; w],
            code: vec![0; w],
            boxes: Vec::new(),
            box_of_code: Vec::new(),
            funcs: Vec::new(),
            faces: Vec::new(),
            scratch: Box::default(),
            row_min: Vec::new(),
        }
    }

    /// Renders floor, walls and sky seen from `pose` into `out` (log intensity left at 0 when
    /// `depth_only`); returns the nearest depth in the image, m.
    pub fn render(
        &mut self,
        pose: &(Vector3<f64>, UnitQuaternion<f64>),
        scene: &Scene,
        depth_only: bool,
        out: &mut Frame,
    ) -> f64 {
        let mut row_min = std::mem::take(&mut self.row_min);
        row_min.resize(self.model.height as usize, 0.0);
        self.render_rows(pose, scene, depth_only, &[(0, self.model.height)], out, &mut row_min);
        let min = row_min.iter().fold(f32::INFINITY, |m, &d| m.min(d));
        self.row_min = row_min;
        min as f64
    }

    /// Renders the rows `rows` (ranges `first..end`, each within the image) of what
    /// [`Self::render`] renders into the same rows of `out`, and each such row's nearest depth
    /// (m) into `row_min_depth_m` (one entry per image row); the other rows are left as they
    /// are. A row comes out the same whichever rows are rendered with it.
    pub fn render_rows(
        &mut self,
        pose: &(Vector3<f64>, UnitQuaternion<f64>),
        scene: &Scene,
        depth_only: bool,
        rows: &[(u32, u32)],
        out: &mut Frame,
        row_min_depth_m: &mut [f32],
    ) {
        let (o, q) = pose;
        let rot = q.to_rotation_matrix();
        let m = rot.matrix();
        let (c0, c1, c2) = (m.column(0).into_owned(), m.column(1).into_owned(), m.column(2).into_owned());
        let floor_h = (o.z < scene.floor_down_m).then_some((scene.floor_down_m - o.z) as f32);
        self.prepare(o, [[c2.x, c2.y, c2.z], [c1.x, c1.y, c1.z], [c0.x, c0.y, c0.z]], scene, depth_only);
        let sky_log = scene.lighting.sky_intensity.ln() as f32;
        let c32 = [c0.x as f32, c0.y as f32, c0.z as f32];
        let frame = RowFrame { o, c: [c0, c1, c2], c32, floor_h, sky_log, depth_only };
        for &(first, end) in rows {
            rows_simd(self, &frame, first..end, out, row_min_depth_m);
        }
    }

    /// Per-render set-up: the boxes relative to the camera, the faces' shading and the
    /// texture functions' tables.
    /// `cam`: the optical, down and right axes (NED).
    fn prepare(&mut self, o: &Vector3<f64>, cam: [[f64; 3]; 3], scene: &Scene, depth_only: bool) {
        let axis = Vector3::from(cam[0]);
        let light = &scene.lighting;
        let l = light.to_light_ned.into_inner();
        let fx = self.model.intrinsics.fx;
        let nf = 1 + 3 * scene.walls.len();
        self.funcs.resize_with(nf, TexFunc::default);
        self.faces.clear();
        // Code 0 (sky) has no face; code 1 is the floor.
        self.faces.push(Face::default());
        let floor_shade = light.ambient + light.diffuse * (-l.z).max(0.0);
        self.faces.push(Face { func: 0, clamp: 0.0, shade_log: floor_shade.ln() as f32 });
        if !depth_only && o.z < scene.floor_down_m {
            self.funcs[0].prepare(
                scene.floor_texture_seed,
                [0, 1, 2],
                o,
                &[scene.floor_down_m - o.z],
                None,
                fx,
            );
        }
        self.boxes.clear();
        self.box_of_code.clear();
        for (k, wall) in scene.walls.iter().enumerate() {
            let (lo, hi) = (wall.aabb.min_ned - o, wall.aabb.max_ned - o);
            let base = 2 + 6 * k as u32;
            for axis in 0..3 {
                let n_dot_l = l[axis];
                // Code order: `neg` = 0 (normal −axis), then 1 (normal +axis).
                for sign in [-1.0, 1.0] {
                    let shade = light.ambient + light.diffuse * (sign * n_dot_l).max(0.0);
                    self.faces.push(Face {
                        func: 1 + 3 * k + axis,
                        clamp: 1e-3,
                        shade_log: shade.ln() as f32,
                    });
                }
            }
            // Inside the box: the reference never sees it (its entry lies behind the camera).
            // Wholly behind the image plane: no ray (z-depth t > 0) reaches it.
            let behind = (0..8).all(|i| {
                let corner = Vector3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                );
                corner.dot(&axis) <= 0.0
            });
            if behind || (0..3).all(|a| lo[a] < 0.0 && hi[a] > 0.0) {
                continue;
            }
            self.box_of_code.resize(k + 1, u32::MAX);
            self.box_of_code[k] = self.boxes.len() as u32;
            let (lo, hi) = ([lo.x, lo.y, lo.z], [hi.x, hi.y, hi.z]);
            let rows = rows::BoxRows::new(cam[0], cam[1], cam[2], lo, hi);
            self.boxes.push(BoxRel { lo, hi, code: base, rows });
            if depth_only {
                continue;
            }
            for axis in 0..3 {
                let axes = match axis {
                    0 => [1, 2, 0],
                    1 => [0, 2, 1],
                    _ => [0, 1, 2],
                };
                let (amin, amax) = (wall.aabb.min_ned, wall.aabb.max_ned);
                let extent = [[amin[axes[0]], amax[axes[0]]], [amin[axes[1]], amax[axes[1]]]];
                let heights = [lo[axis].abs(), hi[axis].abs()];
                self.funcs[1 + 3 * k + axis].prepare(wall.texture_seed, axes, o, &heights, Some(extent), fx);
            }
        }
    }
}

/// What the row loop needs of one render's pose.
struct RowFrame<'a> {
    o: &'a Vector3<f64>,
    /// The camera's right, down and optical axes (NED), and the right axis in f32.
    c: [Vector3<f64>; 3],
    c32: [f32; 3],
    floor_h: Option<f32>,
    sky_log: f32,
    depth_only: bool,
}

simd::dispatch! {
    /// [`rows_body`], vectorised for this CPU ([`simd`]).
    fn rows_simd(
        bg: &mut Background,
        fr: &RowFrame<'_>,
        rows: std::ops::Range<u32>,
        out: &mut Frame,
        row_min_depth_m: &mut [f32],
    ) => rows_body
}

/// The row loop of [`Background::render_rows`] over `rows`: geometry, then texture, row by
/// row, and each row's nearest depth, m.
#[inline(always)]
fn rows_body(
    bg: &mut Background,
    fr: &RowFrame<'_>,
    rows: std::ops::Range<u32>,
    out: &mut Frame,
    row_min_depth_m: &mut [f32],
) {
    let RowFrame { o, c: [c0, c1, c2], c32, floor_h, sky_log, depth_only } = *fr;
    let fx = bg.model.intrinsics.fx;
    let k = bg.model.intrinsics;
    let w = bg.model.width as usize;
    let (first, end) = (rows.start as usize, rows.end as usize);
    for (j, &yn) in bg.yn.iter().enumerate().take(end).skip(first) {
        let row = c2 + c1 * yn;
        let r32 = [row.x as f32, row.y as f32, row.z as f32];
        rows::start_row(r32, c32, &bg.xn, floor_h, &mut bg.inv, &mut bg.t, &mut bg.code);
        for b in &bg.boxes {
            let Some((x_lo, x_hi)) = b.rows.x_range(yn) else { continue };
            // Columns whose centre x_n = (i + 0.5 − cx)/fx lies in the range, ±1 column.
            let col = |x: f64| (x * k.fx + k.cx - 0.5).clamp(-2.0, w as f64 + 2.0);
            let a = (col(x_lo).floor() - 1.0).max(0.0) as usize;
            let e = ((col(x_hi).ceil() + 2.0).max(0.0) as usize).min(w);
            if a >= e {
                continue;
            }
            let lo = [b.lo[0] as f32, b.lo[1] as f32, b.lo[2] as f32];
            let hi = [b.hi[0] as f32, b.hi[1] as f32, b.hi[2] as f32];
            let inv = [&bg.inv[0][a..e], &bg.inv[1][a..e], &bg.inv[2][a..e]];
            rows::box_pass(inv, lo, hi, b.code, &mut bg.t[a..e], &mut bg.code[a..e]);
        }
        row_min_depth_m[j] = rows::min_of(&bg.t);
        let base = j * w;
        out.depth_m[base..base + w].copy_from_slice(&bg.t);
        let log_row = &mut out.log_i[base..base + w];
        if depth_only {
            log_row.fill(0.0);
            continue;
        }
        // Runs of one surface code; a box's run is split by entry face first.
        let mut a = 0;
        while a < w {
            let code = bg.code[a];
            let e = run_end(&bg.code, a, w);
            if code >= 2 {
                let b = &bg.boxes[bg.box_of_code[((code - 2) / 6) as usize] as usize];
                let lo = [b.lo[0] as f32, b.lo[1] as f32, b.lo[2] as f32];
                let hi = [b.hi[0] as f32, b.hi[1] as f32, b.hi[2] as f32];
                let inv = [&bg.inv[0][a..e], &bg.inv[1][a..e], &bg.inv[2][a..e]];
                rows::entry_face(inv, lo, hi, &mut bg.code[a..e]);
            }
            let mut s = a;
            while s < e {
                let code = bg.code[s];
                let f = run_end(&bg.code, s, e);
                if code == 0 {
                    log_row[s..f].fill(sky_log);
                } else {
                    let face = &bg.faces[code as usize];
                    let func = &bg.funcs[face.func];
                    if func.tabulated {
                        let (xn, t) = (&bg.xn[s..f], &bg.t[s..f]);
                        surface::shade_run(
                            func,
                            face,
                            (r32, c32),
                            fx as f32,
                            xn,
                            t,
                            &mut bg.scratch,
                            &mut log_row[s..f],
                        );
                    } else {
                        for (i, (v, &t)) in log_row[s..f].iter_mut().zip(&bg.t[s..f]).enumerate() {
                            let xn = ((s + i) as f64 + 0.5 - k.cx) / k.fx;
                            *v = exact_log(face, func, o, &(row + c0 * xn), t as f64, fx);
                        }
                    }
                }
                s = f;
            }
            a = e;
        }
    }
}

/// End of the run of equal codes starting at `a`, at most `end`. Blocks of 16 codes are
/// compared without an early exit (vectorised), then the first differing code is found in
/// the block that has one: runs are tens to hundreds of pixels long.
#[inline]
fn run_end(code: &[u32], a: usize, end: usize) -> usize {
    let c = code[a];
    let s = &code[a..end];
    let mut blocks = s.chunks_exact(16);
    let mut base = a;
    for b in &mut blocks {
        if b.iter().fold(false, |m, &x| m | (x != c)) {
            return base + b.iter().position(|&x| x != c).unwrap_or(16);
        }
        base += 16;
    }
    blocks.remainder().iter().position(|&x| x != c).map_or(end, |n| base + n)
}

/// The reference's texture and shading of one pixel (f64, hashing per pixel): for texture
/// functions whose region is too large to tabulate.
fn exact_log(face: &Face, func: &TexFunc, o: &Vector3<f64>, d: &Vector3<f64>, t: f64, fx: f64) -> f32 {
    let p = o + d * t;
    let [s_ax, t_ax, n_ax] = func.axes;
    let dd = d.norm_squared();
    let den = d[n_ax].abs().max(face.clamp as f64 * dd.sqrt());
    let foot = t * dd / (fx * den);
    let alb = texture::albedo(func.seed, p[s_ax], p[t_ax], foot);
    (alb as f32).ln() + face.shade_log
}

#[cfg(test)]
mod tests {
    use nalgebra::{UnitQuaternion, Vector3};

    use super::reference::Reference;
    use super::*;
    use crate::camera::model::Intrinsics;
    use crate::vehicle::VehicleState;
    use crate::world::geometry::Aabb;
    use crate::world::{GateConfig, RoomConfig, Wall, World, WorldConfig};

    fn room() -> Scene {
        let world = World::new(&WorldConfig {
            gates: vec![GateConfig::at_depth(2.0)],
            room: Some(RoomConfig::default()),
            walls: vec![],
            texture_seed: 9,
        })
        .unwrap();
        Scene::from_world_at(&world, 0.0)
    }

    fn pose(
        cam: &CameraModel,
        pos: Vector3<f64>,
        rpy: (f64, f64, f64),
    ) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let mut st = VehicleState::at_rest(pos);
        st.att_frd_to_ned = UnitQuaternion::from_euler_angles(rpy.0, rpy.1, rpy.2);
        cam.pose_in_world(&st)
    }

    fn blank(cam: &CameraModel) -> Frame {
        Frame::new(cam.width, cam.height)
    }

    /// Renders with both and checks depth (1e-5 relative), log intensity (1e-3) and the nearest
    /// depth; returns (pixels compared, pixels whose log intensity differs by more).
    fn agree(cam: &CameraModel, p: &(Vector3<f64>, UnitQuaternion<f64>), scene: &Scene, bg: &mut Background) {
        for depth_only in [false, true] {
            let (mut fast, mut exact) = (blank(cam), blank(cam));
            let zf = bg.render(p, scene, depth_only, &mut fast);
            let ze = Reference::render(cam, p, scene, depth_only, &mut exact);
            assert!((zf - ze).abs() <= 1e-5 * ze.abs().max(1e-3) || zf == ze, "nearest depth {zf} vs {ze}");
            let n = fast.depth_m.len();
            let mut surface_mismatch = 0;
            let mut log_mismatch = 0;
            let mut worst_log: f32 = 0.0;
            for i in 0..n {
                let (a, b) = (fast.depth_m[i], exact.depth_m[i]);
                if a.is_finite() != b.is_finite() || (a - b).abs() > 1e-5 * b.abs().max(1e-6) {
                    surface_mismatch += 1;
                    continue;
                }
                let dl = (fast.log_i[i] - exact.log_i[i]).abs();
                if dl > 1e-3 {
                    log_mismatch += 1;
                } else {
                    worst_log = worst_log.max(dl);
                }
            }
            // Pixels on a face edge may pick the neighbouring face (f32 vs f64); a pixel
            // centre within ~1 µm of a checker edge may take the other square.
            assert!(surface_mismatch * 10_000 <= n, "{surface_mismatch} of {n} pixels see another surface");
            assert!(log_mismatch * 2_000 <= n, "{log_mismatch} of {n} pixels differ by > 1e-3 in ln");
            // f32 surface coordinates (~3e-7 relative) move the noise by up to ~1e-4 ln (4e-5
            // seen).
            assert!(worst_log < 1e-4, "typical log intensity difference {worst_log}");
            if depth_only {
                assert!(fast.log_i.iter().all(|&v| v == 0.0));
            }
        }
    }

    #[test]
    fn matches_the_exact_renderer_in_the_room() {
        let scene = room();
        for cam in [CameraModel::davis346(), CameraModel::vga640()] {
            let mut bg = Background::new(&cam);
            for (pos, rpy) in [
                (Vector3::new(0.0, 0.0, -1.5), (0.0, 0.0, 0.0)),
                (Vector3::new(0.3, -1.2, -1.4), (0.05, -0.1, 0.4)),
                (Vector3::new(1.0, 2.0, -3.5), (-0.3, 0.6, 2.0)),
                (Vector3::new(-2.0, 4.5, -0.2), (0.0, -1.2, -1.5)),
                (Vector3::new(0.0, 0.0, -0.01), (0.0, 0.3, 3.0)),
            ] {
                agree(&cam, &pose(&cam, pos, rpy), &scene, &mut bg);
            }
        }
    }

    #[test]
    fn matches_the_exact_renderer_over_open_floor_far_from_the_origin() {
        let mut scene = room();
        scene.walls.clear();
        let cam = CameraModel::hd1280();
        let mut bg = Background::new(&cam);
        for (pos, rpy) in [
            (Vector3::new(0.0, 0.0, -1.5), (0.0, -0.2, 0.0)),
            (Vector3::new(0.0, 0.0, -12.0), (0.1, -0.6, 0.7)),
            (Vector3::new(-3170.25, 4012.5, -2.0), (0.0, -0.3, -2.5)),
        ] {
            agree(&cam, &pose(&cam, pos, rpy), &scene, &mut bg);
        }
        // A wall 5 km from the origin, seen from up close and at a grazing angle.
        scene.walls.push(Wall {
            aabb: Aabb {
                min_ned: Vector3::new(5000.0, -30.0, -20.0),
                max_ned: Vector3::new(5000.5, 30.0, 0.0),
            },
            texture_seed: 5,
        });
        let cam = CameraModel::vga640();
        let mut bg = Background::new(&cam);
        agree(&cam, &pose(&cam, Vector3::new(4998.0, 1.0, -1.5), (0.0, 0.0, 0.2)), &scene, &mut bg);
        agree(&cam, &pose(&cam, Vector3::new(4999.0, -25.0, -1.5), (0.0, 0.0, 1.4)), &scene, &mut bg);
    }

    #[test]
    fn long_lens_falls_back_to_the_exact_texture_and_still_matches() {
        // fx = 4000 px: the fine octave's active region is too large to tabulate.
        let cam = CameraModel::new(200, 150, Intrinsics { fx: 4000.0, fy: 4000.0, cx: 100.0, cy: 75.0 });
        let mut scene = room();
        scene.walls.clear();
        scene.walls.push(Wall {
            aabb: Aabb {
                min_ned: Vector3::new(-500.0, 200.0, -600.0),
                max_ned: Vector3::new(500.0, 201.0, 0.0),
            },
            texture_seed: 2,
        });
        let mut bg = Background::new(&cam);
        let p = pose(&cam, Vector3::new(0.0, 0.0, -100.0), (0.0, 0.0, 1.5));
        agree(&cam, &p, &scene, &mut bg);
        assert!(bg.funcs.iter().any(|f| !f.tabulated), "the fallback was exercised");
    }

    #[test]
    fn run_end_finds_the_first_different_code() {
        let mut s = 0x9e37_79b9_u32;
        let mut code = Vec::new();
        for _ in 0..300 {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            // Runs of 1 to 64 codes of 0..4.
            code.extend(std::iter::repeat_n(s % 4, (s >> 8) as usize % 64 + 1));
        }
        for a in 0..code.len() {
            for end in [code.len(), (a + 1).max(code.len() / 2), a + 1, (a + 17).min(code.len())] {
                if end <= a {
                    continue;
                }
                let naive = (a..end).find(|&i| code[i] != code[a]).unwrap_or(end);
                assert_eq!(run_end(&code, a, end), naive, "{a}..{end}");
            }
        }
    }

    #[test]
    fn output_does_not_depend_on_what_was_rendered_before() {
        let scene = room();
        let cam = CameraModel::davis346();
        let (a, b) = (
            pose(&cam, Vector3::new(0.0, 0.0, -1.5), (0.0, 0.0, 0.0)),
            pose(&cam, Vector3::new(2.0, 3.0, -0.5), (0.1, -0.4, 1.0)),
        );
        let mut warm = Background::new(&cam);
        let mut f1 = blank(&cam);
        warm.render(&a, &scene, false, &mut f1);
        warm.render(&b, &scene, false, &mut f1);
        let mut fresh = Background::new(&cam);
        let mut f2 = blank(&cam);
        fresh.render(&b, &scene, false, &mut f2);
        assert_eq!(f1, f2);
    }
}
