//! The emulator's side of the comparison: the DVS emulator (`realistic` pixel model, DAVIS346
//! geometry unless told otherwise) in two layouts:
//!
//! - [`Layout::NearGate`]: a textured wall ahead, the textured floor below and a ring gate
//!   2 m away sliding across most of the view, with the camera still or translating sideways
//!   at walking speed, as a drone-mounted DAVIS346 would see a course;
//! - [`Layout::DistantGates`]: what the simulator's world offers closest to the recording's
//!   scene (a fixed camera looking down on a street with a few distant cars): a still camera
//!   raised and pitched down over the textured floor, a textured room far behind, and small
//!   ring gates 10–20 m away crossing the view slowly.

use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

use super::stats::{EventStats, StatsBuilder};
use crate::camera::{SensorError, SensorOutputs, SensorSuite, SensorsConfig};
use crate::vehicle::VehicleState;
use crate::world::{Direction, GateConfig, RoomConfig, WallConfig, World, WorldConfig, WorldError};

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

/// What the camera looks at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Layout {
    /// Camera 1.5 m up looking level at a textured wall 20 m wide and 4 m high, with one
    /// gate (1.7 m across) between them moving East.
    NearGate {
        /// Distance from the camera to the textured wall ahead, m.
        wall_distance_m: f64,
        /// Distance to the gate plane, m.
        gate_depth_m: f64,
        /// Gate speed across the view, m/s.
        gate_speed_m_s: f64,
    },
    /// Camera `camera_height_m` up, pitched `camera_pitch_down_deg` down over the textured
    /// floor; a textured room without a ceiling whose far wall stands 4 m beyond the farthest
    /// gate and whose side walls are 10 m to either side; gates (1.7 m across, centre 1.5 m
    /// up) at `gate_depths_m`, moving across at `gate_speed_m_s` in alternating directions,
    /// all in view for the whole run.
    DistantGates {
        camera_height_m: f64,
        camera_pitch_down_deg: f64,
        gate_depths_m: [f64; 3],
        gate_speed_m_s: f64,
    },
}

impl Layout {
    /// The gate at 2 m in front of the wall at 4 m, at EV-Planner's 0.8 m/s.
    pub const NEAR_GATE: Layout =
        Layout::NearGate { wall_distance_m: 4.0, gate_depth_m: 2.0, gate_speed_m_s: 0.8 };

    /// Gates at 10, 15 and 20 m crossing at 3 m/s (36–73 px/s at the DAVIS346's 243 px focal
    /// length, of the order of the cars' image speeds in the recording's frames, judged by
    /// eye), seen from 3 m up with the camera pitched 10° down, so that the floor fills the
    /// lower image and empty sky tops it, as the street and the sky do in the recording.
    pub const DISTANT_GATES: Layout = Layout::DistantGates {
        camera_height_m: 3.0,
        camera_pitch_down_deg: 10.0,
        gate_depths_m: [10.0, 15.0, 20.0],
        gate_speed_m_s: 3.0,
    };
}

/// The scene and motion of the emulated recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SceneSpec {
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Camera speed to the East (sideways), m/s.
    pub camera_speed_m_s: f64,
    pub layout: Layout,
    /// Seed of the textures and of the pixel model.
    pub seed: u64,
    /// Simulation step, µs.
    pub step_us: u64,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self { duration_s: 5.0, camera_speed_m_s: 1.0, layout: Layout::NEAR_GATE, seed: 1, step_us: 1000 }
    }
}

/// Half the East range the distant gates sweep (room for the longest run at full speed).
const DISTANT_HALF_RANGE_M: f64 = 8.0;
/// Half width of the distant-gates room, m.
const DISTANT_ROOM_HALF_WIDTH_M: f64 = 10.0;

impl SceneSpec {
    fn validate(&self) -> Result<(), EmulatedError> {
        let bad = |m: &str| Err(EmulatedError::Scene(m.to_owned()));
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 600.0) {
            return bad("duration_s must be in (0, 600]");
        }
        if !(self.camera_speed_m_s.is_finite() && self.camera_speed_m_s.abs() <= 20.0) {
            return bad("camera_speed_m_s must be finite, |v| <= 20");
        }
        if !(1..=100_000).contains(&self.step_us) {
            return bad("step_us must be in 1..=100000");
        }
        match self.layout {
            Layout::NearGate { wall_distance_m, gate_depth_m, .. } => {
                if !(gate_depth_m > 0.5 && wall_distance_m > gate_depth_m + 0.5) {
                    return bad("need 0.5 < gate_depth_m and gate_depth_m + 0.5 < wall_distance_m");
                }
            }
            Layout::DistantGates { camera_height_m, camera_pitch_down_deg, gate_speed_m_s, .. } => {
                if !(camera_height_m > 0.1 && camera_height_m < 3.9) {
                    return bad("camera_height_m must be in (0.1, 3.9), below the room's walls");
                }
                if !(0.0..=60.0).contains(&camera_pitch_down_deg) {
                    return bad("camera_pitch_down_deg must be in [0, 60]");
                }
                // Each gate starts `travel / 2` to one side of the centre line and must not
                // reach its bounce bound during the run.
                if !(gate_speed_m_s.is_finite()
                    && gate_speed_m_s >= 0.0
                    && gate_speed_m_s * self.duration_s < 2.0 * DISTANT_HALF_RANGE_M)
                {
                    return bad("distant gates: gate_speed_m_s * duration_s must be under 16 m");
                }
            }
        }
        Ok(())
    }

    /// The world of the layout.
    pub fn world_config(&self) -> WorldConfig {
        match self.layout {
            Layout::NearGate { wall_distance_m: d, gate_depth_m, gate_speed_m_s } => {
                let mut gate = GateConfig::at_depth(gate_depth_m);
                gate.speed_m_s = gate_speed_m_s;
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
            Layout::DistantGates { gate_depths_m, gate_speed_m_s, .. } => {
                // Centred on the run: a gate moving East starts half its travel West of the
                // centre line, and the other way round.
                let half_travel = 0.5 * gate_speed_m_s * self.duration_s;
                let gates = gate_depths_m
                    .iter()
                    .enumerate()
                    .map(|(i, &depth)| {
                        let east = i % 2 == 0;
                        GateConfig {
                            speed_m_s: gate_speed_m_s,
                            half_range_m: DISTANT_HALF_RANGE_M,
                            phase_m: if east { -half_travel } else { half_travel },
                            direction: if east { Direction::East } else { Direction::West },
                            ..GateConfig::at_depth(depth)
                        }
                    })
                    .collect();
                WorldConfig {
                    gates,
                    room: Some(RoomConfig {
                        half_width_m: DISTANT_ROOM_HALF_WIDTH_M,
                        ceiling: false,
                        ..RoomConfig::default()
                    }),
                    walls: Vec::new(),
                    texture_seed: self.seed,
                }
            }
        }
    }

    /// The camera's pose at t = 0: position (NED) and attitude.
    fn start_pose(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let sideways = -0.5 * self.camera_speed_m_s * self.duration_s;
        match self.layout {
            Layout::NearGate { .. } => (Vector3::new(0.0, sideways, -1.5), UnitQuaternion::identity()),
            Layout::DistantGates { camera_height_m, camera_pitch_down_deg, .. } => (
                Vector3::new(0.0, sideways, -camera_height_m),
                UnitQuaternion::from_euler_angles(0.0, -camera_pitch_down_deg.to_radians(), 0.0),
            ),
        }
    }

    /// A one-line description of the scene.
    pub fn describe(&self) -> String {
        let v = self.camera_speed_m_s;
        let camera = if v == 0.0 { "camera still".to_owned() } else { format!("camera {v} m/s sideways") };
        match self.layout {
            Layout::NearGate { wall_distance_m, gate_depth_m, gate_speed_m_s } => format!(
                "{camera}, wall at {wall_distance_m} m, gate at {gate_depth_m} m moving {gate_speed_m_s} m/s"
            ),
            Layout::DistantGates {
                camera_height_m,
                camera_pitch_down_deg,
                gate_depths_m,
                gate_speed_m_s,
            } => {
                let [a, b, c] = gate_depths_m;
                format!(
                    "{camera} {camera_height_m} m up, pitched {camera_pitch_down_deg} deg down, \
                     gates at {a}/{b}/{c} m moving {gate_speed_m_s} m/s, textured floor and room"
                )
            }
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
    let (start, attitude) = spec.start_pose();
    let mut state = VehicleState::at_rest(start);
    state.att_frd_to_ned = attitude;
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
        "emulator {}x{} {:?}, {}",
        model.width,
        model.height,
        sensors.dvs.model.preset,
        spec.describe()
    );
    Ok(stats.finish(&name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moving_camera_produces_balanced_events_and_a_static_one_far_fewer() {
        let sensors = SensorsConfig::preset("davis346_realistic").unwrap();
        let layout = Layout::NearGate { wall_distance_m: 4.0, gate_depth_m: 2.0, gate_speed_m_s: 0.0 };
        let spec = SceneSpec { duration_s: 0.2, layout, ..SceneSpec::default() };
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

    /// The distant gates stay in view and are what fires: moving, they light up a small part
    /// of the array; standing still, the same scene gives only the pixel model's noise.
    #[test]
    fn distant_gates_fire_a_small_part_of_the_array_and_only_when_they_move() {
        let sensors = SensorsConfig::preset("davis346_realistic").unwrap();
        let spec = SceneSpec {
            duration_s: 0.5,
            camera_speed_m_s: 0.0,
            layout: Layout::DISTANT_GATES,
            ..SceneSpec::default()
        };
        let moving = emulate(&spec, &sensors).unwrap();
        let layout = Layout::DistantGates {
            camera_height_m: 3.0,
            camera_pitch_down_deg: 10.0,
            gate_depths_m: [10.0, 15.0, 20.0],
            gate_speed_m_s: 0.0,
        };
        let still = emulate(&SceneSpec { layout, ..spec }, &sensors).unwrap();
        assert!(
            moving.events > 20 * still.events.max(1),
            "moving {} vs still {}",
            moving.events,
            still.events
        );
        assert!((0.005..0.2).contains(&moving.active_fraction), "{}", moving.active_fraction);
        assert!((0.2..0.8).contains(&moving.on_fraction), "{}", moving.on_fraction);
        let fast = SceneSpec { duration_s: 10.0, layout: Layout::DISTANT_GATES, ..spec };
        assert!(emulate(&fast, &sensors).is_err(), "3 m/s for 10 s leaves the sweep range");
    }
}
