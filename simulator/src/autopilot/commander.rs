//! The commander: commands and their answers, prearm checks, which modes may be entered,
//! and the arming state with PX4's automatic disarms (`COM_DISARM_PRFLT` when armed without
//! taking off, `COM_DISARM_LAND` after landing).
//!
//! This module holds rules, not flight: what each mode flies lives in [`super::modes`].

use nalgebra::Vector3;
use neuronav_protocol::px4::Px4Mode;

use crate::vehicle::VehicleState;

use super::failsafe::BatteryWarning;
use super::params::{Param, ParamTable};

/// A command to the autopilot (what COMMAND_LONG / SET_MODE carry, in SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutopilotCommand {
    /// `MAV_CMD_COMPONENT_ARM_DISARM` p1 = 1; `force` = p2 21196 (skips prearm checks).
    Arm { force: bool },
    /// `MAV_CMD_COMPONENT_ARM_DISARM` p1 = 0; `force` allows disarming in the air.
    Disarm { force: bool },
    /// `MAV_CMD_NAV_TAKEOFF`: climb to `altitude_m` above home (`None` or NaN:
    /// `MIS_TAKEOFF_ALT`; lower values are raised to `MIS_TAKEOFF_ALT`, as PX4).
    Takeoff { altitude_m: Option<f64> },
    /// `MAV_CMD_NAV_LAND` where the vehicle is.
    Land,
    /// `MAV_CMD_NAV_RETURN_TO_LAUNCH`.
    ReturnToLaunch,
    /// `MAV_CMD_DO_SET_MODE` / `SET_MODE`.
    SetMode(Px4Mode),
    /// `MAV_CMD_DO_FLIGHTTERMINATION`: p1 > 0.5 terminates the flight (motors off, latched);
    /// p1 ≤ 0.5 clears a termination, as PX4.
    FlightTermination { terminate: bool },
    /// `MAV_CMD_DO_REPOSITION`: fly to `target_ned` (NaN components: where the vehicle
    /// stops) at `speed_m_s` (default `MPC_XY_CRUISE`), facing `yaw_rad` (default: as now),
    /// and hold there (Hold mode, as PX4's).
    Reposition { target_ned: Vector3<f64>, yaw_rad: Option<f64>, speed_m_s: Option<f64> },
}

/// The answer to a command; maps to `MAV_RESULT`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CommandOutcome {
    Accepted,
    TemporarilyRejected(String),
    Denied(String),
    Unsupported,
    Failed(String),
}

impl CommandOutcome {
    /// `MAV_RESULT` value (0 accepted, 1 temporarily rejected, 2 denied, 3 unsupported,
    /// 4 failed).
    pub fn mav_result(&self) -> u8 {
        match self {
            CommandOutcome::Accepted => 0,
            CommandOutcome::TemporarilyRejected(_) => 1,
            CommandOutcome::Denied(_) => 2,
            CommandOutcome::Unsupported => 3,
            CommandOutcome::Failed(_) => 4,
        }
    }

    /// True for [`CommandOutcome::Accepted`].
    pub fn is_accepted(&self) -> bool {
        matches!(self, CommandOutcome::Accepted)
    }
}

/// Largest tilt at which arming is allowed, degrees.
pub const MAX_ARM_TILT_DEG: f64 = 30.0;
/// Largest speed at which arming is allowed (the vehicle must be still), m/s.
pub const MAX_ARM_SPEED_M_S: f64 = 0.5;
/// Largest body rate at which arming is allowed, rad/s.
pub const MAX_ARM_RATE_RAD_S: f64 = 0.5;

/// Why the vehicle may not arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PrearmFailure {
    /// The state estimate holds NaN or infinity.
    EstimateInvalid,
    /// Tilted more than [`MAX_ARM_TILT_DEG`].
    NotLevel,
    /// Moving or rotating.
    Moving,
    /// The current mode does not allow arming (Land, Return, manual modes, Position: there is
    /// no manual control input).
    ModeNotArmable,
    /// OFFBOARD without a live setpoint stream.
    NoOffboardSignal,
    /// Battery below `BAT_CRIT_THR`.
    BatteryLow,
    /// Flight termination happened; a restart or `MAV_CMD_DO_FLIGHTTERMINATION` p1 = 0
    /// clears it.
    FlightTerminated,
}

impl PrearmFailure {
    /// The message PX4-style ground stations show.
    pub fn as_str(self) -> &'static str {
        match self {
            PrearmFailure::EstimateInvalid => "Preflight Fail: position estimate invalid",
            PrearmFailure::NotLevel => "Preflight Fail: vehicle not level",
            PrearmFailure::Moving => "Preflight Fail: vehicle moving",
            PrearmFailure::ModeNotArmable => "Arming denied: not possible in this flight mode",
            PrearmFailure::NoOffboardSignal => "Arming denied: no offboard setpoint stream",
            PrearmFailure::BatteryLow => "Preflight Fail: battery level below critical",
            PrearmFailure::FlightTerminated => {
                "Flight terminated: clear it (DO_FLIGHTTERMINATION 0) or restart to fly again"
            }
        }
    }
}

impl std::fmt::Display for PrearmFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Run the prearm checks for arming in `mode`.
pub fn prearm_check(
    state: &VehicleState,
    mode: Px4Mode,
    offboard_ok: bool,
    battery: BatteryWarning,
) -> Result<(), PrearmFailure> {
    let q = state.att_frd_to_ned.quaternion();
    let finite = state.pos_ned.iter().all(|c| c.is_finite())
        && state.vel_ned.iter().all(|c| c.is_finite())
        && state.omega_frd.iter().all(|c| c.is_finite())
        && q.coords.iter().all(|c| c.is_finite());
    if !finite {
        return Err(PrearmFailure::EstimateInvalid);
    }
    let body_z = state.att_frd_to_ned.transform_vector(&Vector3::z());
    if body_z.z < MAX_ARM_TILT_DEG.to_radians().cos() {
        return Err(PrearmFailure::NotLevel);
    }
    if state.vel_ned.norm() > MAX_ARM_SPEED_M_S || state.omega_frd.norm() > MAX_ARM_RATE_RAD_S {
        return Err(PrearmFailure::Moving);
    }
    if battery >= BatteryWarning::Critical {
        return Err(PrearmFailure::BatteryLow);
    }
    match mode {
        Px4Mode::AutoLand | Px4Mode::AutoRtl | Px4Mode::AutoReady | Px4Mode::AutoMission => {
            Err(PrearmFailure::ModeNotArmable)
        }
        Px4Mode::Manual | Px4Mode::Stabilized | Px4Mode::Acro | Px4Mode::Altctl | Px4Mode::Posctl => {
            Err(PrearmFailure::ModeNotArmable)
        }
        Px4Mode::Offboard if !offboard_ok => Err(PrearmFailure::NoOffboardSignal),
        _ => Ok(()),
    }
}

/// Whether a mode may be selected now. `Err` carries the refusal, as PX4 gives it
/// (`MAV_RESULT_TEMPORARILY_REJECTED` for every refused mode change).
pub fn mode_selectable(mode: Px4Mode, offboard_established: bool) -> Result<(), CommandOutcome> {
    let reject = |why: &str| Err(CommandOutcome::TemporarilyRejected(why.to_owned()));
    match mode {
        Px4Mode::AutoLoiter | Px4Mode::AutoTakeoff | Px4Mode::AutoLand | Px4Mode::AutoRtl => Ok(()),
        Px4Mode::Offboard if offboard_established => Ok(()),
        Px4Mode::Offboard => reject(
            "Switching to OFFBOARD is currently not available: stream setpoints (> 2 Hz) for at least 1 s first",
        ),
        Px4Mode::AutoMission => reject("Switching to AUTO.MISSION is not available: no valid mission"),
        Px4Mode::AutoReady => reject("AUTO.READY cannot be selected"),
        Px4Mode::Manual | Px4Mode::Stabilized | Px4Mode::Acro | Px4Mode::Altctl | Px4Mode::Posctl => {
            reject("Switching to a manual mode is not available: no manual control input")
        }
    }
}

/// Arming state and the automatic disarm timers.
#[derive(Debug, Clone, Default)]
pub struct ArmingState {
    armed: bool,
    armed_at_s: f64,
    taken_off: bool,
    landed_since_s: Option<f64>,
}

/// Why the vehicle disarmed itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AutoDisarm {
    /// Armed but never took off within `COM_DISARM_PRFLT`.
    Preflight,
    /// Landed for `COM_DISARM_LAND`.
    Landed,
}

impl ArmingState {
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// Time of arming.
    pub fn armed_at_s(&self) -> f64 {
        self.armed_at_s
    }

    /// True once the vehicle left the ground since arming.
    pub fn taken_off(&self) -> bool {
        self.taken_off
    }

    pub fn arm(&mut self, t_s: f64) {
        *self = Self { armed: true, armed_at_s: t_s, taken_off: false, landed_since_s: None };
    }

    pub fn disarm(&mut self) {
        self.armed = false;
        self.landed_since_s = None;
    }

    /// Track the land detector; returns an automatic disarm when one is due.
    pub fn update(&mut self, t_s: f64, landed: bool, params: &ParamTable) -> Option<AutoDisarm> {
        if !self.armed {
            return None;
        }
        if !landed {
            self.taken_off = true;
            self.landed_since_s = None;
            return None;
        }
        if !self.taken_off {
            let limit = params.f(Param::COM_DISARM_PRFLT);
            return (limit > 0.0 && t_s - self.armed_at_s > limit).then_some(AutoDisarm::Preflight);
        }
        let since = *self.landed_since_s.get_or_insert(t_s);
        let limit = params.f(Param::COM_DISARM_LAND);
        (limit > 0.0 && t_s - since > limit).then_some(AutoDisarm::Landed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn prearm_reports_the_first_failure() {
        use BatteryWarning as B;
        let ok = VehicleState::at_rest(Vector3::zeros());
        assert_eq!(prearm_check(&ok, Px4Mode::AutoLoiter, false, B::None), Ok(()));
        let mut s = ok;
        s.vel_ned.x = f64::NAN;
        assert_eq!(
            prearm_check(&s, Px4Mode::AutoLoiter, false, B::None),
            Err(PrearmFailure::EstimateInvalid)
        );
        let mut s = ok;
        s.att_frd_to_ned = UnitQuaternion::from_euler_angles(0.7, 0.0, 0.0);
        assert_eq!(prearm_check(&s, Px4Mode::AutoLoiter, false, B::None), Err(PrearmFailure::NotLevel));
        let mut s = ok;
        s.omega_frd.z = 1.0;
        assert_eq!(prearm_check(&s, Px4Mode::AutoLoiter, false, B::None), Err(PrearmFailure::Moving));
        assert_eq!(prearm_check(&ok, Px4Mode::AutoLand, true, B::None), Err(PrearmFailure::ModeNotArmable));
        assert_eq!(prearm_check(&ok, Px4Mode::Posctl, true, B::None), Err(PrearmFailure::ModeNotArmable));
        assert_eq!(
            prearm_check(&ok, Px4Mode::Offboard, false, B::None),
            Err(PrearmFailure::NoOffboardSignal)
        );
        assert_eq!(prearm_check(&ok, Px4Mode::Offboard, true, B::None), Ok(()));
        assert_eq!(prearm_check(&ok, Px4Mode::AutoLoiter, false, B::Low), Ok(()));
        assert_eq!(
            prearm_check(&ok, Px4Mode::AutoLoiter, false, B::Critical),
            Err(PrearmFailure::BatteryLow)
        );
    }

    #[test]
    fn mode_refusals() {
        assert!(mode_selectable(Px4Mode::AutoLoiter, false).is_ok());
        assert!(matches!(
            mode_selectable(Px4Mode::Offboard, false),
            Err(CommandOutcome::TemporarilyRejected(_))
        ));
        assert!(mode_selectable(Px4Mode::Offboard, true).is_ok());
        assert!(mode_selectable(Px4Mode::Manual, true).is_err());
        assert!(mode_selectable(Px4Mode::Posctl, true).is_err(), "no manual control input");
        assert!(mode_selectable(Px4Mode::AutoMission, true).is_err());
    }

    #[test]
    fn auto_disarm_timers() {
        let p = ParamTable::px4_defaults();
        let mut a = ArmingState::default();
        a.arm(100.0);
        assert_eq!(a.update(109.9, true, &p), None);
        assert_eq!(a.update(110.1, true, &p), Some(AutoDisarm::Preflight));
        a.arm(200.0);
        assert_eq!(a.update(201.0, false, &p), None);
        assert!(a.taken_off());
        assert_eq!(a.update(230.0, true, &p), None);
        assert_eq!(a.update(231.9, true, &p), None);
        assert_eq!(a.update(232.1, true, &p), Some(AutoDisarm::Landed));
        // Back in the air resets the landed timer.
        a.arm(300.0);
        a.update(301.0, false, &p);
        a.update(302.0, true, &p);
        a.update(303.0, false, &p);
        assert_eq!(a.update(303.5, true, &p), None);
        assert_eq!(a.update(305.0, true, &p), None);
        assert_eq!(a.update(305.6, true, &p), Some(AutoDisarm::Landed));
    }

    #[test]
    fn mav_result_numbers() {
        assert_eq!(CommandOutcome::Accepted.mav_result(), 0);
        assert_eq!(CommandOutcome::TemporarilyRejected(String::new()).mav_result(), 1);
        assert_eq!(CommandOutcome::Denied(String::new()).mav_result(), 2);
        assert_eq!(CommandOutcome::Unsupported.mav_result(), 3);
        assert_eq!(CommandOutcome::Failed(String::new()).mav_result(), 4);
    }
}
