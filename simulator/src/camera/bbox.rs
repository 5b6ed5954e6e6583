//! A gate's bounding box in a camera's image, for the ground truth: the box of the part of
//! the ring that falls inside the image.
//!
//! The ring's surface is tiled with quads (180 steps around the ring × 16 around the tube,
//! the tube's polygon pushed out so that it contains the tube's circle), each quad is clipped
//! to the camera's view frustum (in front of a near plane and inside the four planes through
//! the optical centre and the image's borders), and the box is that of the clipped quads'
//! projected corners. So it is within a few hundredths of a pixel of the silhouette's box
//! where the whole ring is in view, it ends where the ring leaves the image (not where the
//! ring's off-image parts would project), and it is `None` when no part of the ring is in
//! the image — also when the ring surrounds the field of view, as it does just before the
//! camera flies through it.
//!
//! Image coordinates are continuous: pixel `(x, y)` covers `[x, x + 1) × [y, y + 1)`, so the
//! whole image is `(0, 0)`–`(width, height)`.

use nalgebra::{UnitQuaternion, Vector3};
use neuronav_protocol::monitor::BBoxPx;

use super::model::CameraModel;
use crate::world::geometry::Torus;

/// Steps around the ring.
const RING_STEPS: usize = 180;
/// Steps around the tube.
const TUBE_STEPS: usize = 16;
/// Near plane, m in front of the optical centre.
const NEAR_M: f64 = 1e-3;
/// Most corners a quad has after clipping by five planes.
const MAX_CORNERS: usize = 4 + 5;

/// The gate's bounding box in pixel coordinates of `model` seen from `pose`
/// (`(pos_ned, q_cam_to_ned)`); `None` when no part of the ring is inside the image.
pub fn gate_bbox_px(
    model: &CameraModel,
    pose: &(Vector3<f64>, UnitQuaternion<f64>),
    torus: &Torus,
) -> Option<BBoxPx> {
    let frustum = Frustum::new(model);
    let surface = Surface::new(pose, torus);
    let mut b = Bounds::default();
    // Rows of corners around the tube, one per ring step, with their outcodes; each corner
    // in the frustum is projected once, only quads that straddle a plane are clipped.
    let row = |s: usize| {
        let pts = surface.row(s % RING_STEPS);
        let mut codes = [0u8; TUBE_STEPS];
        for (c, p) in codes.iter_mut().zip(&pts) {
            *c = frustum.outside(p);
        }
        (pts, codes)
    };
    let first = row(0);
    let mut prev = first;
    for s in 0..RING_STEPS {
        let next = if s + 1 == RING_STEPS { first } else { row(s + 1) };
        for (p, _) in prev.0.iter().zip(prev.1).filter(|(_, c)| *c == 0) {
            b.add(model, p);
        }
        for k in 0..TUBE_STEPS {
            let k1 = (k + 1) % TUBE_STEPS;
            let codes = [prev.1[k], next.1[k], next.1[k1], prev.1[k1]];
            let (all, any) = codes.iter().fold((u8::MAX, 0), |(a, o), &c| (a & c, o | c));
            if all == 0 && any != 0 {
                let quad = [prev.0[k], next.0[k], next.0[k1], prev.0[k1]];
                frustum.clip(&quad).iter().for_each(|p| b.add(model, p));
            }
        }
        prev = next;
    }
    b.clipped_to(model)
}

/// The ring's surface in the camera's optical frame.
struct Surface {
    centre: Vector3<f64>,
    axis: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    major_m: f64,
    /// `(cos, sin)` of the tube steps, times the tube's radius pushed out so that its
    /// polygon contains the tube's circle.
    tube: [(f64, f64); TUBE_STEPS],
}

impl Surface {
    fn new(pose: &(Vector3<f64>, UnitQuaternion<f64>), torus: &Torus) -> Self {
        let to_cam = pose.1.inverse();
        let axis = to_cam * torus.axis_ned.into_inner();
        let e1 = axis
            .cross(&Vector3::y())
            .try_normalize(1e-9)
            .unwrap_or_else(|| axis.cross(&Vector3::x()).normalize());
        Surface {
            centre: to_cam * (torus.center_ned - pose.0),
            axis,
            e1,
            e2: axis.cross(&e1),
            major_m: torus.major_radius_m,
            tube: std::array::from_fn(|k| {
                let r = torus.minor_radius_m / (std::f64::consts::PI / TUBE_STEPS as f64).cos();
                let (sin, cos) = (std::f64::consts::TAU * k as f64 / TUBE_STEPS as f64).sin_cos();
                (cos * r, sin * r)
            }),
        }
    }

    /// The corners around the tube at ring step `s`.
    fn row(&self, s: usize) -> [Vector3<f64>; TUBE_STEPS] {
        let (sin, cos) = (std::f64::consts::TAU * s as f64 / RING_STEPS as f64).sin_cos();
        let radial = self.e1 * cos + self.e2 * sin;
        let centre = self.centre + radial * self.major_m;
        let mut pts = [Vector3::zeros(); TUBE_STEPS];
        for (p, &(c, s)) in pts.iter_mut().zip(&self.tube) {
            *p = centre + radial * c + self.axis * s;
        }
        pts
    }
}

/// The view frustum as five half-spaces `n·p ≥ d` in the optical frame.
struct Frustum {
    planes: [(Vector3<f64>, f64); 5],
}

impl Frustum {
    fn new(model: &CameraModel) -> Self {
        let k = &model.intrinsics;
        let (w, h) = (model.width as f64, model.height as f64);
        // u = fx·x/z + cx ≥ 0  ⇔  fx·x + cx·z ≥ 0 (z > 0), and so on.
        Frustum {
            planes: [
                (Vector3::z(), NEAR_M),
                (Vector3::new(k.fx, 0.0, k.cx), 0.0),
                (Vector3::new(-k.fx, 0.0, w - k.cx), 0.0),
                (Vector3::new(0.0, k.fy, k.cy), 0.0),
                (Vector3::new(0.0, -k.fy, h - k.cy), 0.0),
            ],
        }
    }

    /// Bit `i` set: `p` is outside plane `i`.
    #[inline]
    fn outside(&self, p: &Vector3<f64>) -> u8 {
        let side = |i: usize| {
            let (n, d) = &self.planes[i];
            ((n.x * p.x + n.y * p.y + n.z * p.z < *d) as u8) << i
        };
        side(0) | side(1) | side(2) | side(3) | side(4)
    }

    /// The convex polygon `quad` clipped to the frustum (Sutherland–Hodgman).
    fn clip(&self, quad: &[Vector3<f64>; 4]) -> Corners {
        let mut poly = Corners::from(quad);
        for (n, d) in &self.planes {
            let mut out = Corners::default();
            for i in 0..poly.len {
                let (p, q) = (poly.pts[i], poly.pts[(i + 1) % poly.len]);
                let (dp, dq) = (n.dot(&p) - d, n.dot(&q) - d);
                if dp >= 0.0 {
                    out.push(p);
                }
                if (dp >= 0.0) != (dq >= 0.0) {
                    out.push(p + (q - p) * (dp / (dp - dq)));
                }
            }
            poly = out;
            if poly.len == 0 {
                break;
            }
        }
        poly
    }
}

/// A clipped polygon's corners (fixed capacity: no allocation per quad).
#[derive(Default)]
struct Corners {
    pts: [Vector3<f64>; MAX_CORNERS],
    len: usize,
}

impl Corners {
    fn from(quad: &[Vector3<f64>; 4]) -> Self {
        let mut c = Corners::default();
        quad.iter().for_each(|&p| c.push(p));
        c
    }

    fn push(&mut self, p: Vector3<f64>) {
        // A convex polygon clipped by one plane gains at most one corner.
        debug_assert!(self.len < MAX_CORNERS);
        self.pts[self.len.min(MAX_CORNERS - 1)] = p;
        self.len = (self.len + 1).min(MAX_CORNERS);
    }

    fn iter(&self) -> impl Iterator<Item = &Vector3<f64>> {
        self.pts[..self.len].iter()
    }
}

/// The running box of projected points.
struct Bounds {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds { x0: f64::MAX, y0: f64::MAX, x1: f64::MIN, y1: f64::MIN }
    }
}

impl Bounds {
    fn add(&mut self, model: &CameraModel, p: &Vector3<f64>) {
        if let Some((u, v)) = model.project_cam(p) {
            self.x0 = self.x0.min(u);
            self.x1 = self.x1.max(u);
            self.y0 = self.y0.min(v);
            self.y1 = self.y1.max(v);
        }
    }

    /// The box, clamped to the image (the clipped corners are on its border up to
    /// rounding); `None` if empty.
    fn clipped_to(&self, model: &CameraModel) -> Option<BBoxPx> {
        let (w, h) = (model.width as f64, model.height as f64);
        let (x0, y0, x1, y1) = (self.x0.max(0.0), self.y0.max(0.0), self.x1.min(w), self.y1.min(h));
        (x0 < x1 && y0 < y1).then_some(BBoxPx { x_min: x0, y_min: y0, x_max: x1, y_max: y1 })
    }
}
