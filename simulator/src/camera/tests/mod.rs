//! Behaviour tests of the camera cores against the geometry and eq. (1).

mod dvs_eq1;
mod render_geometry;
mod suite_io;

use nalgebra::Vector3;

use super::scene::{Lighting, Scene, SceneGate};
use crate::vehicle::VehicleState;
use crate::world::geometry::Torus;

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
