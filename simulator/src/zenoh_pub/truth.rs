//! Builds the ground-truth message (evaluation only): vehicle pose and velocity, every gate's
//! pose and velocity, and each gate's bounding box in DVS pixels, projected from the ring's
//! geometry and clipped to the image by [`crate::camera::gate_bbox_px`].
//!
//! The message is reused between calls (its gate list keeps its allocation).

use nalgebra::Vector3;
use neuronav_protocol::monitor::{GateTruth, Truth, VehicleTruth};

use crate::camera::{CameraModel, gate_bbox_px};
use crate::vehicle::VehicleState;
use crate::world::Gate;

fn arr3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Refills `out` with the truth at `t_us`.
pub fn fill_truth(
    out: &mut Truth,
    t_us: u64,
    state: &VehicleState,
    gates: &[Gate],
    energy_j: f64,
    dvs: &CameraModel,
) {
    let q = state.att_frd_to_ned.quaternion();
    out.t_us = t_us;
    out.vehicle = VehicleTruth {
        pos_ned_m: arr3(&state.pos_ned),
        vel_ned_m_s: arr3(&state.vel_ned),
        q_frd_to_ned_wxyz: [q.w, q.i, q.j, q.k],
        omega_frd_rad_s: arr3(&state.omega_frd),
    };
    out.energy_j = energy_j;
    let pose = dvs.pose_in_world(state);
    out.gates.clear();
    out.gates.extend(gates.iter().map(|g| GateTruth {
        id: g.id,
        center_ned_m: arr3(&g.center_ned),
        vel_ned_m_s: arr3(&g.vel_ned),
        axis_ned: arr3(&g.axis_ned),
        major_radius_m: g.major_radius_m,
        minor_radius_m: g.minor_radius_m,
        bbox_px: gate_bbox_px(dvs, &pose, &g.torus()),
    }));
}

/// An empty truth message to be filled by [`fill_truth`].
pub fn empty_truth() -> Truth {
    Truth {
        t_us: 0,
        vehicle: VehicleTruth {
            pos_ned_m: [0.0; 3],
            vel_ned_m_s: [0.0; 3],
            q_frd_to_ned_wxyz: [1.0, 0.0, 0.0, 0.0],
            omega_frd_rad_s: [0.0; 3],
        },
        gates: Vec::new(),
        energy_j: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Unit;

    use super::*;

    fn gate_ahead(north_m: f64, east_m: f64) -> Gate {
        Gate {
            id: 7,
            center_ned: Vector3::new(north_m, east_m, -1.5),
            vel_ned: Vector3::new(0.0, 4.0, 0.0),
            axis_ned: Unit::new_normalize(Vector3::x()),
            major_radius_m: 0.85,
            minor_radius_m: 0.05,
        }
    }

    fn camera_at_gate_height() -> VehicleState {
        VehicleState::at_rest(Vector3::new(0.0, 0.0, -1.5))
    }

    #[test]
    fn a_gate_straight_ahead_is_centred_with_the_pinhole_size() {
        let cam = CameraModel::davis346();
        let s = camera_at_gate_height();
        let g = gate_ahead(4.0, 0.0);
        let b = gate_bbox_px(&cam, &cam.pose_in_world(&s), &g.torus()).unwrap();
        let c = b.center();
        assert!((c[0] - cam.intrinsics.cx).abs() < 0.5 && (c[1] - cam.intrinsics.cy).abs() < 0.5, "{b:?}");
        // Outer radius 0.9 m at 4 m: half-width fx · 0.9 / 4 (the tube's near side is a
        // little closer, so the box is at most a few tenths of a pixel larger).
        let half = cam.intrinsics.fx * 0.9 / 4.0;
        let w = (b.x_max - b.x_min) / 2.0;
        assert!((w - half).abs() < 0.6, "half width {w} vs {half}");
        assert!(((b.y_max - b.y_min) / 2.0 - half).abs() < 0.6);
    }

    #[test]
    fn boxes_are_clipped_and_gates_out_of_view_have_none() {
        let cam = CameraModel::davis346();
        let s = camera_at_gate_height();
        let pose = cam.pose_in_world(&s);
        // Half out to the right (east = right for a north-facing camera).
        let b = gate_bbox_px(&cam, &pose, &gate_ahead(3.0, 2.0).torus()).unwrap();
        assert_eq!(b.x_max, 346.0);
        assert!(b.x_min > 173.0 && b.y_min >= 0.0 && b.y_max <= 260.0, "{b:?}");
        // Behind, and far to the side.
        assert_eq!(gate_bbox_px(&cam, &pose, &gate_ahead(-3.0, 0.0).torus()), None);
        assert_eq!(gate_bbox_px(&cam, &pose, &gate_ahead(2.0, 30.0).torus()), None);
    }

    #[test]
    fn truth_carries_vehicle_and_gates() {
        let cam = CameraModel::davis346();
        let mut s = camera_at_gate_height();
        s.vel_ned = Vector3::new(1.0, 2.0, 3.0);
        let mut t = empty_truth();
        fill_truth(&mut t, 42, &s, &[gate_ahead(4.0, 0.0), gate_ahead(-4.0, 0.0)], 12.5, &cam);
        assert_eq!((t.t_us, t.energy_j, t.gates.len()), (42, 12.5, 2));
        assert_eq!(t.vehicle.vel_ned_m_s, [1.0, 2.0, 3.0]);
        assert_eq!(t.vehicle.q_frd_to_ned_wxyz, [1.0, 0.0, 0.0, 0.0]);
        assert!(t.gates[0].bbox_px.is_some() && t.gates[1].bbox_px.is_none());
        fill_truth(&mut t, 43, &s, &[gate_ahead(4.0, 0.0)], 12.5, &cam);
        assert_eq!(t.gates.len(), 1);
    }
}
