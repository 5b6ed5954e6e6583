//! The emulator's side of the comparison: the DVS emulator (`realistic` pixel model, DAVIS346
//! geometry unless told otherwise) looking at a comparable scene — a textured wall ahead, the
//! textured floor below and a ring gate sliding across — while the camera translates sideways
//! at walking speed, as a hand-held or drone-mounted DAVIS346 would.

use nalgebra::Vector3;
use serde::Serialize;

use super::stats::{EventStats, StatsBuilder};
use crate::camera::{SensorError, SensorOutputs, SensorSuite, SensorsConfig};
use crate::vehicle::VehicleState;
use crate::world::{GateConfig, WallConfig, World, WorldConfig, WorldError};

/// Why the emulated run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum EmulatedError {
    #[error(transparent)]
    Sensors(#[from] SensorError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("scene: {0}")]
    Scene(String),
}

/// The scene and motion of the emulated recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SceneSpec {
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Camera speed to the East (sideways), m/s.
    pub camera_speed_m_s: f64,
    /// Distance from the camera to the textured wall ahead, m.
    pub wall_distance_m: f64,
    /// Distance to the gate plane, m.
    pub gate_depth_m: f64,
    /// Gate speed across the view, m/s.
    pub gate_speed_m_s: f64,
    /// Seed of the textures and of the pixel model.
    pub seed: u64,
    /// Simulation step, µs.
    pub step_us: u64,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            duration_s: 5.0,
            camera_speed_m_s: 1.0,
            wall_distance_m: 4.0,
            gate_depth_m: 2.0,
            gate_speed_m_s: 0.8,
            seed: 1,
            step_us: 1000,
        }
    }
}

impl SceneSpec {
    fn validate(&self) -> Result<(), EmulatedError> {
        let bad = |m: &str| Err(EmulatedError::Scene(m.to_owned()));
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 600.0) {
            return bad("duration_s must be in (0, 600]");
        }
        if !(self.camera_speed_m_s.is_finite() && self.camera_speed_m_s.abs() <= 20.0) {
            return bad("camera_speed_m_s must be finite, |v| <= 20");
        }
        if !(self.gate_depth_m > 0.5 && self.wall_distance_m > self.gate_depth_m + 0.5) {
            return bad("need 0.5 < gate_depth_m and gate_depth_m + 0.5 < wall_distance_m");
        }
        if !(1..=100_000).contains(&self.step_us) {
            return bad("step_us must be in 1..=100000");
        }
        Ok(())
    }

    /// The world: a wall across the view at `wall_distance_m`, 20 m wide, 4 m high; a gate.
    pub fn world_config(&self) -> WorldConfig {
        let d = self.wall_distance_m;
        let mut gate = GateConfig::at_depth(self.gate_depth_m);
        gate.speed_m_s = self.gate_speed_m_s;
        WorldConfig {
            gates: vec![gate],
            room: None,
            walls: vec![WallConfig {
                min_ned: [d, -10.0, -4.0],
                max_ned: [d + 0.2, 10.0, 0.0],
                texture_seed: None,
            }],
            texture_seed: self.seed,
        }
    }
}

/// Runs the emulator over the scene and returns the statistics of every event it produced.
pub fn emulate(spec: &SceneSpec, sensors: &SensorsConfig) -> Result<EventStats, EmulatedError> {
    spec.validate()?;
    let mut sensors = sensors.clone();
    sensors.depth.enabled = false;
    sensors.dvs.enabled = true;
    let mut suite = SensorSuite::new(&sensors, spec.seed)?;
    let mut world = World::new(&spec.world_config())?;
    let model = *suite.dvs_model();
    let mut stats = StatsBuilder::new(model.width as u16, model.height as u16);
    let mut out = SensorOutputs::default();
    let start = Vector3::new(0.0, -0.5 * spec.camera_speed_m_s * spec.duration_s, -1.5);
    let mut state = VehicleState::at_rest(start);
    state.on_ground = false;
    state.vel_ned = Vector3::new(0.0, spec.camera_speed_m_s, 0.0);
    let steps = (spec.duration_s * 1e6 / spec.step_us as f64).round() as u64;
    for k in 0..=steps {
        let t_us = k * spec.step_us;
        let t_s = t_us as f64 * 1e-6;
        world.advance_to(t_s);
        state.pos_ned = start + state.vel_ned * t_s;
        suite.step(t_s, &state, &world, &mut out);
        for (h, events) in &out.event_batches {
            for e in events {
                let t = (h.t_start_us + u64::from(e.t_offset_us)) as i64;
                stats.push(
                    t,
                    i64::from(e.x),
                    i64::from(e.y),
                    e.polarity == neuronav_protocol::events::Polarity::On,
                );
            }
        }
    }
    let name = format!(
        "emulator {}x{} {:?}, camera {} m/s sideways, wall at {} m, gate at {} m moving {} m/s",
        model.width,
        model.height,
        sensors.dvs.model.preset,
        spec.camera_speed_m_s,
        spec.wall_distance_m,
        spec.gate_depth_m,
        spec.gate_speed_m_s
    );
    Ok(stats.finish(&name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moving_camera_produces_balanced_events_and_a_static_one_far_fewer() {
        let sensors = SensorsConfig::preset("davis346_realistic").unwrap();
        let spec = SceneSpec { duration_s: 0.2, gate_speed_m_s: 0.0, ..SceneSpec::default() };
        let moving = emulate(&spec, &sensors).unwrap();
        let still = emulate(&SceneSpec { camera_speed_m_s: 0.0, ..spec }, &sensors).unwrap();
        assert_eq!((moving.width, moving.height, moving.rejected), (346, 260, 0));
        assert!(
            moving.events > 10 * still.events.max(1),
            "moving {} vs still {}",
            moving.events,
            still.events
        );
        assert!((0.2..0.8).contains(&moving.on_fraction), "{}", moving.on_fraction);
        assert!(moving.active_fraction > 0.1, "{}", moving.active_fraction);
        assert!(emulate(&SceneSpec { duration_s: -1.0, ..spec }, &sensors).is_err());
    }
}
