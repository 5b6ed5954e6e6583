//! Solid shapes the world is made of, shared by scoring (distances, contact) and the
//! cameras (ray casting). All in local NED, metres.

use nalgebra::{Unit, Vector3};

/// A ring gate's solid: a torus. The ring lies in the plane through `center_ned` normal to
/// `axis_ned`; `major_radius_m` is ring centre → tube centre, `minor_radius_m` the tube
/// radius, so the clear opening has radius `major_radius_m - minor_radius_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Torus {
    pub center_ned: Vector3<f64>,
    pub axis_ned: Unit<Vector3<f64>>,
    pub major_radius_m: f64,
    pub minor_radius_m: f64,
}

impl Torus {
    /// Distance from `p_ned` to the torus surface; negative inside the tube.
    pub fn signed_distance(&self, p_ned: &Vector3<f64>) -> f64 {
        let rel = p_ned - self.center_ned;
        let along = rel.dot(&self.axis_ned);
        let radial = (rel - self.axis_ned.into_inner() * along).norm();
        let to_tube = ((radial - self.major_radius_m).powi(2) + along.powi(2)).sqrt();
        to_tube - self.minor_radius_m
    }
}

/// An axis-aligned solid box (walls, obstacles), local NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min_ned: Vector3<f64>,
    pub max_ned: Vector3<f64>,
}

impl Aabb {
    /// Distance from `p_ned` to the box surface; negative inside.
    pub fn signed_distance(&self, p_ned: &Vector3<f64>) -> f64 {
        let center = (self.min_ned + self.max_ned) * 0.5;
        let half = (self.max_ned - self.min_ned) * 0.5;
        let q = (p_ned - center).abs() - half;
        let outside = q.map(|c| c.max(0.0)).norm();
        let inside = q.max().min(0.0);
        outside + inside
    }

    /// Whether the two boxes share any point (touching counts).
    pub fn overlaps(&self, other: &Aabb) -> bool {
        (0..3).all(|k| self.min_ned[k] <= other.max_ned[k] && other.min_ned[k] <= self.max_ned[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torus_distances() {
        let t = Torus {
            center_ned: Vector3::new(5.0, 0.0, -1.5),
            axis_ned: Vector3::x_axis(),
            major_radius_m: 0.85,
            minor_radius_m: 0.05,
        };
        // Centre of the opening: 0.8 m from the tube surface.
        assert!((t.signed_distance(&t.center_ned) - 0.80).abs() < 1e-12);
        // On the tube's centre line: inside by the tube radius.
        let on_tube = t.center_ned + Vector3::new(0.0, 0.85, 0.0);
        assert!((t.signed_distance(&on_tube) + 0.05).abs() < 1e-12);
    }

    #[test]
    fn aabb_distances() {
        let b = Aabb { min_ned: Vector3::new(0.0, 0.0, -3.0), max_ned: Vector3::new(1.0, 1.0, 0.0) };
        assert!((b.signed_distance(&Vector3::new(2.0, 0.5, -1.0)) - 1.0).abs() < 1e-12);
        assert!((b.signed_distance(&Vector3::new(0.5, 0.5, -1.0)) + 0.5).abs() < 1e-12);
        let touching = Aabb { min_ned: Vector3::new(1.0, 0.5, -1.0), max_ned: Vector3::new(2.0, 2.0, 0.0) };
        assert!(b.overlaps(&touching) && touching.overlaps(&b));
        let apart = Aabb { min_ned: Vector3::new(0.2, 1.01, -1.0), max_ned: Vector3::new(0.5, 2.0, 0.0) };
        assert!(!b.overlaps(&apart));
    }
}
