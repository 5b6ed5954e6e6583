//! Scenarios: one TOML file says everything about a flight's setting — seed, physics step,
//! airframe, where the vehicle starts, the gates, the room and walls, scoring thresholds,
//! autopilot parameter overrides and the sensors.
//!
//! Typed serde structs, unknown keys rejected, every default documented on its field, and
//! [`Scenario::validate`] naming the offending field. Randomised variants for sweeps come
//! from [`Scenario::randomized`], deterministic in their seed. Shipped examples live in
//! `simulator/scenarios/`. This module only describes a flight; [`crate::sim::Sim`] runs it.
//!
//! Frames: local NED with its origin on the floor at the nominal take-off point; the start
//! line is North = 0 and the gates bounce about East = 0. A start offset moves the vehicle,
//! not the origin.

mod random;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

pub use random::RandomRanges;

use crate::airframe::{Airframe, AirframeError};
use crate::camera::SensorsConfig;
use crate::world::scoring::ScoringConfig;
use crate::world::{GateConfig, RoomConfig, WallConfig, WorldConfig, WorldError};

/// Why a scenario was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("invalid scenario TOML{}: {source}", path.as_ref().map(|p| format!(" in {}", p.display())).unwrap_or_default())]
    Parse { path: Option<PathBuf>, source: toml::de::Error },
    #[error("invalid scenario: {field}: {reason}")]
    Invalid { field: String, reason: String },
    #[error("airframe `{name}`: {source}")]
    Airframe { name: String, source: AirframeError },
    #[error("cannot write scenario TOML: {0}")]
    Serialize(#[from] toml::ser::Error),
}

impl From<WorldError> for ScenarioError {
    fn from(e: WorldError) -> Self {
        match e {
            WorldError::Invalid { field, reason } => ScenarioError::Invalid { field, reason },
        }
    }
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid { field: field.into(), reason: reason.into() }
}

fn default_dt() -> f64 {
    0.001
}

/// `[physics]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Fixed physics step, s (default 0.001 = 1 kHz). A whole number of microseconds,
    /// 50 µs – 20 ms.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self { dt_s: default_dt() }
    }
}

impl PhysicsConfig {
    /// The step in whole microseconds (valid after [`Scenario::validate`]).
    pub fn dt_us(&self) -> u64 {
        (self.dt_s * 1e6).round() as u64
    }
}

fn default_airframe() -> String {
    "bebop2".into()
}
fn default_bounding_radius() -> f64 {
    0.2
}

/// `[vehicle]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// `"bebop2"` (built in) or a path to an airframe TOML, relative to the scenario file
    /// (default `"bebop2"`).
    #[serde(default = "default_airframe")]
    pub airframe: String,
    /// Lateral start offset: the vehicle stands on the floor at North 0, East this, m,
    /// within ±2 (default 0).
    #[serde(default)]
    pub start_east_m: f64,
    /// Vertical start offset: the flight starts at the first gate's centre height plus
    /// this, m, positive up, within ±2 (default 0). The vehicle still stands on the floor:
    /// this sets `MIS_TAKEOFF_ALT` unless the `[autopilot]` table sets it. The resulting
    /// altitude must be at least 0.5 m (and 0.5 m below a ceiling).
    #[serde(default)]
    pub start_altitude_offset_m: f64,
    /// Radius of the sphere that stands for the vehicle in contact checks, m (default 0.2:
    /// a Bebop 2 measures 0.38 m × 0.33 m with its hull, so the sphere encloses the rotor
    /// discs and the hull from the centre of mass).
    #[serde(default = "default_bounding_radius")]
    pub bounding_radius_m: f64,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            airframe: default_airframe(),
            start_east_m: 0.0,
            start_altitude_offset_m: 0.0,
            bounding_radius_m: default_bounding_radius(),
        }
    }
}

/// A flight's whole setting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, carried into results (required).
    pub name: String,
    /// Free text (default empty).
    #[serde(default)]
    pub description: String,
    /// Master seed for every random source of the flight (required).
    pub seed: u64,
    #[serde(default)]
    pub physics: PhysicsConfig,
    #[serde(default)]
    pub vehicle: VehicleConfig,
    /// `[[gates]]`, flown in order of depth (default none).
    #[serde(default)]
    pub gates: Vec<GateConfig>,
    /// `[room]`: walls and ceiling around the course (default none).
    #[serde(default)]
    pub room: Option<RoomConfig>,
    /// `[[walls]]`: extra boxes (default none).
    #[serde(default)]
    pub walls: Vec<WallConfig>,
    #[serde(default)]
    pub scoring: ScoringConfig,
    /// `[autopilot]`: PX4 parameter overrides, name → value (integers for integer
    /// parameters). Names are checked against the autopilot's table when a sim is built.
    #[serde(default)]
    pub autopilot: BTreeMap<String, f64>,
    /// `[sensors]`: the event and depth cameras (defaults when absent; see
    /// [`crate::camera::SensorsConfig`]). Checked when the scenario is loaded.
    #[serde(default)]
    pub sensors: Option<SensorsConfig>,
    /// Directory of the file this came from, for resolving relative paths.
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
}

impl Scenario {
    /// Parses and validates scenario TOML text (relative paths resolve from the CWD).
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let s: Scenario =
            toml::from_str(text).map_err(|source| ScenarioError::Parse { path: None, source })?;
        s.validate()?;
        Ok(s)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScenarioError::Io { path: path.to_path_buf(), source })?;
        let mut s: Scenario = toml::from_str(&text)
            .map_err(|source| ScenarioError::Parse { path: Some(path.to_path_buf()), source })?;
        s.base_dir = path.parent().map(Path::to_path_buf);
        s.validate()?;
        Ok(s)
    }

    /// The scenario as TOML text (round-trips through [`Scenario::from_toml_str`]).
    pub fn to_toml_string(&self) -> Result<String, ScenarioError> {
        Ok(toml::to_string(self)?)
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.name.trim().is_empty() || self.name.len() > 128 {
            return Err(invalid("name", "must be 1–128 characters"));
        }
        let dt = self.physics.dt_s;
        if !(dt.is_finite() && (50e-6..=20e-3).contains(&dt)) {
            return Err(invalid("physics.dt_s", format!("must be within 0.00005..=0.02 s, got {dt}")));
        }
        if ((dt * 1e6).round() - dt * 1e6).abs() > 1e-6 {
            return Err(invalid("physics.dt_s", format!("must be a whole number of microseconds, got {dt}")));
        }
        let v = &self.vehicle;
        if v.airframe.trim().is_empty() {
            return Err(invalid("vehicle.airframe", "must be \"bebop2\" or a file path"));
        }
        for (field, val) in
            [("start_east_m", v.start_east_m), ("start_altitude_offset_m", v.start_altitude_offset_m)]
        {
            if !(val.is_finite() && val.abs() <= 2.0) {
                return Err(invalid(format!("vehicle.{field}"), format!("must be within ±2 m, got {val}")));
            }
        }
        if !(v.bounding_radius_m.is_finite() && v.bounding_radius_m > 0.0 && v.bounding_radius_m <= 2.0) {
            return Err(invalid(
                "vehicle.bounding_radius_m",
                format!("must be within (0, 2] m, got {}", v.bounding_radius_m),
            ));
        }
        self.world_config().validate()?;
        self.scoring.validate()?;
        if let Some(sensors) = &self.sensors {
            sensors.validate().map_err(|reason| invalid("sensors", reason))?;
        }
        let alt = self.start_altitude_m();
        if alt < 0.5 {
            return Err(invalid(
                "vehicle.start_altitude_offset_m",
                format!("puts the start altitude at {alt} m; it must be at least 0.5 m"),
            ));
        }
        if let Some(room) = self.room.filter(|r| r.ceiling)
            && alt > room.height_m - 0.5
        {
            return Err(invalid(
                "vehicle.start_altitude_offset_m",
                format!(
                    "puts the start altitude at {alt} m, within 0.5 m of the ceiling at {} m",
                    room.height_m
                ),
            ));
        }
        if let Some(room) = &self.room
            && v.start_east_m.abs() + v.bounding_radius_m >= room.half_width_m
        {
            return Err(invalid("vehicle.start_east_m", "puts the vehicle in a room wall"));
        }
        if let Some(room) = &self.room
            && room.beyond_last_gate_m <= v.bounding_radius_m
        {
            return Err(invalid(
                "room.beyond_last_gate_m",
                format!(
                    "{} m leaves the vehicle (bounding radius {} m) no way through the last gate's plane",
                    room.beyond_last_gate_m, v.bounding_radius_m
                ),
            ));
        }
        self.check_start_clear()?;
        self.world_config().check_course_spacing(2.0 * v.bounding_radius_m)?;
        for (name, value) in &self.autopilot {
            let ok_name = !name.is_empty()
                && name.len() <= 16
                && name.bytes().all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_');
            if !ok_name {
                return Err(invalid(
                    format!("autopilot.{name}"),
                    "parameter names are 1–16 characters of A–Z, 0–9 and _",
                ));
            }
            if !value.is_finite() {
                return Err(invalid(
                    format!("autopilot.{name}"),
                    format!("must be a finite number, got {value}"),
                ));
            }
        }
        Ok(())
    }

    /// The vehicle's bounding sphere, standing at the start, must be clear of every wall, and
    /// on its way straight up to the start altitude clear of every gate's swept ring (its
    /// bounding box, as for the walls: a flight that starts in contact can never succeed).
    fn check_start_clear(&self) -> Result<(), ScenarioError> {
        let world = self.world_config();
        let (start, r) = (self.start_pos_ned(), self.vehicle.bounding_radius_m);
        let top_down_m = -self.start_altitude_m();
        for (i, gate) in self.gates.iter().enumerate() {
            let swept = gate.swept_box();
            // Along the vertical take-off the box's distance is least at its centre height
            // (clamped to the climb): flat across the box's height, growing outside it.
            let centre_down_m = 0.5 * (swept.min_ned.z + swept.max_ned.z);
            let closest = Vector3::new(start.x, start.y, centre_down_m.clamp(top_down_m, start.z));
            let clearance = swept.signed_distance(&closest) - r;
            if clearance <= 0.0 {
                return Err(invalid(
                    format!("gates[{i}].depth_m"),
                    format!(
                        "gate {i}'s ring sweeps North {}..{} m; the vehicle's {r} m bounding sphere, \
                         climbing from the start (North 0, East {} m) to {} m, comes {} m into it",
                        swept.min_ned.x, swept.max_ned.x, start.y, -top_down_m, -clearance
                    ),
                ));
            }
        }
        for (i, wall) in world.walls().iter().enumerate() {
            let clearance = wall.aabb.signed_distance(&start) - r;
            if clearance <= 0.0 {
                return Err(invalid(
                    world.wall_field(i),
                    format!(
                        "the vehicle's {r} m bounding sphere at the start (North 0, East {} m, on the \
                         floor) is {} m into the {}; it must start clear of every wall",
                        start.y,
                        -clearance,
                        world.wall_name(i)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The world this scenario describes (texture seeds derived from the scenario seed).
    pub fn world_config(&self) -> WorldConfig {
        WorldConfig {
            gates: self.gates.clone(),
            room: self.room,
            walls: self.walls.clone(),
            texture_seed: self.seed,
        }
    }

    /// Where the vehicle stands at t = 0, local NED, m (on the floor).
    pub fn start_pos_ned(&self) -> Vector3<f64> {
        Vector3::new(0.0, self.vehicle.start_east_m, 0.0)
    }

    /// The altitude the flight starts from: first gate's centre height (1.5 m without
    /// gates) plus the vertical offset, m.
    pub fn start_altitude_m(&self) -> f64 {
        let gate_height = self.gates.first().map_or(1.5, |g| g.center_height_m);
        gate_height + self.vehicle.start_altitude_offset_m
    }

    /// The airframe: the built-in Bebop 2 or the named file.
    pub fn airframe(&self) -> Result<Airframe, ScenarioError> {
        let name = self.vehicle.airframe.as_str();
        if name == "bebop2" {
            return Ok(Airframe::bebop2());
        }
        let path = match &self.base_dir {
            Some(dir) if Path::new(name).is_relative() => dir.join(name),
            _ => PathBuf::from(name),
        };
        Airframe::load(&path).map_err(|source| ScenarioError::Airframe { name: name.to_owned(), source })
    }
}

#[cfg(test)]
#[path = "scenario_tests.rs"]
mod tests;
