//! The autopilot's telemetry snapshot: what HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE and
//! HOME_POSITION report. Plain data, cheap to copy.

use nalgebra::Vector3;
use neuronav_protocol::px4::Px4Mode;

use super::commander::PrearmFailure;
use super::failsafe::{BatteryWarning, FailsafeAction};
use super::land_detector::LandedState;

/// A snapshot of the autopilot's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotStatus {
    pub armed: bool,
    /// The mode being flown (after any failsafe), as the HEARTBEAT reports it.
    pub mode: Px4Mode,
    pub landed_state: LandedState,
    /// All prearm checks pass for arming in the current mode (SYS_STATUS health bit 28).
    pub prearm_ok: bool,
    /// The first failing prearm check; its message is `prearm_failure.as_str()`.
    pub prearm_failure: Option<PrearmFailure>,
    /// The failsafe action taken, until the user selects a mode or arms again (flight
    /// termination stays).
    pub failsafe: Option<FailsafeAction>,
    /// Home position, local NED, m.
    pub home_ned: Vector3<f64>,
    /// Offboard setpoints are streaming well enough to engage OFFBOARD.
    pub offboard_stream_ok: bool,
    pub offboard_setpoints_received: u64,
    /// Offboard setpoints refused as invalid.
    pub offboard_setpoints_rejected: u64,
    /// Battery level against `BAT_*_THR` (`None` level when no battery is reported).
    pub battery_warning: BatteryWarning,
    /// Commanded collective thrust, fraction of the maximum.
    pub thrust_frac: f64,
}

impl AutopilotStatus {
    /// The prearm failure message, if any.
    pub fn prearm_reason(&self) -> Option<&'static str> {
        self.prearm_failure.map(PrearmFailure::as_str)
    }

    /// HEARTBEAT `system_status` (`MAV_STATE`), see [`mav_state`].
    pub fn mav_state(&self) -> u8 {
        mav_state(self.armed, self.failsafe)
    }
}

/// HEARTBEAT `system_status` (`MAV_STATE`): 3 standby (disarmed, whatever failsafe is left
/// from the flight), 4 active, 5 critical (a failsafe beyond a warning is acting while armed),
/// 7 flight termination (latched).
pub fn mav_state(armed: bool, failsafe: Option<FailsafeAction>) -> u8 {
    match (armed, failsafe) {
        (_, Some(FailsafeAction::Terminate)) => 7,
        (true, Some(a)) if a > FailsafeAction::Warn => 5,
        (true, _) => 4,
        (false, _) => 3,
    }
}
