//! Ray–torus intersection for the ring gates, in the torus' own frame (axis = z).
//!
//! The fast path works for rays meeting the ring plane at up to 60° from its axis (the usual
//! case: the gate is seen from in front). Seen that way, a ray can only touch the tube close
//! to where it crosses the ring plane, and there the tube is almost a straight cylinder: the
//! ray is intersected with the cylinder tangent to the tube's centre circle at the nearest
//! point. The straight cylinder departs from the tube by at most travel²/(2R) where the ray
//! can meet it (travel = how far the ray moves sideways inside the tube's slab); when that
//! bound is under `ONE_STEP_TOL_M` (1 mm; rays within ~39.5° of the axis for the default ring,
//! `tan θ < √(2R·tol)/r`)
//! one step is the answer, otherwise the cylinder is re-centred on the hit until it converges
//! and the point is checked against the exact signed distance (within `HIT_EPS_M`). Grazing
//! rays and anything the fast path cannot vouch for go to sphere tracing on the exact
//! distance.
//!
//! This is the exact f64 path. The renderer's hit loop
//! ([`super::render::ring_span`]) computes the one-step case in f32 for whole spans of
//! pixels and sends here only the rays outside that regime or too close to call.

use nalgebra::Vector3;

/// Surface tolerance of a hit, m.
pub const HIT_EPS_M: f64 = 2e-4;
/// Largest error accepted from a single straight-cylinder step, m (1 mm: a twentieth of a
/// pixel for the finest preset at 2 m).
pub const ONE_STEP_TOL_M: f64 = 1e-3;

/// A torus in its local frame: centre at the origin, axis z.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalTorus {
    pub major_m: f64,
    pub minor_m: f64,
}

/// A hit: ray parameter and outward unit normal (local frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingHit {
    pub t: f64,
    pub normal: Vector3<f64>,
}

impl LocalTorus {
    #[inline(always)]
    pub fn sdf(&self, p: &Vector3<f64>) -> f64 {
        let radial = (p.x * p.x + p.y * p.y).sqrt();
        let a = radial - self.major_m;
        (a * a + p.z * p.z).sqrt() - self.minor_m
    }

    #[inline(always)]
    fn normal_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let radial = (p.x * p.x + p.y * p.y).sqrt().max(1e-12);
        let c = Vector3::new(p.x / radial * self.major_m, p.y / radial * self.major_m, 0.0);
        (p - c).normalize()
    }

    /// Nearest intersection of the ray `o + t·d` (`t > 0`, `d` any length) with the torus.
    #[inline]
    pub fn intersect(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<RingHit> {
        let d2 = d.norm_squared();
        let dz2 = d.z * d.z;
        // Fast path only when the ray is within 60° of the axis and the origin is off the slab.
        if dz2 >= 0.25 * d2 && o.z.abs() > self.minor_m {
            return self.intersect_fast(o, d, d2, dz2);
        }
        self.sphere_trace(o, d)
    }

    #[inline(always)]
    fn intersect_fast(&self, o: &Vector3<f64>, d: &Vector3<f64>, d2: f64, dz2: f64) -> Option<RingHit> {
        let (big_r, r) = (self.major_m, self.minor_m);
        let inv_dz = 1.0 / d.z;
        let tp = -o.z * inv_dz;
        if tp <= 0.0 {
            return None; // moving away from the ring plane, and the origin is outside the slab
        }
        let q = o + d * tp;
        let rho2 = q.x * q.x + q.y * q.y;
        // Inside the slab |z| ≤ r the ray travels at most `lateral` sideways in the plane.
        let lateral = r * (d2 - dz2).sqrt() * inv_dz.abs();
        let reach = r + lateral;
        let inner = big_r - reach;
        if rho2 > (big_r + reach) * (big_r + reach) || (inner > 0.0 && rho2 < inner * inner) {
            return None;
        }
        // One cylinder step is within lateral²/(2R) of the torus; refine only when that is
        // more than `ONE_STEP_TOL_M`.
        let steps = if lateral * lateral / (2.0 * big_r) < ONE_STEP_TOL_M { 1 } else { 4 };
        let mut h = q;
        let mut t = tp;
        let mut hit = false;
        let mut normal = Vector3::zeros();
        for it in 0..steps {
            let radial2 = if it == 0 { rho2 } else { h.x * h.x + h.y * h.y };
            if radial2 < 1e-18 {
                return self.sphere_trace(o, d);
            }
            let inv = 1.0 / radial2.sqrt();
            let (ux, uy) = (h.x * inv, h.y * inv);
            let c = Vector3::new(ux * big_r, uy * big_r, 0.0);
            let tang = Vector3::new(-uy, ux, 0.0);
            let w = o - c;
            let wp = w - tang * w.dot(&tang);
            let dp = d - tang * d.dot(&tang);
            let a = dp.norm_squared();
            let b = wp.dot(&dp);
            let cc = wp.norm_squared() - r * r;
            let disc = b * b - a * cc;
            if disc < 0.0 || a < 1e-18 {
                if it == 0 {
                    if steps == 1 {
                        // Narrowly missing the straight cylinder: the curved tube can only be
                        // touched within lateral²/(2R) of it, below the tolerance.
                        return None;
                    }
                    // Grazing the straight cylinder: re-centre on the ray's closest approach.
                    t = -b / a.max(1e-18);
                    h = o + d * t;
                    continue;
                }
                hit = false;
                break;
            }
            let t_new = (-b - disc.sqrt()) / a;
            h = o + d * t_new;
            normal = (wp + dp * t_new) * (1.0 / r);
            let converged = hit && (t_new - t).abs() * d2.sqrt() < 0.1 * HIT_EPS_M;
            t = t_new;
            hit = true;
            if converged {
                break;
            }
        }
        if !hit || t <= 0.0 {
            // A miss of the fast path is trusted only away from the tube.
            return if !hit && steps > 1 && self.sdf(&h) < r * 0.05 { self.sphere_trace(o, d) } else { None };
        }
        if steps > 1 && self.sdf(&h).abs() > HIT_EPS_M {
            return self.sphere_trace(o, d);
        }
        Some(RingHit { t, normal })
    }

    /// Sphere tracing on the exact signed distance, within the bounding sphere.
    pub fn sphere_trace(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<RingHit> {
        let dn = d.norm();
        let u = d / dn;
        let bound = self.major_m + self.minor_m;
        let b = o.dot(&u);
        let c = o.norm_squared() - bound * bound;
        let disc = b * b - c;
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        let (t_in, t_out) = ((-b - sq).max(0.0), -b + sq);
        if t_out <= 0.0 {
            return None;
        }
        let mut s = t_in;
        for _ in 0..256 {
            let p = o + u * s;
            let dist = self.sdf(&p);
            if dist < HIT_EPS_M * 0.5 {
                return Some(RingHit { t: s / dn, normal: self.normal_at(&p) });
            }
            s += dist;

            if s > t_out {
                return None;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(t: &LocalTorus, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
        // March in 0.1 mm steps: slow but obviously right.
        let step = 1e-4 / d.norm();
        let mut s = 0.0;
        while s < 20.0 / d.norm() {
            if t.sdf(&(o + d * s)) < 0.0 {
                return Some(s);
            }
            s += step;
        }
        None
    }

    #[test]
    fn fast_path_agrees_with_brute_force_marching() {
        let torus = LocalTorus { major_m: 0.85, minor_m: 0.05 };
        let mut hits = 0;
        for k in 0..400 {
            let f = k as f64 / 400.0;
            // Rays from 2 m in front, fanning across the ring at angles up to ~45°.
            let o = Vector3::new(0.4 * (f * 17.0).sin(), 0.3 * (f * 5.0).cos(), -2.0);
            let target =
                Vector3::new(0.95 * (f * 40.0).cos() * (0.8 + 0.2 * f), 0.95 * (f * 40.0).sin(), 0.0);
            let d = (target - o) * 0.7;
            let got = torus.intersect(&o, &d).map(|h| h.t);
            let want = brute_force(&torus, &o, &d);
            match (got, want) {
                (Some(g), Some(w)) => {
                    hits += 1;
                    assert!(((g - w) * d.norm()).abs() < 1e-3, "ray {k}: {g} vs {w}");
                }
                (None, None) => {}
                (g, w) => {
                    // Only rays grazing within a fraction of a millimetre may disagree.
                    let t = g.or(w).unwrap();
                    let _ = t;
                    let closest =
                        (0..20000).map(|i| torus.sdf(&(o + d * (i as f64 * 5e-4)))).fold(f64::MAX, f64::min);
                    assert!(closest.abs() < 1e-3, "ray {k}: {g:?} vs {w:?}, closest {closest}");
                }
            }
        }
        assert!(hits > 50, "the fan hits the tube often enough to test something: {hits}");
    }

    #[test]
    fn edge_on_view_uses_sphere_tracing() {
        let torus = LocalTorus { major_m: 0.85, minor_m: 0.05 };
        let o = Vector3::new(-3.0, 0.0, 0.0);
        let h = torus.intersect(&o, &Vector3::new(1.0, 0.0, 0.0)).unwrap();
        assert!((h.t - (3.0 - 0.9)).abs() < 1e-3);
        assert!((h.normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-3);
    }
}
