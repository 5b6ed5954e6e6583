//! Moving ring gates: their configuration and their motion as an exact function of time.
//!
//! A gate is a torus standing upright (its axis along North) at a fixed depth, its centre a
//! fixed height above the floor, sliding along East at constant speed and bouncing between
//! `-half_range_m` and `+half_range_m` (the scenario's ±L). The position is a closed-form
//! triangle wave of time, so any number of bounces is exact and nothing drifts however long
//! a flight lasts or however it is stepped. This module is not for scoring or rendering; it
//! only says where each gate is.

use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::WorldError;
use super::geometry::{Aabb, Torus};

/// Which way along East a gate starts moving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Towards +East first.
    #[default]
    East,
    /// Towards −East first.
    West,
}

impl Direction {
    /// +1 for East, −1 for West.
    pub fn sign(self) -> f64 {
        match self {
            Direction::East => 1.0,
            Direction::West => -1.0,
        }
    }
}

fn default_speed() -> f64 {
    0.8
}
fn default_half_range() -> f64 {
    2.0
}
fn default_major_radius() -> f64 {
    0.85
}
fn default_minor_radius() -> f64 {
    0.05
}
fn default_center_height() -> f64 {
    1.5
}

/// Shortest bounce a moving gate may have, m: each turn is a piece of the scorer's sweep,
/// so a bounce of micrometres at 30 m/s would be millions of pieces per step.
pub const MIN_HALF_RANGE_M: f64 = 0.01;

/// One gate as written in a scenario file (`[[gates]]`).
///
/// Size convention: the "ring about 1.7 m across" of the scenario is the diameter of the
/// tube's centre line (`2 * major_radius_m`); the tube is 0.1 m thick (`2 * minor_radius_m`),
/// so the clear opening is `2 * (major - minor)` = 1.6 m and the outer diameter 1.8 m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GateConfig {
    /// Distance from the start line (North = 0) to the gate plane, m. Required; 0.5–100.
    pub depth_m: f64,
    /// Lateral speed, m/s (default 0.8, EV-Planner; the paper uses 4.0). 0 = static gate.
    #[serde(default = "default_speed")]
    pub speed_m_s: f64,
    /// Bounce bound L: the gate centre stays within East ∈ [−L, +L], m (default 2.0).
    #[serde(default = "default_half_range")]
    pub half_range_m: f64,
    /// Phase: the gate centre's East position at t = 0, m, within [−L, +L] (default 0).
    #[serde(default)]
    pub phase_m: f64,
    /// Direction of motion at t = 0 (default `"east"`).
    #[serde(default)]
    pub direction: Direction,
    /// Ring centre → tube centre, m (default 0.85).
    #[serde(default = "default_major_radius")]
    pub major_radius_m: f64,
    /// Tube radius, m (default 0.05).
    #[serde(default = "default_minor_radius")]
    pub minor_radius_m: f64,
    /// Height of the gate centre above the floor, m (default 1.5; NED down = −height).
    #[serde(default = "default_center_height")]
    pub center_height_m: f64,
}

impl GateConfig {
    /// A gate at `depth_m` with every other field at its default.
    pub fn at_depth(depth_m: f64) -> Self {
        Self {
            depth_m,
            speed_m_s: default_speed(),
            half_range_m: default_half_range(),
            phase_m: 0.0,
            direction: Direction::East,
            major_radius_m: default_major_radius(),
            minor_radius_m: default_minor_radius(),
            center_height_m: default_center_height(),
        }
    }

    /// Checks ranges; `index` names the gate in the error.
    pub fn validate(&self, index: usize) -> Result<(), WorldError> {
        let bad = |field: &'static str, reason: String| WorldError::Invalid {
            field: format!("gates[{index}].{field}"),
            reason,
        };
        let finite = [
            ("depth_m", self.depth_m),
            ("speed_m_s", self.speed_m_s),
            ("half_range_m", self.half_range_m),
            ("phase_m", self.phase_m),
            ("major_radius_m", self.major_radius_m),
            ("minor_radius_m", self.minor_radius_m),
            ("center_height_m", self.center_height_m),
        ];
        for (field, v) in finite {
            if !v.is_finite() {
                return Err(bad(field, format!("must be a finite number, got {v}")));
            }
        }
        if !(0.5..=100.0).contains(&self.depth_m) {
            return Err(bad("depth_m", format!("must be within 0.5..=100 m, got {}", self.depth_m)));
        }
        if !(0.0..=30.0).contains(&self.speed_m_s) {
            return Err(bad("speed_m_s", format!("must be within 0..=30 m/s, got {}", self.speed_m_s)));
        }
        // The shortest bounce matters only for a gate that moves (a still one never turns).
        let min_half_range = if self.speed_m_s == 0.0 { 0.0 } else { MIN_HALF_RANGE_M };
        if !(self.half_range_m == 0.0 || (min_half_range..=50.0).contains(&self.half_range_m)) {
            return Err(bad(
                "half_range_m",
                format!(
                    "must be 0 (no bounce) or within {min_half_range}..=50 m, got {} (a shorter bounce \
                     turns a moving gate up to millions of times per step)",
                    self.half_range_m
                ),
            ));
        }
        if self.phase_m.abs() > self.half_range_m {
            return Err(bad(
                "phase_m",
                format!("must be within ±half_range_m = ±{} m, got {}", self.half_range_m, self.phase_m),
            ));
        }
        if self.minor_radius_m <= 0.0 {
            return Err(bad("minor_radius_m", format!("must be > 0, got {}", self.minor_radius_m)));
        }
        if !(self.major_radius_m > self.minor_radius_m && self.major_radius_m <= 10.0) {
            return Err(bad(
                "major_radius_m",
                format!(
                    "must exceed minor_radius_m ({}) and be at most 10 m, got {}",
                    self.minor_radius_m, self.major_radius_m
                ),
            ));
        }
        let bottom = self.center_height_m - self.major_radius_m - self.minor_radius_m;
        if bottom < 0.0 || self.center_height_m > 50.0 {
            return Err(bad(
                "center_height_m",
                format!(
                    "the ring must stand clear of the floor and below 50 m: centre {} m, ring bottom {bottom} m",
                    self.center_height_m
                ),
            ));
        }
        Ok(())
    }

    /// Outer radius of the ring (ring centre → outer tube surface), m.
    pub fn outer_radius_m(&self) -> f64 {
        self.major_radius_m + self.minor_radius_m
    }

    /// The box the ring sweeps over all time: its plane ± the tube radius along North, the
    /// bounce range (or the fixed position of a static gate) ± the outer radius along East,
    /// and the centre height ± the outer radius.
    pub fn swept_box(&self) -> Aabb {
        let outer = self.outer_radius_m();
        let (east_lo, east_hi) = if self.speed_m_s > 0.0 && self.half_range_m > 0.0 {
            (-self.half_range_m, self.half_range_m)
        } else {
            (self.phase_m, self.phase_m)
        };
        let down = -self.center_height_m;
        Aabb {
            min_ned: Vector3::new(self.depth_m - self.minor_radius_m, east_lo - outer, down - outer),
            max_ned: Vector3::new(self.depth_m + self.minor_radius_m, east_hi + outer, down + outer),
        }
    }

    /// The smallest distance between this gate's plane and `other`'s when their rings sweep
    /// across the same East–Down extent (`None` when they never do, whatever their depths):
    /// both tube radii plus `clearance_m`, so that their swept volumes are disjoint and a
    /// gap of `clearance_m` is left between the tubes.
    pub fn min_depth_gap_m(&self, other: &GateConfig, clearance_m: f64) -> Option<f64> {
        let (a, b) = (self.swept_box(), other.swept_box());
        let overlap = (1..3).all(|k| a.min_ned[k] < b.max_ned[k] && b.min_ned[k] < a.max_ned[k]);
        overlap.then_some(self.minor_radius_m + other.minor_radius_m + clearance_m)
    }

    /// The gap this gate's plane would need from `other`'s if it is closer than that (see
    /// [`GateConfig::min_depth_gap_m`]).
    pub fn too_close_to(&self, other: &GateConfig, clearance_m: f64) -> Option<f64> {
        self.min_depth_gap_m(other, clearance_m).filter(|gap| (self.depth_m - other.depth_m).abs() < *gap)
    }

    /// The gap this gate's plane would need from `other`'s on a course flown through both,
    /// if it is closer than that: both tube radii plus `clearance_m`, wherever the rings are
    /// across. Scoring takes the first forward crossing of each plane, so a vehicle through
    /// one ring must cross the other's plane inside that ring too; in between it moves across
    /// with its sphere clear of both tubes, which needs that much depth. (Side by side at one
    /// depth, the flight through one ring crosses the other's plane outside it.)
    pub fn too_close_on_course(&self, other: &GateConfig, clearance_m: f64) -> Option<f64> {
        let gap = self.minor_radius_m + other.minor_radius_m + clearance_m;
        ((self.depth_m - other.depth_m).abs() < gap).then_some(gap)
    }
}

/// A gate's lateral motion: an exact triangle wave between ±L.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateMotion {
    half_range_m: f64,
    speed_m_s: f64,
    phase_m: f64,
    sign: f64,
}

impl GateMotion {
    pub fn new(cfg: &GateConfig) -> Self {
        Self {
            half_range_m: cfg.half_range_m,
            speed_m_s: cfg.speed_m_s,
            phase_m: cfg.phase_m,
            sign: cfg.direction.sign(),
        }
    }

    /// East position (m) and East velocity (m/s) at time `t_s` (any sign of `t_s`).
    ///
    /// The motion is unfolded onto a circle of length 4L: `u = phase + L + dir·v·t (mod 4L)`;
    /// the first half of the circle maps to East = u − L moving with `dir`, the second half
    /// to East = 3L − u moving against it. Exactly at a bound the velocity already points
    /// back inwards.
    pub fn east_at(&self, t_s: f64) -> (f64, f64) {
        let l = self.half_range_m;
        if l <= 0.0 || self.speed_m_s <= 0.0 {
            return (self.phase_m, 0.0);
        }
        let period = 4.0 * l;
        let u = (self.phase_m + l + self.sign * self.speed_m_s * t_s).rem_euclid(period);
        // rem_euclid can round up to exactly `period`; that is the same point as 0.
        let u = if u >= period { 0.0 } else { u };
        let (east, vel) = if u < 2.0 * l {
            (u - l, self.sign * self.speed_m_s)
        } else {
            (3.0 * l - u, -self.sign * self.speed_m_s)
        };
        // Exactly on a bound the gate is turning round: report the inward velocity.
        if east >= l {
            (l, -self.speed_m_s)
        } else if east <= -l {
            (-l, self.speed_m_s)
        } else {
            (east, vel)
        }
    }

    /// The instants strictly between `t0_s` and `t1_s` at which the gate turns round at a
    /// bound, in increasing order (none for a static gate or an empty interval). Between
    /// them the gate moves in a straight line at constant velocity.
    pub fn turns_between(&self, t0_s: f64, t1_s: f64) -> impl Iterator<Item = f64> + use<> {
        let l = self.half_range_m;
        let vel = self.sign * self.speed_m_s;
        let moving = l > 0.0 && self.speed_m_s > 0.0 && t1_s > t0_s;
        // The unfolded coordinate `phase + L + vel·t` is a multiple of 2L at every turn.
        let w = 2.0 * l;
        let offset = self.phase_m + l;
        let (k_lo, k_hi) = if moving {
            let (u0, u1) = ((offset + vel * t0_s) / w, (offset + vel * t1_s) / w);
            (u0.min(u1).floor() as i64 + 1, u0.max(u1).ceil() as i64 - 1)
        } else {
            (1, 0)
        };
        let count = (k_hi - k_lo + 1).max(0);
        (0..count)
            .map(move |i| if vel > 0.0 { k_lo + i } else { k_hi - i })
            .map(move |k| (k as f64 * w - offset) / vel)
            .filter(move |t| *t > t0_s && *t < t1_s)
    }

    /// Time for one full back-and-forth cycle, s (`None` for a static gate).
    pub fn period_s(&self) -> Option<f64> {
        (self.half_range_m > 0.0 && self.speed_m_s > 0.0).then(|| 4.0 * self.half_range_m / self.speed_m_s)
    }
}

/// A gate as it is at the world's current time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    /// Index of the gate in the scenario's `[[gates]]` list.
    pub id: u32,
    /// Centre of the ring, local NED, m.
    pub center_ned: Vector3<f64>,
    /// Velocity of the ring, local NED, m/s.
    pub vel_ned: Vector3<f64>,
    /// Normal of the ring's plane (North: the direction a vehicle passes through it).
    pub axis_ned: Unit<Vector3<f64>>,
    /// Ring centre → tube centre, m.
    pub major_radius_m: f64,
    /// Tube radius, m.
    pub minor_radius_m: f64,
}

impl Gate {
    /// The gate placed at time `t_s` by `motion`.
    pub fn at(id: u32, cfg: &GateConfig, motion: &GateMotion, t_s: f64) -> Self {
        let (east, vel_east) = motion.east_at(t_s);
        Self {
            id,
            center_ned: Vector3::new(cfg.depth_m, east, -cfg.center_height_m),
            vel_ned: Vector3::new(0.0, vel_east, 0.0),
            axis_ned: Vector3::x_axis(),
            major_radius_m: cfg.major_radius_m,
            minor_radius_m: cfg.minor_radius_m,
        }
    }

    /// The ring's solid.
    pub fn torus(&self) -> Torus {
        Torus {
            center_ned: self.center_ned,
            axis_ned: self.axis_ned,
            major_radius_m: self.major_radius_m,
            minor_radius_m: self.minor_radius_m,
        }
    }

    /// Radius of the clear opening (ring centre → inner tube surface), m.
    pub fn opening_radius_m(&self) -> f64 {
        self.major_radius_m - self.minor_radius_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn motion(speed: f64, l: f64, phase: f64, dir: Direction) -> GateMotion {
        GateMotion::new(&GateConfig {
            speed_m_s: speed,
            half_range_m: l,
            phase_m: phase,
            direction: dir,
            ..GateConfig::at_depth(4.0)
        })
    }

    #[test]
    fn bounces_at_the_bounds() {
        let m = motion(0.8, 2.0, 0.0, Direction::East);
        // Reaches +L after 2.5 s, comes back through 0 at 5 s, −L at 7.5 s, 0 at 10 s.
        for (t, east, vel) in [
            (0.0, 0.0, 0.8),
            (1.25, 1.0, 0.8),
            (3.75, 1.0, -0.8),
            (5.0, 0.0, -0.8),
            (7.5, -2.0, 0.8),
            (10.0, 0.0, 0.8),
        ] {
            let (e, v) = m.east_at(t);
            assert!((e - east).abs() < 1e-12, "t={t}: east {e} != {east}");
            assert!((v - vel).abs() < 1e-12, "t={t}: vel {v} != {vel}");
        }
        assert_eq!(m.period_s(), Some(10.0));
    }

    #[test]
    fn west_and_phase() {
        let m = motion(4.0, 2.0, 1.0, Direction::West);
        let (e, v) = m.east_at(0.0);
        assert_eq!((e, v), (1.0, -4.0));
        // 1 m west per 0.25 s: at −L after 0.75 s, then back east.
        let (e, v) = m.east_at(1.0);
        assert!((e + 1.0).abs() < 1e-12 && v == 4.0, "{e} {v}");
    }

    #[test]
    fn turns_are_where_the_motion_reverses() {
        let m = motion(0.8, 2.0, 0.0, Direction::East);
        // At +L at 2.5 s, −L at 7.5 s, +L at 12.5 s.
        let turns: Vec<f64> = m.turns_between(0.0, 13.0).collect();
        assert_eq!(turns.len(), 3, "{turns:?}");
        for (t, want) in turns.iter().zip([2.5, 7.5, 12.5]) {
            assert!((t - want).abs() < 1e-12, "{turns:?}");
        }
        assert_eq!(m.turns_between(2.5, 7.5).count(), 0, "the ends are excluded");
        let w = motion(4.0, 2.0, 1.0, Direction::West);
        let turns: Vec<f64> = w.turns_between(0.0, 2.0).collect();
        assert_eq!(turns.len(), 2, "{turns:?}");
        assert!((turns[0] - 0.75).abs() < 1e-12 && (turns[1] - 1.75).abs() < 1e-12, "{turns:?}");
        assert_eq!(motion(0.0, 2.0, 0.5, Direction::East).turns_between(0.0, 100.0).count(), 0);
    }

    #[test]
    fn static_gate_stays() {
        let m = motion(0.0, 2.0, 0.5, Direction::East);
        assert_eq!(m.east_at(123.0), (0.5, 0.0));
        assert_eq!(m.period_s(), None);
    }

    #[test]
    fn exact_after_many_bounces() {
        // After 10^5 full periods (a simulated month of bouncing) the gate is back where it began.
        let m = motion(0.8, 2.0, 0.3, Direction::East);
        let (e, v) = m.east_at(10.0 * 1e5);
        assert!((e - 0.3).abs() < 1e-9, "{e}");
        assert_eq!(v, 0.8);
    }

    #[test]
    fn rejects_bad_configs_with_field_names() {
        let mut g = GateConfig::at_depth(4.0);
        g.phase_m = 3.0;
        let err = g.validate(1).unwrap_err().to_string();
        assert!(err.contains("gates[1].phase_m"), "{err}");
        let mut g = GateConfig::at_depth(4.0);
        g.minor_radius_m = 0.9;
        assert!(g.validate(0).unwrap_err().to_string().contains("major_radius_m"));
        let mut g = GateConfig::at_depth(f64::NAN);
        g.speed_m_s = 1.0;
        assert!(g.validate(0).unwrap_err().to_string().contains("depth_m"));
        let mut g = GateConfig::at_depth(4.0);
        g.center_height_m = 0.5;
        assert!(g.validate(0).unwrap_err().to_string().contains("center_height_m"));
        let mut g = GateConfig { speed_m_s: 30.0, phase_m: 0.0, ..GateConfig::at_depth(4.0) };
        g.half_range_m = 1e-7;
        assert!(g.validate(0).unwrap_err().to_string().contains("half_range_m"));
        g.half_range_m = 0.0;
        g.validate(0).expect("no bounce: a still gate");
        g.half_range_m = MIN_HALF_RANGE_M;
        g.validate(0).expect("the shortest bounce");
        // A gate that does not move never turns: any range will do.
        let still =
            GateConfig { speed_m_s: 0.0, half_range_m: 1e-7, phase_m: 0.0, ..GateConfig::at_depth(4.0) };
        still.validate(0).expect("a still gate with a tiny range");
    }

    proptest! {
        #[test]
        fn stays_in_bounds_and_velocity_matches_motion(
            speed in 0.01f64..10.0, l in 0.1f64..5.0, phase_frac in -1.0f64..=1.0,
            east_first in any::<bool>(), t in -1.0e4f64..1.0e4,
        ) {
            let dir = if east_first { Direction::East } else { Direction::West };
            let m = motion(speed, l, phase_frac * l, dir);
            let (e, v) = m.east_at(t);
            prop_assert!(e.abs() <= l + 1e-9);
            prop_assert!((v.abs() - speed).abs() < 1e-12);
            // Away from a bound, a small step moves the gate by v·dt.
            let dt = 1e-4;
            let (e2, _) = m.east_at(t + dt);
            if (l - e.abs()) > speed * dt * 2.0 + 1e-9 && (l - e2.abs()) > 1e-9 {
                prop_assert!((e2 - e - v * dt).abs() < 1e-7, "e={} e2={} v={}", e, e2, v);
            }
            // Continuous: never jumps by more than the distance travelled.
            prop_assert!((e2 - e).abs() <= speed * dt + 1e-7);
        }
    }
}
