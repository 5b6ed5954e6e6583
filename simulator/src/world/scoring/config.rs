//! Scoring thresholds and the choice of segment start (`[scoring]` in a scenario).

use serde::{Deserialize, Serialize};

use crate::world::WorldError;

/// What starts the scored segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SegmentStart {
    /// The first step the vehicle is off the ground.
    #[default]
    LeaveGround,
    /// The first step the autopilot is in offboard mode (the simulator marks it).
    Offboard,
    /// Only an explicit [`super::Scorer::start_segment`] call (e.g. from an evaluation script).
    Manual,
}

fn default_rest_speed() -> f64 {
    0.1
}
fn default_rest_dwell() -> f64 {
    0.5
}
fn default_touchdown_down() -> f64 {
    1.0
}
fn default_touchdown_horizontal() -> f64 {
    1.0
}

/// Scoring thresholds (`[scoring]` in a scenario).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScoringConfig {
    /// What starts the scored segment (default `"leave_ground"`).
    #[serde(default)]
    pub segment_start: SegmentStart,
    /// Speed below which the vehicle counts as at rest, m/s (default 0.1).
    #[serde(default = "default_rest_speed")]
    pub rest_speed_m_s: f64,
    /// How long it must stay below that speed, s (default 0.5).
    #[serde(default = "default_rest_dwell")]
    pub rest_dwell_s: f64,
    /// Touching the floor faster than this downwards is a crash, m/s (default 1.0; PX4
    /// lands at `MPC_LAND_SPEED` = 0.7).
    #[serde(default = "default_touchdown_down")]
    pub max_touchdown_down_speed_m_s: f64,
    /// Touching the floor faster than this horizontally is a crash, m/s (default 1.0).
    #[serde(default = "default_touchdown_horizontal")]
    pub max_touchdown_horizontal_speed_m_s: f64,
}

impl Default for ScoringConfig {
    fn default() -> Self {
        Self {
            segment_start: SegmentStart::default(),
            rest_speed_m_s: default_rest_speed(),
            rest_dwell_s: default_rest_dwell(),
            max_touchdown_down_speed_m_s: default_touchdown_down(),
            max_touchdown_horizontal_speed_m_s: default_touchdown_horizontal(),
        }
    }
}

impl ScoringConfig {
    pub fn validate(&self) -> Result<(), WorldError> {
        for (field, v) in [
            ("rest_speed_m_s", self.rest_speed_m_s),
            ("rest_dwell_s", self.rest_dwell_s),
            ("max_touchdown_down_speed_m_s", self.max_touchdown_down_speed_m_s),
            ("max_touchdown_horizontal_speed_m_s", self.max_touchdown_horizontal_speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 100.0) {
                return Err(WorldError::Invalid {
                    field: format!("scoring.{field}"),
                    reason: format!("must be within (0, 100], got {v}"),
                });
            }
        }
        Ok(())
    }
}
