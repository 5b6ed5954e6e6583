//! Behaviour tests of the camera cores against the geometry and eq. (1).

mod bbox;
mod bg_staleness;
mod dvs_eq1;
mod edge_timing;
mod render_geometry;
mod suite_io;

use nalgebra::Vector3;

use super::config::SensorsConfig;
use super::scene::{Lighting, Scene, SceneGate};
use super::suite::{SensorOutputs, SensorSuite, SuiteStats};
use crate::vehicle::VehicleState;
use crate::world::geometry::Torus;
use crate::world::{GateConfig, World, WorldConfig};

/// A vehicle hovering level at `pos_ned`, facing north.
pub(super) fn hovering(pos_ned: Vector3<f64>) -> VehicleState {
    VehicleState { on_ground: false, ..VehicleState::at_rest(pos_ned) }
}

/// One upright ring facing the start line, no walls, the floor at down = 0.
pub(super) fn ring_scene(center_ned: Vector3<f64>) -> Scene {
    Scene {
        gates: vec![SceneGate {
            id: 0,
            torus: Torus {
                center_ned,
                axis_ned: Vector3::x_axis(),
                major_radius_m: 0.85,
                minor_radius_m: 0.05,
            },
            vel_ned: Vector3::zeros(),
        }],
        walls: vec![],
        floor_down_m: 0.0,
        floor_texture_seed: 11,
        lighting: Lighting::default(),
    }
}

/// The sensor suite (`cfg`, `seed`) in the default room with one gate 2 m ahead sliding at
/// 4 m/s, the vehicle hovering at 1.5 m (incremental renders) until step `drift_from`, then
/// drifting forward at 0.5 m/s (full renders): `steps + 1` steps 1 ms apart, `each` called
/// with the outputs of every one. Returns the suite's counters.
pub(super) fn room_flight(
    cfg: &SensorsConfig,
    seed: u64,
    steps: u32,
    drift_from: u32,
    mut each: impl FnMut(&SensorOutputs),
) -> SuiteStats {
    let mut w = World::new(&WorldConfig {
        gates: vec![GateConfig { speed_m_s: 4.0, ..GateConfig::at_depth(2.0) }],
        room: Some(Default::default()),
        walls: vec![],
        texture_seed: 4,
    })
    .expect("world");
    let mut suite = SensorSuite::new(cfg, seed).expect("suite");
    let mut out = SensorOutputs::default();
    let t_drift = drift_from as f64 * 1e-3;
    for k in 0..=steps {
        let t = k as f64 * 1e-3;
        w.advance_to(t);
        let mut st = hovering(Vector3::new((t - t_drift).max(0.0) * 0.5, 0.0, -1.5));
        if k >= drift_from {
            st.vel_ned = Vector3::new(0.5, 0.0, 0.0);
        }
        suite.step(t, &st, &w, &mut out);
        each(&out);
    }
    suite.stats()
}
