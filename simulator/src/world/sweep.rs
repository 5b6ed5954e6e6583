//! Closest approach over a physics step: the vehicle's centre moves along the straight chord
//! between two steps, the gates move as they do (a straight line between turns at a bound),
//! and this finds the smallest clearance between the vehicle's sphere and a ring or a wall
//! over the whole step, so that no contact slips between two samples however long the step.
//!
//! Rings are judged in the gate's moving frame: the vehicle's path relative to the ring is a
//! polyline with a corner at each turn, and on each straight piece the distance to the tube's
//! centre circle is minimised exactly (its stationary points are roots of a quartic). The
//! signed distance to a box is convex along a line, so walls are minimised by golden-section
//! search. Pure geometry; what a contact means is the scorer's business.

use nalgebra::Vector3;

use super::World;
use super::geometry::{Aabb, Torus};

/// One physics step of the vehicle's centre: from `p0_ned` at `t0_s` to `p1_ned` at `t1_s`.
#[derive(Debug, Clone, Copy)]
pub struct Chord {
    pub t0_s: f64,
    pub t1_s: f64,
    pub p0_ned: Vector3<f64>,
    pub p1_ned: Vector3<f64>,
}

impl Chord {
    /// Where the centre is at `t_s` (within the step).
    pub fn at(&self, t_s: f64) -> Vector3<f64> {
        self.p0_ned + (self.p1_ned - self.p0_ned) * self.fraction(t_s)
    }

    /// How far through the step `t_s` is, 0–1 (1 for a step of no duration).
    pub fn fraction(&self, t_s: f64) -> f64 {
        let dt = self.t1_s - self.t0_s;
        if dt > 0.0 { ((t_s - self.t0_s) / dt).clamp(0.0, 1.0) } else { 1.0 }
    }
}

/// The clearances of one step against one solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// Clearance at the end of the step, m.
    pub end_m: f64,
    /// The smallest clearance over the step and the instant it is reached, unless it is
    /// certainly at least the threshold it was asked about.
    pub min: Option<(f64, f64)>,
}

/// Clearance between a sphere of `radius_m` at `t_s` on `chord` and gate `index` where it is
/// then, m (negative = overlap).
pub fn ring_clearance(world: &World, index: usize, chord: &Chord, radius_m: f64, t_s: f64) -> f64 {
    world.gate_at(index, t_s).map_or(f64::INFINITY, |g| g.torus().signed_distance(&chord.at(t_s)) - radius_m)
}

/// Sphere of `radius_m` on `chord` against gate `index` of `world` over the step. The
/// minimum is worked out exactly wherever it could fall below `threshold_m`.
pub fn ring(world: &World, index: usize, chord: &Chord, radius_m: f64, threshold_m: f64) -> Sweep {
    let turns = world.gate_turns_s(index, chord.t0_s, chord.t1_s);
    let mut ta = chord.t0_s;
    let mut fa = ring_clearance(world, index, chord, radius_m, ta);
    let mut min = (fa <= threshold_m).then_some((fa, ta));
    for tb in turns.chain(std::iter::once(chord.t1_s)) {
        let (Some(ga), Some(gb)) = (world.gate_at(index, ta), world.gate_at(index, tb)) else { break };
        // The piece in the frame of the ring where it is at `ta`.
        let a = chord.at(ta);
        let b = chord.at(tb) - gb.center_ned + ga.center_ned;
        let torus = ga.torus();
        let fb = gb.torus().signed_distance(&chord.at(tb)) - radius_m;
        let mut keep = |c: f64, t: f64| {
            if c <= threshold_m && min.is_none_or(|(m, _)| c < m) {
                min = Some((c, t));
            }
        };
        keep(fb, tb);
        // 1-Lipschitz along the piece: nothing below this bound.
        let bound = (fa + fb - (b - a).norm()) / 2.0;
        if bound < threshold_m {
            let (d, s) = torus_along(&torus, &a, &b);
            keep(d - radius_m, ta + (tb - ta) * s);
        }
        (ta, fa) = (tb, fb);
    }
    Sweep { end_m: fa, min }
}

/// Sphere of `radius_m` on `chord` against a static box over the step; the minimum is worked
/// out wherever it could fall below `threshold_m`.
pub fn wall(aabb: &Aabb, chord: &Chord, radius_m: f64, threshold_m: f64) -> Sweep {
    let f = |s: f64| aabb.signed_distance(&(chord.p0_ned + (chord.p1_ned - chord.p0_ned) * s)) - radius_m;
    let (f0, f1) = (f(0.0), f(1.0));
    let bound = (f0 + f1 - (chord.p1_ned - chord.p0_ned).norm()) / 2.0;
    let time = |s: f64| chord.t0_s + (chord.t1_s - chord.t0_s) * s;
    let mut best = if f0 < f1 { (f0, 0.0) } else { (f1, 1.0) };
    if bound < threshold_m {
        let s = golden_min(f);
        let c = f(s);
        if c < best.0 {
            best = (c, s);
        }
    }
    Sweep { end_m: f1, min: (best.0 <= threshold_m).then(|| (best.0, time(best.1))) }
}

/// Narrows `f`'s sign change between `inside` (f < 0) and `outside` (f ≥ 0) and returns the
/// last point found on the inside.
pub fn boundary(f: impl Fn(f64) -> f64, mut inside: f64, mut outside: f64) -> f64 {
    for _ in 0..60 {
        let mid = 0.5 * (inside + outside);
        if mid == inside || mid == outside {
            break;
        }
        if f(mid) < 0.0 { inside = mid } else { outside = mid }
    }
    inside
}

/// Smallest signed distance from the segment `a → b` to `t`, and the fraction along the
/// segment where it is reached.
pub fn torus_along(t: &Torus, a: &Vector3<f64>, b: &Vector3<f64>) -> (f64, f64) {
    let d = b - a;
    let mut best = (t.signed_distance(a), 0.0);
    let mut consider = |s: f64| {
        if (0.0..=1.0).contains(&s) {
            let dist = t.signed_distance(&(a + d * s));
            if dist < best.0 {
                best = (dist, s);
            }
        }
    };
    consider(1.0);
    let dd = d.dot(&d);
    if dd == 0.0 {
        return best;
    }
    // Squared distance to the centre circle along r(s) = r0 + s·d:
    // D(s) = |r|² + R² − 2R·√K(s), with K(s) = |r⊥|² (r⊥: the part normal to the axis).
    let n = t.axis_ned.into_inner();
    let r0 = a - t.center_ned;
    let ad = r0.dot(&d);
    // Nearest to the centre: the minimum when the path runs along the axis (K ≡ 0).
    consider(-ad / dd);
    let (ap, dp) = (r0 - n * r0.dot(&n), d - n * d.dot(&n));
    let (kk, kd, k0) = (dp.dot(&dp), ap.dot(&dp), ap.dot(&ap));
    let rr = t.major_radius_m * t.major_radius_m;
    // D'(s) = 0 ⇔ (dd·s + ad)·√K = R·(kk·s + kd); squared, a quartic in s (its extra roots
    // are only extra candidates).
    let (p1, p0) = (dd, ad);
    let quartic = [
        p0 * p0 * k0 - rr * kd * kd,
        2.0 * p1 * p0 * k0 + 2.0 * p0 * p0 * kd - 2.0 * rr * kk * kd,
        p1 * p1 * k0 + 4.0 * p1 * p0 * kd + p0 * p0 * kk - rr * kk * kk,
        2.0 * p1 * p1 * kd + 2.0 * p1 * p0 * kk,
        p1 * p1 * kk,
    ];
    let found = Candidates::of(&quartic);
    for &s in &found.s[..found.n] {
        consider(s);
    }
    best
}

/// Golden-section search for the minimum of a convex `f` on [0, 1].
fn golden_min(f: impl Fn(f64) -> f64) -> f64 {
    const INV_PHI: f64 = 0.618_033_988_749_894_9;
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut x1 = hi - INV_PHI * (hi - lo);
    let mut x2 = lo + INV_PHI * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 <= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - INV_PHI * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + INV_PHI * (hi - lo);
            f2 = f(x2);
        }
    }
    0.5 * (lo + hi)
}

/// Real roots in [0, 1] of a polynomial of degree ≤ 4 (`c[i]` multiplies `s^i`), together
/// with the roots of its derivatives there (a double root shows no sign change). No
/// allocation.
#[derive(Debug, Clone, Copy)]
struct Candidates {
    s: [f64; 16],
    n: usize,
}

impl Candidates {
    fn of(c: &[f64]) -> Candidates {
        let mut out = Candidates { s: [0.0; 16], n: 0 };
        let degree = c.iter().rposition(|&x| x != 0.0).unwrap_or(0);
        let c = &c[..=degree];
        let eval = |s: f64| c.iter().rev().fold(0.0, |acc, &k| acc * s + k);
        match degree {
            0 => {}
            1 => out.push(-c[0] / c[1]),
            _ => {
                let mut deriv = [0.0; 4];
                for i in 1..=degree {
                    deriv[i - 1] = c[i] * i as f64;
                }
                let inner = Candidates::of(&deriv[..degree]);
                let mut breaks = [0.0; 18];
                breaks[1..=inner.n].copy_from_slice(&inner.s[..inner.n]);
                breaks[inner.n + 1] = 1.0;
                let breaks = &mut breaks[..inner.n + 2];
                breaks.sort_by(f64::total_cmp);
                for &s in &inner.s[..inner.n] {
                    out.push(s);
                }
                for w in breaks.windows(2) {
                    let (lo, hi) = (w[0], w[1]);
                    let (flo, fhi) = (eval(lo), eval(hi));
                    if flo == 0.0 {
                        out.push(lo);
                    } else if fhi == 0.0 {
                        out.push(hi);
                    } else if (flo < 0.0) != (fhi < 0.0) {
                        let negative_at_lo = flo < 0.0;
                        out.push(boundary(
                            |s| if (eval(s) < 0.0) == negative_at_lo { -1.0 } else { 1.0 },
                            lo,
                            hi,
                        ));
                    }
                }
            }
        }
        out
    }

    fn push(&mut self, s: f64) {
        if (0.0..=1.0).contains(&s) && self.n < self.s.len() {
            self.s[self.n] = s;
            self.n += 1;
        }
    }
}

#[cfg(test)]
#[path = "sweep_tests.rs"]
mod tests;
