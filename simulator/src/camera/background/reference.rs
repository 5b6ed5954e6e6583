//! The exact background renderer the fast one replaced (f64 per pixel, texture hashed per
//! pixel, `ln` per pixel), kept as the tests' reference.

use nalgebra::{UnitQuaternion, Vector3};

use super::super::model::CameraModel;
use super::super::render::Frame;
use super::super::scene::Scene;
use super::super::texture;

pub struct Reference;

impl Reference {
    /// Renders floor, walls and sky seen from `pose` into `out` (log intensity left at 0 when
    /// `depth_only`); returns the nearest depth in the image, m.
    pub fn render(
        model: &CameraModel,
        pose: &(Vector3<f64>, UnitQuaternion<f64>),
        scene: &Scene,
        depth_only: bool,
        out: &mut Frame,
    ) -> f64 {
        let (o, q) = pose;
        let r = q.to_rotation_matrix();
        let (c0, c1, c2) = (
            r.matrix().column(0).into_owned(),
            r.matrix().column(1).into_owned(),
            r.matrix().column(2).into_owned(),
        );
        let light = &scene.lighting;
        let l = light.to_light_ned.into_inner();
        let floor_shade = light.ambient + light.diffuse * (-l.z).max(0.0);
        let sky_log = light.sky_intensity.ln() as f32;
        let fx = model.intrinsics.fx;
        let w = model.width as usize;
        let k = model.intrinsics;
        let xn: Vec<f64> = (0..model.width).map(|i| (i as f64 + 0.5 - k.cx) / k.fx).collect();
        let yn: Vec<f64> = (0..model.height).map(|j| (j as f64 + 0.5 - k.cy) / k.fy).collect();
        let mut min_depth = f64::INFINITY;
        for (j, &yn) in yn.iter().enumerate() {
            let row = c2 + c1 * yn;
            for (i, &xn) in xn.iter().enumerate() {
                let d = row + c0 * xn;
                // Nearest surface first (floor = None, wall k = Some((k, axis, sign))), then
                // texture and shade only that one.
                let mut best_t = f64::INFINITY;
                let mut best: Option<Option<(usize, usize, f64)>> = None;
                if d.z > 1e-12 && o.z < scene.floor_down_m {
                    best_t = (scene.floor_down_m - o.z) / d.z;
                    best = Some(None);
                }
                let inv_d = Vector3::new(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
                for (k, wall) in scene.walls.iter().enumerate() {
                    if let Some((t, axis, sign)) = ray_box(o, &inv_d, &wall.aabb.min_ned, &wall.aabb.max_ned)
                        && t < best_t
                    {
                        best_t = t;
                        best = Some(Some((k, axis, sign)));
                    }
                }
                let value = match best {
                    _ if depth_only => 0.0,
                    None => sky_log as f64,
                    Some(None) => {
                        let p = o + d * best_t;
                        let foot = best_t * d.norm_squared() / (fx * d.z);
                        ((texture::albedo(scene.floor_texture_seed, p.x, p.y, foot) * floor_shade) as f32)
                            .ln() as f64
                    }
                    Some(Some((k, axis, sign))) => {
                        let p = o + d * best_t;
                        let (s, tt) = match axis {
                            0 => (p.y, p.z),
                            1 => (p.x, p.z),
                            _ => (p.x, p.y),
                        };
                        let mut n = Vector3::zeros();
                        n[axis] = sign;
                        let cos = (d[axis] * sign).abs() / d.norm();
                        let foot = best_t * d.norm() / (fx * cos.max(1e-3));
                        let alb = texture::albedo(scene.walls[k].texture_seed, s, tt, foot);
                        ((alb * (light.ambient + light.diffuse * n.dot(&l).max(0.0))) as f32).ln() as f64
                    }
                };
                let idx = j * w + i;
                out.log_i[idx] = value as f32;
                out.depth_m[idx] = best_t as f32;
                min_depth = min_depth.min(best_t);
            }
        }
        min_depth
    }
}

/// Entry of the ray `o + t·d` into a box, given `inv_d = 1/d` per component (±∞ for a zero
/// component): `(t, axis of the entry face, outward sign)`.
#[inline(always)]
fn ray_box(
    o: &Vector3<f64>,
    inv_d: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> Option<(f64, usize, f64)> {
    let mut t_in = f64::NEG_INFINITY;
    let mut t_out = f64::INFINITY;
    let mut axis = 0;
    let mut sign = 0.0;
    for k in 0..3 {
        // With inv_d = ±∞ the slab is all or nothing (NaN from 0·∞ rejects via the compares).
        let a = (lo[k] - o[k]) * inv_d[k];
        let b = (hi[k] - o[k]) * inv_d[k];
        let (t0, t1) = (a.min(b), a.max(b));
        if t0 > t_in {
            t_in = t0;
            axis = k;
            sign = if a > b { 1.0 } else { -1.0 };
        }
        t_out = t_out.min(t1);
    }
    (t_in <= t_out && t_in > 0.0).then_some((t_in, axis, sign))
}
