//! Randomised scenario variants for sweeps: a base scenario plus ranges, drawn from a seeded
//! ChaCha8 stream, so the same (base, seed, ranges) always gives the same variant.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Scenario, ScenarioError, invalid};
use crate::world::Direction;

fn default_depth() -> [f64; 2] {
    [2.0, 9.0]
}
fn default_speed() -> [f64; 2] {
    [0.8, 4.0]
}
fn default_east() -> [f64; 2] {
    [-2.0, 2.0]
}
fn default_altitude() -> [f64; 2] {
    [-0.5, 1.0]
}
fn default_true() -> bool {
    true
}

/// What a randomised variant draws, each `[low, high]` inclusive and uniform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomRanges {
    /// Depth of each gate plane, m (default [2, 9]); several gates are sorted by depth. A
    /// depth too close to an earlier gate's (see
    /// [`crate::world::WorldConfig::check_course_spacing`]) is drawn again from the same stream.
    #[serde(default = "default_depth")]
    pub depth_m: [f64; 2],
    /// Lateral speed of each gate, m/s (default [0.8, 4.0]: EV-Planner to the paper).
    #[serde(default = "default_speed")]
    pub gate_speed_m_s: [f64; 2],
    /// `vehicle.start_east_m` (default [−2, 2]).
    #[serde(default = "default_east")]
    pub start_east_m: [f64; 2],
    /// `vehicle.start_altitude_offset_m` (default [−0.5, 1.0]: 1.0–2.5 m up under a 4 m
    /// ceiling with the default gate).
    #[serde(default = "default_altitude")]
    pub start_altitude_offset_m: [f64; 2],
    /// Draw each gate's phase uniformly over [−L, L] (default true).
    #[serde(default = "default_true")]
    pub phase: bool,
    /// Draw each gate's direction (default true).
    #[serde(default = "default_true")]
    pub direction: bool,
}

impl Default for RandomRanges {
    fn default() -> Self {
        Self {
            depth_m: default_depth(),
            gate_speed_m_s: default_speed(),
            start_east_m: default_east(),
            start_altitude_offset_m: default_altitude(),
            phase: true,
            direction: true,
        }
    }
}

impl RandomRanges {
    pub fn validate(&self) -> Result<(), ScenarioError> {
        for (field, [lo, hi]) in [
            ("depth_m", self.depth_m),
            ("gate_speed_m_s", self.gate_speed_m_s),
            ("start_east_m", self.start_east_m),
            ("start_altitude_offset_m", self.start_altitude_offset_m),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(invalid(
                    format!("ranges.{field}"),
                    format!("must be [low, high] with low ≤ high, got [{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }
}

/// Depth draws per gate before a variant is given up.
const MAX_DEPTH_DRAWS: u32 = 1000;

fn draw(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    if lo == hi { lo } else { rng.random_range(lo..=hi) }
}

impl Scenario {
    /// A variant of this scenario with gate depths, speeds, phases, directions and the start
    /// offsets drawn from `ranges` with `seed` (gate by gate, in that order, a depth redrawn
    /// while it is too close to an earlier gate's). The variant carries `seed` and is named
    /// `<name>-<seed>`; it is validated before it is returned.
    pub fn randomized(&self, seed: u64, ranges: &RandomRanges) -> Result<Scenario, ScenarioError> {
        ranges.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut s = self.clone();
        s.seed = seed;
        s.name = format!("{}-{seed}", self.name);
        s.vehicle.start_east_m = draw(&mut rng, ranges.start_east_m);
        s.vehicle.start_altitude_offset_m = draw(&mut rng, ranges.start_altitude_offset_m);
        let clearance_m = 2.0 * s.vehicle.bounding_radius_m;
        for k in 0..s.gates.len() {
            let (placed, rest) = s.gates.split_at_mut(k);
            let gate = &mut rest[0];
            gate.depth_m = draw(&mut rng, ranges.depth_m);
            gate.speed_m_s = draw(&mut rng, ranges.gate_speed_m_s);
            if ranges.phase {
                gate.phase_m = draw(&mut rng, [-gate.half_range_m, gate.half_range_m]);
            }
            if ranges.direction {
                gate.direction = if rng.random_bool(0.5) { Direction::East } else { Direction::West };
            }
            let mut draws = 1;
            while placed.iter().any(|p| gate.too_close_on_course(p, clearance_m).is_some()) {
                if draws == MAX_DEPTH_DRAWS || ranges.depth_m[0] == ranges.depth_m[1] {
                    return Err(invalid(
                        "ranges.depth_m",
                        format!(
                            "found no depth in [{}, {}] m for gate {k} far enough from the gates \
                             before it after {draws} draws",
                            ranges.depth_m[0], ranges.depth_m[1]
                        ),
                    ));
                }
                gate.depth_m = draw(&mut rng, ranges.depth_m);
                draws += 1;
            }
        }
        s.gates.sort_by(|a, b| a.depth_m.total_cmp(&b.depth_m));
        s.validate()?;
        Ok(s)
    }
}
