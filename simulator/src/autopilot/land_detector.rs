//! Multicopter land detector in the manner of PX4's: ground contact → maybe landed →
//! landed, each stage held for a third of `LNDMC_TRIG_TIME`. Ground contact needs low
//! thrust, no vertical or horizontal movement and (until maybe-landed) a commanded descent
//! of at least 1.1·`LNDMC_Z_VEL_MAX` (0.275 m/s by default; `LNDMC_Z_VEL_MAX` held at or
//! below 0.8·`MPC_LAND_SPEED`); a descent setpoint alone never counts.
//!
//! It only uses what a real flight controller knows: the (here exact) velocity and body
//! rates, the collective thrust it commanded and whether it is trying to descend. It never
//! looks at the simulator's ground-contact flag. Reporting `TAKEOFF`/`LANDING` is the
//! autopilot's job (it knows the current manoeuvre); this module says landed or not.

use crate::vehicle::VehicleState;

use super::params::{Param, ParamTable};

/// `MAV_LANDED_STATE` as PX4 reports it in EXTENDED_SYS_STATE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LandedState {
    /// `MAV_LANDED_STATE_ON_GROUND` (1).
    OnGround,
    /// `MAV_LANDED_STATE_TAKEOFF` (3).
    Takeoff,
    /// `MAV_LANDED_STATE_IN_AIR` (2).
    InAir,
    /// `MAV_LANDED_STATE_LANDING` (4).
    Landing,
}

impl LandedState {
    /// The `MAV_LANDED_STATE` number.
    pub fn mav_landed_state(self) -> u8 {
        match self {
            LandedState::OnGround => 1,
            LandedState::InAir => 2,
            LandedState::Takeoff => 3,
            LandedState::Landing => 4,
        }
    }
}

/// What the controller did on the previous step, as the land detector needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlFeedback {
    /// Commanded collective thrust as a fraction of the maximum.
    pub thrust_frac: f64,
    /// Thrust fraction that hovers the vehicle.
    pub hover_thrust_frac: f64,
    /// `MPC_THR_MIN` as a fraction.
    pub min_thrust_frac: f64,
    /// The vertical velocity setpoint points down (NED, m/s), NaN if none.
    pub vel_sp_down_m_s: f64,
}

/// Condition that must hold for `hold_s` before it is reported (and drops at once).
#[derive(Debug, Clone, Copy, Default)]
struct Debounce {
    held_s: f64,
    on: bool,
}

impl Debounce {
    fn update(&mut self, condition: bool, dt_s: f64, hold_s: f64) -> bool {
        if condition {
            self.held_s += dt_s;
            if self.held_s >= hold_s {
                self.on = true;
            }
        } else {
            self.held_s = 0.0;
            self.on = false;
        }
        self.on
    }

    fn force(&mut self, on: bool) {
        self.on = on;
        self.held_s = 0.0;
    }
}

/// Landed-state estimator.
#[derive(Debug, Clone)]
pub struct LandDetector {
    ground_contact: Debounce,
    maybe_landed: Debounce,
    landed: Debounce,
}

impl Default for LandDetector {
    fn default() -> Self {
        let on = Debounce { held_s: 0.0, on: true };
        Self { ground_contact: on, maybe_landed: on, landed: on }
    }
}

impl LandDetector {
    /// Advance by `dt_s` with the current state and last control output.
    pub fn update(
        &mut self,
        dt_s: f64,
        armed: bool,
        state: &VehicleState,
        fb: &ControlFeedback,
        params: &ParamTable,
    ) {
        if !armed {
            // PX4: a disarmed multicopter is landed.
            self.ground_contact.force(true);
            self.maybe_landed.force(true);
            self.landed.force(true);
            return;
        }
        let stage_s = params.f(Param::LNDMC_TRIG_TIME) / 3.0;
        // As PX4's multicopter detector: "no vertical movement" is below LNDMC_Z_VEL_MAX
        // (2.5 times that once maybe landed, where the estimate is noisier), and a descent
        // is "commanded" from 1.1 times it on, so that the vehicle following the command
        // is moving, not in contact. Any descent above 1.1·LNDMC_Z_VEL_MAX lands; like
        // PX4, LNDMC_Z_VEL_MAX is held below the landing speed (at 0.8 of it), so that Land
        // mode lands whatever MPC_LAND_SPEED is.
        let land_speed = params.f(Param::MPC_LAND_SPEED);
        let z_vel_max = params.f(Param::LNDMC_Z_VEL_MAX).min(0.8 * land_speed);
        let descend_threshold = 1.1 * z_vel_max;
        let z_vel_limit = if self.maybe_landed.on { 2.5 * z_vel_max } else { z_vel_max };
        let vertical_movement = state.vel_ned.z.abs() > z_vel_limit;
        let horizontal_movement = state.vel_ned.xy().norm() > params.f(Param::LNDMC_XY_VEL_MAX);
        let rotating = state.omega_frd.norm() > params.f(Param::LNDMC_ROT_MAX).to_radians();
        let low_thrust =
            fb.thrust_frac <= fb.min_thrust_frac + (fb.hover_thrust_frac - fb.min_thrust_frac) * 0.3;
        let in_descend = fb.vel_sp_down_m_s >= descend_threshold;

        // Low thrust is always needed: a descent setpoint alone is no proof of contact (the
        // vehicle may simply be following it). Until maybe-landed the descent must also be
        // commanded, so that a light vehicle braking hard in the air is not taken as landed.
        let intends_ground = in_descend || self.maybe_landed.on || self.landed.on;
        let contact = low_thrust && intends_ground && !vertical_movement && !horizontal_movement;
        let contact = self.ground_contact.update(contact, dt_s, stage_s);
        let at_min_thrust = fb.thrust_frac <= fb.min_thrust_frac + 0.01;
        let maybe = contact && at_min_thrust && !rotating;
        let maybe = self.maybe_landed.update(maybe, dt_s, stage_s);
        self.landed.update(maybe, dt_s, stage_s);
    }

    /// The vehicle is on the ground.
    pub fn landed(&self) -> bool {
        self.landed.on
    }

    /// Landed conditions hold but not yet for long enough.
    pub fn maybe_landed(&self) -> bool {
        self.maybe_landed.on
    }

    /// The vehicle touches the ground (it may still be pushing on it).
    pub fn ground_contact(&self) -> bool {
        self.ground_contact.on
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn fb(thrust: f64, vz_sp: f64) -> ControlFeedback {
        ControlFeedback {
            thrust_frac: thrust,
            hover_thrust_frac: 0.2,
            min_thrust_frac: 0.12,
            vel_sp_down_m_s: vz_sp,
        }
    }

    #[test]
    fn starts_landed_and_takes_off_on_thrust() {
        let p = ParamTable::px4_defaults();
        let mut d = LandDetector::default();
        let s = VehicleState::at_rest(Vector3::zeros());
        assert!(d.landed());
        d.update(0.001, true, &s, &fb(0.12, f64::NAN), &p);
        assert!(d.landed());
        // Hover thrust: no longer landed, at once.
        d.update(0.001, true, &s, &fb(0.25, -1.0), &p);
        assert!(!d.landed() && !d.ground_contact());
    }

    #[test]
    fn touchdown_is_detected_after_the_trigger_time() {
        let p = ParamTable::px4_defaults();
        let mut d = LandDetector::default();
        let mut s = VehicleState::at_rest(Vector3::zeros());
        s.vel_ned.z = 0.7;
        d.update(0.001, true, &s, &fb(0.18, 0.7), &p);
        assert!(!d.landed());
        // Stopped on the ground while descending, thrust at minimum.
        s.vel_ned.z = 0.0;
        let mut t = 0.0;
        while !d.landed() && t < 5.0 {
            d.update(0.001, true, &s, &fb(0.12, 0.7), &p);
            t += 0.001;
        }
        assert!(d.landed());
        assert!((0.9..1.1).contains(&t), "landed after {t} s");
    }

    #[test]
    fn a_descent_setpoint_without_low_thrust_is_no_contact() {
        let p = ParamTable::px4_defaults();
        let mut d = LandDetector::default();
        let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, -3.0));
        s.on_ground = false;
        d.update(0.001, true, &s, &fb(0.3, -1.0), &p);
        assert!(!d.ground_contact());
        // Slowly sinking (below the vertical-movement threshold) at hover thrust while a
        // descent is commanded: still flying.
        s.vel_ned.z = 0.2;
        for _ in 0..3000 {
            d.update(0.001, true, &s, &fb(0.2, 0.7), &p);
            assert!(!d.ground_contact());
        }
        // Low thrust without a commanded descent (hard braking in the air): no contact.
        s.vel_ned.z = 0.0;
        for _ in 0..3000 {
            d.update(0.001, true, &s, &fb(0.12, 0.0), &p);
            assert!(!d.ground_contact());
        }
    }

    #[test]
    fn hovering_in_air_is_not_landed() {
        let p = ParamTable::px4_defaults();
        let mut d = LandDetector::default();
        let mut s = VehicleState::at_rest(Vector3::new(0.0, 0.0, -3.0));
        s.on_ground = false;
        for _ in 0..5000 {
            d.update(0.001, true, &s, &fb(0.2, 0.0), &p);
        }
        assert!(!d.landed() && !d.maybe_landed());
    }

    #[test]
    fn disarmed_is_landed() {
        let p = ParamTable::px4_defaults();
        let mut d = LandDetector::default();
        let s = VehicleState::at_rest(Vector3::zeros());
        d.update(0.001, true, &s, &fb(0.5, -1.0), &p);
        assert!(!d.landed());
        d.update(0.001, false, &s, &fb(0.0, f64::NAN), &p);
        assert!(d.landed());
    }
}
