//! What a scored flight reports: plain serialisable data for results files.

use serde::{Deserialize, Serialize};

/// What was hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum CollisionKind {
    Gate { id: u32 },
    Wall { index: u32 },
    Ground,
}

/// A contact event.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    pub t_s: f64,
    pub kind: CollisionKind,
    pub pos_ned_m: [f64; 3],
    pub speed_m_s: f64,
}

/// The first forward crossing of one gate's plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GateCrossing {
    pub t_s: f64,
    /// Vehicle centre at the crossing, local NED, m.
    pub pos_ned_m: [f64; 3],
    /// Distance from the ring's axis at the crossing, m.
    pub radial_offset_m: f64,
    /// Whether that is within the opening radius.
    pub inside_opening: bool,
}

/// Per-gate figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GateScore {
    pub id: u32,
    pub crossing: Option<GateCrossing>,
    /// Smallest sphere-surface to tube-surface distance over the run, m (negative = overlap).
    pub min_clearance_m: f64,
    pub contact: bool,
}

/// The figures of one flight; serialisable for results files.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightScore {
    pub scenario: String,
    pub seed: u64,
    pub passed: bool,
    pub stopped_safely: bool,
    /// Passed, stopped safely and never touched anything.
    pub success: bool,
    pub collision: Option<Collision>,
    pub collision_count: u32,
    pub gates: Vec<GateScore>,
    /// Smallest clearance to any ring over the run, m (`None` without gates).
    pub min_clearance_m: Option<f64>,
    /// Smallest clearance to any wall over the run, m (`None` without walls).
    pub min_wall_clearance_m: Option<f64>,
    pub segment_start_s: Option<f64>,
    pub segment_end_s: Option<f64>,
    /// Segment duration, s (0 before the segment starts).
    pub flight_time_s: f64,
    /// Distance travelled in the segment (sum of step chords, ≈ ∫|v| dt), m.
    pub path_length_m: f64,
    /// Electrical energy drawn in the segment, J.
    pub energy_j: f64,
    /// Electrical energy drawn over the whole run, J.
    pub total_energy_j: f64,
    pub total_path_length_m: f64,
    pub max_speed_m_s: f64,
    /// When the vehicle came to rest after passing, s.
    pub stopped_at_s: Option<f64>,
    /// Time of the latest step scored, s.
    pub elapsed_s: f64,
}
