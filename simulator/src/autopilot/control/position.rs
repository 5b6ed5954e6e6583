//! Position and velocity control, as PX4's multicopter `PositionControl`: position P →
//! velocity PID with acceleration feed-forward → acceleration setpoint → thrust vector,
//! with velocity, tilt and thrust limits and anti-windup.
//!
//! As in PX4, the horizontal acceleration is limited only by the tilt (and thrust) limit:
//! acceleration limits such as `MPC_ACC_HOR` belong to whoever plans the setpoint (the
//! flight modes' trajectory), and an offboard setpoint is flown as hard as the tilt allows.
//!
//! Inputs and outputs are SI and NED; the output is the thrust *force* vector the rotors
//! should produce (N, NED), which the attitude controller turns into an attitude.

use nalgebra::{Vector2, Vector3};

use crate::airframe::GRAVITY_M_S2;

use super::TrajectorySetpoint;

/// Gains, in PX4's `MPC_*` units (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionGains {
    pub pos_xy_p: f64,
    pub pos_z_p: f64,
    pub vel_xy_p: f64,
    pub vel_xy_i: f64,
    pub vel_xy_d: f64,
    pub vel_z_p: f64,
    pub vel_z_i: f64,
    pub vel_z_d: f64,
}

/// Limits that apply to one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionLimits {
    pub vel_xy_max_m_s: f64,
    pub vel_up_max_m_s: f64,
    pub vel_down_max_m_s: f64,
    pub tilt_max_rad: f64,
    pub thrust_min_n: f64,
    pub thrust_max_n: f64,
    /// Touching the ground: no horizontal thrust, no upward integrator wind-up.
    pub ground_contact: bool,
}

/// Output of one position-control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrustSetpoint {
    /// Thrust force the rotors must produce, NED, N (points mostly up, i.e. negative z).
    pub thrust_ned_n: Vector3<f64>,
    /// Velocity setpoint actually used (after the position loop and limits), NED, m/s.
    pub vel_sp_ned: Vector3<f64>,
}

/// Position/velocity controller state (the velocity integrator, in m/s²).
#[derive(Debug, Clone, Default)]
pub struct PositionControl {
    vel_int_ned: Vector3<f64>,
}

impl PositionControl {
    /// Forget the integrator (on the ground, on disarm).
    pub fn reset(&mut self) {
        self.vel_int_ned = Vector3::zeros();
    }

    /// The velocity integrator, m/s² (for tests and diagnostics).
    pub fn integrator(&self) -> Vector3<f64> {
        self.vel_int_ned
    }

    /// One step. `acc_ned` is the measured acceleration (for the D term), `mass_kg` the
    /// vehicle mass.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        dt_s: f64,
        pos_ned: &Vector3<f64>,
        vel_ned: &Vector3<f64>,
        acc_ned: &Vector3<f64>,
        sp: &TrajectorySetpoint,
        gains: &PositionGains,
        lim: &PositionLimits,
        mass_kg: f64,
    ) -> ThrustSetpoint {
        // Position loop, per axis; a NaN position leaves the axis to the velocity setpoint.
        let kp = [gains.pos_xy_p, gains.pos_xy_p, gains.pos_z_p];
        let mut vel_sp = Vector3::zeros();
        for i in 0..3 {
            let ff = sp.vel_ned[i];
            vel_sp[i] = if sp.pos_ned[i].is_finite() {
                kp[i] * (sp.pos_ned[i] - pos_ned[i]) + if ff.is_finite() { ff } else { 0.0 }
            } else {
                ff
            };
        }
        // Velocity limits (a NaN axis stays NaN: acceleration-only control).
        let xy = Vector2::new(vel_sp.x, vel_sp.y);
        if xy.iter().all(|c| c.is_finite()) && xy.norm() > lim.vel_xy_max_m_s {
            let s = lim.vel_xy_max_m_s / xy.norm();
            vel_sp.x *= s;
            vel_sp.y *= s;
        }
        if vel_sp.z.is_finite() {
            vel_sp.z = vel_sp.z.clamp(-lim.vel_up_max_m_s, lim.vel_down_max_m_s);
        }

        // Velocity PID with acceleration feed-forward; axes without a velocity setpoint
        // only take the feed-forward and freeze their integrator.
        let kvp = [gains.vel_xy_p, gains.vel_xy_p, gains.vel_z_p];
        let kvd = [gains.vel_xy_d, gains.vel_xy_d, gains.vel_z_d];
        let mut vel_err = Vector3::zeros();
        let mut acc_sp = Vector3::zeros();
        for i in 0..3 {
            let ff = if sp.acc_ned[i].is_finite() { sp.acc_ned[i] } else { 0.0 };
            if vel_sp[i].is_finite() {
                vel_err[i] = vel_sp[i] - vel_ned[i];
                acc_sp[i] = ff + kvp[i] * vel_err[i] + self.vel_int_ned[i] - kvd[i] * acc_ned[i];
            } else {
                acc_sp[i] = ff;
            }
        }
        if lim.ground_contact {
            acc_sp.x = 0.0;
            acc_sp.y = 0.0;
            vel_err.x = 0.0;
            vel_err.y = 0.0;
        }
        // Thrust direction from the horizontal demand and gravity (decoupled from the
        // vertical demand, as PX4), tilt-limited; magnitude from the vertical demand.
        let mut body_z = Vector3::new(-acc_sp.x, -acc_sp.y, GRAVITY_M_S2).normalize();
        let cos_max = lim.tilt_max_rad.cos();
        if body_z.z < cos_max {
            let h = Vector2::new(body_z.x, body_z.y);
            let sin_max = lim.tilt_max_rad.sin();
            let hn = h.norm().max(1e-12);
            body_z = Vector3::new(h.x / hn * sin_max, h.y / hn * sin_max, cos_max);
        }
        let thrust_up_n = mass_kg * (GRAVITY_M_S2 - acc_sp.z);
        let collective = (thrust_up_n / body_z.z).max(lim.thrust_min_n);
        let mut thrust = -body_z * collective;
        // Vertical priority: saturate the vertical part, give the rest to horizontal.
        thrust.z = thrust.z.max(-lim.thrust_max_n);
        let xy_max = (lim.thrust_max_n.powi(2) - thrust.z.powi(2)).max(0.0).sqrt();
        let xy_n = Vector2::new(thrust.x, thrust.y).norm();
        if xy_n > xy_max {
            let s = xy_max / xy_n;
            thrust.x *= s;
            thrust.y *= s;
        }

        // Anti-windup, horizontal (PX4's tracking form): remove from the error what the
        // tilt- and thrust-limited thrust cannot deliver.
        let arw_gain = 2.0 / gains.vel_xy_p.max(1e-6);
        let acc_produced = Vector2::new(thrust.x, thrust.y) / mass_kg;
        let acc_wanted = Vector2::new(acc_sp.x, acc_sp.y);
        let unreached = if acc_wanted.norm_squared() > acc_produced.norm_squared() {
            acc_wanted - acc_produced
        } else {
            Vector2::zeros()
        };
        let err_xy = Vector2::new(vel_err.x, vel_err.y) - unreached * arw_gain;
        // Anti-windup, vertical: stop integrating into a thrust limit.
        let at_min = -thrust.z <= lim.thrust_min_n * body_z.z + 1e-9;
        let at_max = -thrust.z >= lim.thrust_max_n - 1e-9;
        let mut err_z = vel_err.z;
        if (at_min && err_z > 0.0) || (at_max && err_z < 0.0) || (lim.ground_contact && err_z < 0.0) {
            err_z = 0.0;
        }
        let err = Vector3::new(err_xy.x, err_xy.y, err_z);
        let ki = [gains.vel_xy_i, gains.vel_xy_i, gains.vel_z_i];
        for i in 0..3 {
            if vel_sp[i].is_finite() {
                self.vel_int_ned[i] += ki[i] * err[i] * dt_s;
            }
        }
        // Keep the vertical integrator within what gravity compensation could ever need.
        self.vel_int_ned.z = self.vel_int_ned.z.clamp(-GRAVITY_M_S2, GRAVITY_M_S2);
        // Horizontally, within what the tilt limit can deliver in level flight.
        let xy_int_max = GRAVITY_M_S2 * lim.tilt_max_rad.min(89f64.to_radians()).tan();
        let xy_int = Vector2::new(self.vel_int_ned.x, self.vel_int_ned.y);
        if xy_int.norm() > xy_int_max {
            let s = xy_int_max / xy_int.norm();
            self.vel_int_ned.x *= s;
            self.vel_int_ned.y *= s;
        }

        ThrustSetpoint { thrust_ned_n: thrust, vel_sp_ned: vel_sp }
    }
}
