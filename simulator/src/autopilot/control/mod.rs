//! The multicopter control cascade: trajectory setpoint → position/velocity control →
//! thrust vector → attitude control → body-rate control → mixer → motor commands.
//!
//! Every stage is a plain struct stepped with `dt`; gains and limits are read from the
//! parameter table on every step, so parameter changes take effect immediately. What to
//! fly (the setpoint) is decided by the flight modes, not here.

pub mod attitude;
pub mod mixer;
pub mod position;
pub mod rate;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::airframe::{Airframe, GRAVITY_M_S2};
use crate::vehicle::{MotorCommand, VehicleState};

use super::params::{Param, ParamTable};
use attitude::AttitudeGains;
use mixer::Mixer;
use position::{PositionControl, PositionGains, PositionLimits};
use rate::{RateControl, RateGains};

/// What the flight modes ask the controllers to fly, in local NED, SI units. As in PX4's
/// `trajectory_setpoint`, a NaN component means "not controlled on this axis": a NaN
/// position leaves the axis to the velocity (then `vel_ned` is the command, otherwise a
/// feed-forward), a NaN velocity as well leaves it to the acceleration feed-forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySetpoint {
    pub pos_ned: Vector3<f64>,
    pub vel_ned: Vector3<f64>,
    pub acc_ned: Vector3<f64>,
    pub yaw_rad: f64,
    pub yaw_rate_rad_s: f64,
}

impl TrajectorySetpoint {
    /// Hold `pos_ned` at heading `yaw_rad`.
    pub fn hold(pos_ned: Vector3<f64>, yaw_rad: f64) -> Self {
        Self { pos_ned, vel_ned: Vector3::zeros(), acc_ned: Vector3::zeros(), yaw_rad, yaw_rate_rad_s: 0.0 }
    }
}

/// An offboard attitude or body-rate target (PX4's `SET_ATTITUDE_TARGET`): the position and
/// velocity loops are bypassed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeTarget {
    /// Attitude to hold, body FRD to NED; `None`: fly `rates_frd`.
    pub att_frd_to_ned: Option<UnitQuaternion<f64>>,
    /// Body rates, FRD, rad/s: the setpoint without an attitude; with one, its yaw rate is
    /// the yaw-rate feed-forward.
    pub rates_frd: Vector3<f64>,
    /// Collective thrust as a fraction of the maximum, 0..=1 (held within `MPC_THR_MIN` and
    /// `MPC_THR_MAX`).
    pub thrust_frac: f64,
}

/// The attitude loop's gains and rate limits from the parameters.
fn attitude_gains(params: &ParamTable) -> AttitudeGains {
    AttitudeGains {
        p: Vector3::new(params.f(Param::MC_ROLL_P), params.f(Param::MC_PITCH_P), params.f(Param::MC_YAW_P)),
        yaw_weight: params.f(Param::MC_YAW_WEIGHT),
        rate_max: Vector3::new(
            params.f(Param::MC_ROLLRATE_MAX),
            params.f(Param::MC_PITCHRATE_MAX),
            params.f(Param::MC_YAWRATE_MAX),
        )
        .map(f64::to_radians),
    }
}

/// How the current flight mode wants the limits applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlFlags {
    /// Auto mode: the cruise speed (or the trajectory's own, if faster) and the auto descent
    /// rate apply.
    pub auto_mode: bool,
    /// The auto mode's cruise speed if not `MPC_XY_CRUISE` (a reposition's own speed), m/s.
    pub cruise_m_s: Option<f64>,
    /// The land detector sees ground contact.
    pub ground_contact: bool,
    /// Command minimum thrust (touch-down in progress).
    pub min_thrust: bool,
    /// Extra climb-rate limit (takeoff ramp), m/s; infinite when none.
    pub vel_up_limit_m_s: f64,
}

impl Default for ControlFlags {
    fn default() -> Self {
        Self {
            auto_mode: false,
            cruise_m_s: None,
            ground_contact: false,
            min_thrust: false,
            vel_up_limit_m_s: f64::INFINITY,
        }
    }
}

/// One step's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    pub command: MotorCommand,
    /// Commanded collective thrust as a fraction of the maximum.
    pub thrust_frac: f64,
    /// Velocity setpoint after the position loop and limits, NED, m/s (NaN per free axis).
    pub vel_sp_ned: Vector3<f64>,
}

/// The whole cascade for one airframe.
#[derive(Debug, Clone)]
pub struct Controller {
    mass_kg: f64,
    inertia: Matrix3<f64>,
    mixer: Mixer,
    rate_gains: RateGains,
    position: PositionControl,
    rate: RateControl,
    saturated: [i8; 3],
}

impl Controller {
    pub fn new(af: &Airframe) -> Self {
        Self {
            mass_kg: af.mass_kg(),
            inertia: af.inertia_frd(),
            mixer: Mixer::new(af),
            rate_gains: RateGains::default(),
            position: PositionControl::default(),
            rate: RateControl::default(),
            saturated: [0; 3],
        }
    }

    /// Thrust fraction that holds hover.
    pub fn hover_thrust_frac(&self) -> f64 {
        self.mass_kg * GRAVITY_M_S2 / self.mixer.max_collective_n()
    }

    /// The body-rate gains (tunable; not PX4 parameters, see [`rate`]).
    pub fn rate_gains_mut(&mut self) -> &mut RateGains {
        &mut self.rate_gains
    }

    /// The velocity integrator, m/s² (diagnostics).
    pub fn position_integrator(&self) -> Vector3<f64> {
        self.position.integrator()
    }

    /// Reset all integrators and return motors-off (disarmed).
    pub fn stop(&mut self) -> MotorCommand {
        self.reset();
        MotorCommand([0.0; 4])
    }

    /// Reset all integrators and return idle (armed on the ground).
    pub fn idle(&mut self) -> MotorCommand {
        self.reset();
        self.mixer.idle()
    }

    fn reset(&mut self) {
        self.position.reset();
        self.rate.reset();
        self.saturated = [0; 3];
    }

    /// One full cascade step.
    pub fn update(
        &mut self,
        dt_s: f64,
        state: &VehicleState,
        sp: &TrajectorySetpoint,
        params: &ParamTable,
        flags: ControlFlags,
    ) -> ControlOutput {
        let max_col = self.mixer.max_collective_n();
        // The auto modes fly at most at the cruise speed, or at their trajectory's own speed
        // where that is faster (a stop from a faster flight follows its braking profile).
        let vel_max = params.f(Param::MPC_XY_VEL_MAX);
        let vel_xy_max = if flags.auto_mode {
            let ff = sp.vel_ned.xy().norm();
            let cruise = flags.cruise_m_s.unwrap_or_else(|| params.f(Param::MPC_XY_CRUISE));
            cruise.max(if ff.is_finite() { ff } else { 0.0 }).min(vel_max)
        } else {
            vel_max
        };
        let vel_dn_max = if flags.auto_mode {
            params.f(Param::MPC_Z_V_AUTO_DN).min(params.f(Param::MPC_Z_VEL_MAX_DN))
        } else {
            params.f(Param::MPC_Z_VEL_MAX_DN)
        };
        let thr_min = params.f(Param::MPC_THR_MIN) * max_col;
        let thr_max = params.f(Param::MPC_THR_MAX) * max_col;
        let lim = PositionLimits {
            vel_xy_max_m_s: vel_xy_max,
            vel_up_max_m_s: params.f(Param::MPC_Z_VEL_MAX_UP).min(flags.vel_up_limit_m_s),
            vel_down_max_m_s: vel_dn_max,
            tilt_max_rad: params.f(Param::MPC_TILTMAX_AIR).to_radians(),
            thrust_min_n: thr_min,
            thrust_max_n: if flags.min_thrust { thr_min } else { thr_max.max(thr_min) },
            ground_contact: flags.ground_contact,
        };
        let gains = PositionGains {
            pos_xy_p: params.f(Param::MPC_XY_P),
            pos_z_p: params.f(Param::MPC_Z_P),
            vel_xy_p: params.f(Param::MPC_XY_VEL_P_ACC),
            vel_xy_i: params.f(Param::MPC_XY_VEL_I_ACC),
            vel_xy_d: params.f(Param::MPC_XY_VEL_D_ACC),
            vel_z_p: params.f(Param::MPC_Z_VEL_P_ACC),
            vel_z_i: params.f(Param::MPC_Z_VEL_I_ACC),
            vel_z_d: params.f(Param::MPC_Z_VEL_D_ACC),
        };
        // Acceleration as an accelerometer and the attitude give it.
        let acc_ned = state.att_frd_to_ned.transform_vector(&state.specific_force_frd)
            + Vector3::new(0.0, 0.0, GRAVITY_M_S2);
        let thrust = self.position.update(
            dt_s,
            &state.pos_ned,
            &state.vel_ned,
            &acc_ned,
            sp,
            &gains,
            &lim,
            self.mass_kg,
        );

        let q = state.att_frd_to_ned;
        let yaw_sp = if sp.yaw_rad.is_finite() { sp.yaw_rad } else { attitude::yaw_of(&q) };
        let collective = thrust.thrust_ned_n.norm();
        let body_z = if collective > 1e-9 { -thrust.thrust_ned_n / collective } else { Vector3::z() };
        let q_sp = attitude::attitude_from_body_z(&body_z, yaw_sp);
        let yaw_rate_ff = if sp.yaw_rate_rad_s.is_finite() { sp.yaw_rate_rad_s } else { 0.0 };
        let rate_sp = attitude::rate_setpoint(&q, &q_sp, yaw_rate_ff, &attitude_gains(params));
        let (command, collective) = self.rates_to_motors(dt_s, state, &rate_sp, collective);
        ControlOutput { command, thrust_frac: collective / max_col, vel_sp_ned: thrust.vel_sp_ned }
    }

    /// One step of the attitude and rate loops for an offboard [`AttitudeTarget`], bypassing
    /// the position and velocity loops (whose integrator is reset: it would hold a stale
    /// value when they take over again).
    pub fn update_attitude(
        &mut self,
        dt_s: f64,
        state: &VehicleState,
        target: &AttitudeTarget,
        params: &ParamTable,
    ) -> ControlOutput {
        self.position.reset();
        let max_col = self.mixer.max_collective_n();
        let thr_min = params.f(Param::MPC_THR_MIN);
        let thr_max = params.f(Param::MPC_THR_MAX).max(thr_min);
        let collective = target.thrust_frac.clamp(thr_min, thr_max) * max_col;
        let rates = target.rates_frd.map(|r| if r.is_finite() { r } else { 0.0 });
        let rate_sp = match target.att_frd_to_ned {
            Some(q_sp) => {
                attitude::rate_setpoint(&state.att_frd_to_ned, &q_sp, rates.z, &attitude_gains(params))
            }
            None => rates,
        };
        let (command, collective) = self.rates_to_motors(dt_s, state, &rate_sp, collective);
        ControlOutput { command, thrust_frac: collective / max_col, vel_sp_ned: Vector3::repeat(f64::NAN) }
    }

    /// The rate loop and the mixer: motor commands and the collective thrust (N) they carry.
    fn rates_to_motors(
        &mut self,
        dt_s: f64,
        state: &VehicleState,
        rate_sp: &Vector3<f64>,
        collective: f64,
    ) -> (MotorCommand, f64) {
        let torque = self.rate.update(
            dt_s,
            &state.omega_frd,
            rate_sp,
            &self.inertia,
            &self.rate_gains,
            &self.saturated,
        );
        let (collective, torque) = if collective.is_finite() && torque.iter().all(|c| c.is_finite()) {
            (collective, torque)
        } else {
            // Never pass NaN on: reset and fall back to a level hover demand.
            self.reset();
            (self.mass_kg * GRAVITY_M_S2, Vector3::zeros())
        };
        let out = self.mixer.mix(collective, &torque);
        self.saturated = out.saturated;
        (out.command, collective)
    }
}
