//! Contact with the flat floor at `down = 0`, resolved at velocity level after each free
//! step: the vehicle's reference point (its centre of mass) never goes below the floor, the
//! normal impulse is whatever stops the downward motion (perfectly inelastic, so nothing
//! tunnels or bounces), Coulomb friction removes horizontal and yaw motion up to μ times
//! that impulse, and feet that carry weight level the vehicle (roll and pitch rates are
//! held at zero and the tilt decays with `ground.level_time_constant_s`).
//!
//! Not modelled: tipping over a foot, bouncing, and sloped or raised ground.

use nalgebra::{Unit, UnitQuaternion, Vector3};

use super::VehicleState;
use crate::airframe::Airframe;

/// Floor constants derived once from the airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GroundConstants {
    mu: f64,
    tau_level: f64,
    foot_radius_m: f64,
    mass: f64,
    izz: f64,
}

impl GroundConstants {
    pub(crate) fn new(af: &Airframe) -> Self {
        Self {
            mu: af.ground.friction_coefficient,
            tau_level: af.ground.level_time_constant_s,
            foot_radius_m: af.body.arm_length_m,
            mass: af.body.mass_kg,
            izz: af.body.inertia_kg_m2[2],
        }
    }
}

/// Resolves contact after a free step of `dt_s`. Returns true when the vehicle touches the
/// floor (it is then `on_ground`).
pub(crate) fn resolve_floor(g: &GroundConstants, s: &mut VehicleState, dt_s: f64) -> bool {
    if s.pos_ned.z < 0.0 {
        return false;
    }
    s.pos_ned.z = 0.0;
    // Normal impulse per unit mass: stop any downward velocity, allow lifting off.
    let dv_n = s.vel_ned.z.max(0.0);
    s.vel_ned.z = s.vel_ned.z.min(0.0);
    if dv_n <= 0.0 {
        return true;
    }
    // Coulomb friction on the horizontal velocity, never reversing it.
    let dv_t_max = g.mu * dv_n;
    let speed_h = s.vel_ned.x.hypot(s.vel_ned.y);
    if speed_h <= dv_t_max {
        s.vel_ned.x = 0.0;
        s.vel_ned.y = 0.0;
    } else {
        let f = (speed_h - dv_t_max) / speed_h;
        s.vel_ned.x *= f;
        s.vel_ned.y *= f;
    }
    // Feet carry weight: roll and pitch rates stop, yaw rate meets friction at the feet.
    // Angular impulse of the feet's friction: at most μ·(m·Δv_n)·r_foot.
    let dw_yaw_max = g.mu * g.mass * dv_n * g.foot_radius_m / g.izz;
    let w_yaw = s.omega_frd.z;
    let w_yaw = if w_yaw.abs() <= dw_yaw_max { 0.0 } else { w_yaw - dw_yaw_max * w_yaw.signum() };
    s.omega_frd = Vector3::new(0.0, 0.0, w_yaw);
    // Level the attitude towards body-down = NED-down.
    let frac = 1.0 - (-dt_s / g.tau_level).exp();
    let body_down_ned = s.att_frd_to_ned.transform_vector(&Vector3::z());
    let down = Vector3::z();
    let level = UnitQuaternion::scaled_rotation_between(&body_down_ned, &down, frac).unwrap_or_else(|| {
        // Upside down: turn about north (any horizontal axis works).
        UnitQuaternion::from_axis_angle(&Unit::new_unchecked(Vector3::x()), frac * std::f64::consts::PI)
    });
    s.att_frd_to_ned = level * s.att_frd_to_ned;
    true
}
