//! Static solids of the world: explicit wall boxes and a room built around the course.
//!
//! Walls are axis-aligned boxes standing on (or above) the floor at `down = 0`. Each carries
//! a texture seed, so that the cameras can paint it with a deterministic pattern. This module
//! only turns configuration into boxes; distances live in `geometry`, contact in `scoring`.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::WorldError;
use super::geometry::Aabb;

/// A static solid box with the seed of its surface texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    pub aabb: Aabb,
    pub texture_seed: u64,
}

/// One explicit box (`[[walls]]`), local NED, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallConfig {
    /// Corner with the smallest North, East and Down.
    pub min_ned: [f64; 3],
    /// Corner with the largest North, East and Down (Down ≤ 0: walls do not sink into the floor).
    pub max_ned: [f64; 3],
    /// Texture seed; default derived from the scenario seed and the wall's index.
    #[serde(default)]
    pub texture_seed: Option<u64>,
}

fn default_behind() -> f64 {
    3.0
}
fn default_beyond() -> f64 {
    4.0
}
fn default_half_width() -> f64 {
    5.0
}
fn default_height() -> f64 {
    4.0
}
fn default_thickness() -> f64 {
    0.2
}
fn default_ceiling() -> bool {
    true
}

/// A closed room around the course (`[room]`): four walls and, optionally, a ceiling.
///
/// The room is sized from the course, so a randomised depth never puts a gate in a wall:
/// its inner faces are at North = −`behind_start_m` and North = deepest gate +
/// `beyond_last_gate_m`, East = ±`half_width_m`, and the ceiling at height `height_m`.
/// Validation rejects a room whose walls reach a ring's sweep or the vehicle's start (so
/// `beyond_last_gate_m` must exceed the tube radius and `behind_start_m` the vehicle's
/// bounding radius).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomConfig {
    /// Free space behind the start line, m (default 3.0).
    #[serde(default = "default_behind")]
    pub behind_start_m: f64,
    /// Free space beyond the deepest gate plane, m (default 4.0).
    #[serde(default = "default_beyond")]
    pub beyond_last_gate_m: f64,
    /// Inner half width across East, m (default 5.0).
    #[serde(default = "default_half_width")]
    pub half_width_m: f64,
    /// Inner height (floor to ceiling), m (default 4.0).
    #[serde(default = "default_height")]
    pub height_m: f64,
    /// Wall and ceiling thickness, m (default 0.2).
    #[serde(default = "default_thickness")]
    pub thickness_m: f64,
    /// Whether the room has a ceiling (default true).
    #[serde(default = "default_ceiling")]
    pub ceiling: bool,
}

impl Default for RoomConfig {
    fn default() -> Self {
        Self {
            behind_start_m: default_behind(),
            beyond_last_gate_m: default_beyond(),
            half_width_m: default_half_width(),
            height_m: default_height(),
            thickness_m: default_thickness(),
            ceiling: default_ceiling(),
        }
    }
}

fn invalid(field: String, reason: String) -> WorldError {
    WorldError::Invalid { field, reason }
}

impl RoomConfig {
    pub fn validate(&self) -> Result<(), WorldError> {
        for (field, v) in [
            ("behind_start_m", self.behind_start_m),
            ("beyond_last_gate_m", self.beyond_last_gate_m),
            ("half_width_m", self.half_width_m),
            ("height_m", self.height_m),
            ("thickness_m", self.thickness_m),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return Err(invalid(format!("room.{field}"), format!("must be within (0, 1000] m, got {v}")));
            }
        }
        Ok(())
    }

    /// The room's boxes for a course whose deepest gate plane is at North = `max_depth_m`.
    /// Texture seeds are `seed_of(0..)` in the order north, south, east, west, ceiling.
    pub fn walls(&self, max_depth_m: f64, mut seed_of: impl FnMut(usize) -> u64) -> Vec<Wall> {
        let t = self.thickness_m;
        let n_lo = -self.behind_start_m;
        let n_hi = max_depth_m + self.beyond_last_gate_m;
        let w = self.half_width_m;
        let top = -self.height_m;
        let boxes = [
            // North wall (beyond the gates) and south wall (behind the start).
            ([n_hi, -w - t, top], [n_hi + t, w + t, 0.0]),
            ([n_lo - t, -w - t, top], [n_lo, w + t, 0.0]),
            // East and west walls.
            ([n_lo - t, w, top], [n_hi + t, w + t, 0.0]),
            ([n_lo - t, -w - t, top], [n_hi + t, -w, 0.0]),
            // Ceiling.
            ([n_lo - t, -w - t, top - t], [n_hi + t, w + t, top]),
        ];
        let count = if self.ceiling { 5 } else { 4 };
        boxes[..count]
            .iter()
            .enumerate()
            .map(|(i, (lo, hi))| Wall {
                aabb: Aabb { min_ned: Vector3::from(*lo), max_ned: Vector3::from(*hi) },
                texture_seed: seed_of(i),
            })
            .collect()
    }
}

impl WallConfig {
    pub fn validate(&self, index: usize) -> Result<(), WorldError> {
        let field = |f: &str| format!("walls[{index}].{f}");
        for (name, c) in [("min_ned", self.min_ned), ("max_ned", self.max_ned)] {
            if c.iter().any(|v| !v.is_finite() || v.abs() > 1.0e4) {
                return Err(invalid(field(name), format!("must be finite and within ±10 km, got {c:?}")));
            }
        }
        if (0..3).any(|i| self.min_ned[i] >= self.max_ned[i]) {
            return Err(invalid(
                field("max_ned"),
                format!("must exceed min_ned on every axis: min {:?}, max {:?}", self.min_ned, self.max_ned),
            ));
        }
        if self.max_ned[2] > 0.0 {
            return Err(invalid(
                field("max_ned"),
                format!("down must be ≤ 0 (the floor is at down = 0), got {}", self.max_ned[2]),
            ));
        }
        Ok(())
    }

    pub fn wall(&self, default_seed: u64) -> Wall {
        Wall {
            aabb: Aabb { min_ned: Vector3::from(self.min_ned), max_ned: Vector3::from(self.max_ned) },
            texture_seed: self.texture_seed.unwrap_or(default_seed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn room_encloses_the_course() {
        let room = RoomConfig::default();
        let walls = room.walls(9.0, |i| i as u64);
        assert_eq!(walls.len(), 5);
        // Start, gate centre and the space around them are inside the room, clear of every box.
        for p in [Vector3::new(0.0, 0.0, -0.1), Vector3::new(9.0, 2.0, -1.5), Vector3::new(12.9, -4.9, -3.9)]
        {
            for w in &walls {
                assert!(w.aabb.signed_distance(&p) > 0.0, "{p:?} inside {w:?}");
            }
        }
        // Just beyond the north face is inside the north wall.
        assert!(walls[0].aabb.signed_distance(&Vector3::new(13.1, 0.0, -1.0)) < 0.0);
        assert!(walls[4].aabb.signed_distance(&Vector3::new(5.0, 0.0, -4.1)) < 0.0);
        assert_eq!(RoomConfig { ceiling: false, ..room }.walls(9.0, |_| 0).len(), 4);
    }

    #[test]
    fn wall_validation_names_the_field() {
        let w = WallConfig { min_ned: [0.0, 0.0, -2.0], max_ned: [1.0, 0.0, 0.0], texture_seed: None };
        assert!(w.validate(2).unwrap_err().to_string().contains("walls[2].max_ned"));
        let w = WallConfig { min_ned: [0.0, 0.0, -2.0], max_ned: [1.0, 1.0, 0.5], texture_seed: None };
        assert!(w.validate(0).unwrap_err().to_string().contains("down must be"));
        let r = RoomConfig { height_m: -1.0, ..RoomConfig::default() };
        assert!(r.validate().unwrap_err().to_string().contains("room.height_m"));
    }
}
