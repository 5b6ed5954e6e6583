//! Closest approach against brute-force sampling and cases known in closed form.

use super::*;
use crate::world::{GateConfig, WorldConfig};
use proptest::prelude::*;

fn ring_at(center: Vector3<f64>) -> Torus {
    Torus { center_ned: center, axis_ned: Vector3::x_axis(), major_radius_m: 0.85, minor_radius_m: 0.05 }
}

/// The minimum over `n + 1` evenly spaced samples of `f` on [0, 1].
fn sampled_min(n: usize, f: impl Fn(f64) -> f64) -> f64 {
    (0..=n).map(|i| f(i as f64 / n as f64)).fold(f64::INFINITY, f64::min)
}

#[test]
fn segment_through_the_tube_between_samples_is_found() {
    let t = ring_at(Vector3::new(4.0, 0.0, -1.5));
    // Through the plane 0.62 m off axis: 0.62 − 0.85 from the tube's centre line.
    let (a, b) = (Vector3::new(3.9, 0.62, -1.5), Vector3::new(4.1, 0.62, -1.5));
    let (d, s) = torus_along(&t, &a, &b);
    assert!((d - (0.23 - 0.05)).abs() < 1e-12, "{d}");
    assert!((s - 0.5).abs() < 1e-9, "{s}");
    assert!(t.signed_distance(&a) > 0.2 && t.signed_distance(&b) > 0.2);
}

#[test]
fn degenerate_segments() {
    let t = ring_at(Vector3::zeros());
    let p = Vector3::new(0.3, 0.2, 0.1);
    // No motion: the point itself.
    assert_eq!(torus_along(&t, &p, &p), (t.signed_distance(&p), 0.0));
    // Along the axis through the centre: nearest at the centre, √(0 + R²) − r.
    let (d, s) = torus_along(&t, &Vector3::new(-1.0, 0.0, 0.0), &Vector3::new(1.0, 0.0, 0.0));
    assert!((d - 0.8).abs() < 1e-12 && (s - 0.5).abs() < 1e-12, "{d} {s}");
    // Across the opening in the ring's plane: the tube's centre line is reached twice.
    let (d, _) = torus_along(&t, &Vector3::new(0.0, -2.0, 0.0), &Vector3::new(0.0, 2.0, 0.0));
    assert!((d + 0.05).abs() < 1e-12, "{d}");
}

#[test]
fn a_gate_turning_within_the_step_is_followed() {
    // 4 m/s, ±2 m, at the +2 m bound at t = 0.41 s; the vehicle waits beside the bound.
    let gate = GateConfig { speed_m_s: 4.0, phase_m: 0.36, ..GateConfig::at_depth(4.0) };
    let w = World::new(&WorldConfig { gates: vec![gate], ..WorldConfig::default() }).unwrap();
    let p = Vector3::new(4.0, 2.0 + 0.85 + 0.05 + 0.2 - 0.02, -1.5);
    let chord = Chord { t0_s: 0.40, t1_s: 0.42, p0_ned: p, p1_ned: p };
    let sw = ring(&w, 0, &chord, 0.2, f64::INFINITY);
    let (min, t) = sw.min.unwrap();
    assert!((min + 0.02).abs() < 1e-9, "{min}");
    assert!((t - 0.41).abs() < 1e-9, "{t}");
    assert!((sw.end_m - 0.02).abs() < 1e-9, "{}", sw.end_m);
    // Far below the threshold asked about, nothing is worked out.
    assert_eq!(ring(&w, 0, &chord, 0.2, -1.0).min, None);
}

#[test]
fn boundary_finds_the_sign_change() {
    let t = boundary(|x| x - 0.3, 0.0, 1.0);
    assert!((t - 0.3).abs() < 1e-12 && t <= 0.3, "{t}");
    let t = boundary(|x| 0.7 - x, 1.0, 0.0);
    assert!((t - 0.7).abs() < 1e-12 && t >= 0.7, "{t}");
}

proptest! {
    /// Never above the sampled minimum (it is exact), and never below it by more than the
    /// spacing of the samples allows (distance is 1-Lipschitz).
    #[test]
    fn ring_minimum_matches_dense_sampling(
        a in prop::array::uniform3(-1.5f64..1.5), b in prop::array::uniform3(-1.5f64..1.5),
    ) {
        let t = ring_at(Vector3::zeros());
        let (a, b) = (Vector3::from(a), Vector3::from(b));
        let (d, s) = torus_along(&t, &a, &b);
        let n = 20_000;
        let sampled = sampled_min(n, |s| t.signed_distance(&(a + (b - a) * s)));
        prop_assert!(d <= sampled + 1e-9, "{} vs sampled {}", d, sampled);
        prop_assert!(d >= sampled - (b - a).norm() / n as f64, "{} vs sampled {}", d, sampled);
        prop_assert!((t.signed_distance(&(a + (b - a) * s)) - d).abs() < 1e-12);
    }

    #[test]
    fn wall_minimum_matches_dense_sampling(
        a in prop::array::uniform3(-2.0f64..2.0), b in prop::array::uniform3(-2.0f64..2.0),
    ) {
        let aabb = Aabb { min_ned: Vector3::new(-0.5, -0.1, -1.0), max_ned: Vector3::new(0.5, 0.1, 0.0) };
        let chord = Chord { t0_s: 1.0, t1_s: 1.02, p0_ned: Vector3::from(a), p1_ned: Vector3::from(b) };
        let (min, t) = wall(&aabb, &chord, 0.2, f64::INFINITY).min.unwrap();
        let n = 20_000;
        let f = |s: f64| aabb.signed_distance(&(chord.p0_ned + (chord.p1_ned - chord.p0_ned) * s)) - 0.2;
        let sampled = sampled_min(n, f);
        let len = (chord.p1_ned - chord.p0_ned).norm();
        prop_assert!(min <= sampled + 1e-9 && min >= sampled - len / n as f64, "{} vs {}", min, sampled);
        prop_assert!((aabb.signed_distance(&chord.at(t)) - 0.2 - min).abs() < 1e-9);
    }

    /// A fast bouncing gate against a slow vehicle: the moving-frame minimum over the step
    /// matches sampling the step in time.
    #[test]
    fn moving_ring_matches_sampling_in_time(
        speed in 0.5f64..30.0, phase in -0.5f64..0.5, t0 in 0.0f64..3.0,
        p0 in prop::array::uniform3(-0.3f64..0.3), p1 in prop::array::uniform3(-0.3f64..0.3),
    ) {
        let gate = GateConfig { speed_m_s: speed, half_range_m: 0.5, phase_m: phase, ..GateConfig::at_depth(4.0) };
        let w = World::new(&WorldConfig { gates: vec![gate], ..WorldConfig::default() }).unwrap();
        let off = Vector3::new(4.0, 0.8, -1.5);
        let chord = Chord {
            t0_s: t0, t1_s: t0 + 0.02, p0_ned: Vector3::from(p0) + off, p1_ned: Vector3::from(p1) + off,
        };
        let (min, _) = ring(&w, 0, &chord, 0.2, f64::INFINITY).min.unwrap();
        let n = 20_000;
        let sampled = sampled_min(n, |s| ring_clearance(&w, 0, &chord, 0.2, t0 + 0.02 * s));
        // Relative speed at most |vehicle| + gate speed over the step.
        let slack = ((chord.p1_ned - chord.p0_ned).norm() + speed * 0.02) / n as f64;
        prop_assert!(min <= sampled + 1e-9 && min >= sampled - slack, "{} vs {}", min, sampled);
    }
}
