//! Failsafe actions, ordered by severity as PX4's failsafe framework orders them, and the
//! rule that picks one when several conditions are active (the most severe wins).
//!
//! This module decides *what* to do; the autopilot's mode logic carries it out.

use neuronav_protocol::px4::Px4Mode;

use super::params::{Param, ParamTable};

/// What the autopilot does when a failsafe condition holds. The derived `Ord` is the
/// severity: a later variant always wins over an earlier one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FailsafeAction {
    /// Report only, keep flying as commanded.
    Warn,
    /// Hold position (AUTO.LOITER).
    Hold,
    /// Return to launch (AUTO.RTL).
    Rtl,
    /// Land where the vehicle is (AUTO.LAND).
    Land,
    /// Disarm immediately (motors off, even in the air).
    Disarm,
    /// Flight termination: motors off, and they stay off (arming and mode changes are
    /// refused) until the autopilot is restarted or `MAV_CMD_DO_FLIGHTTERMINATION` with
    /// p1 ≤ 0.5 clears it.
    Terminate,
}

impl FailsafeAction {
    /// The action PX4 takes on offboard loss for a `COM_OBL_RC_ACT` value. Position,
    /// Altitude and Manual need a remote control, which this autopilot has not, so they
    /// fall back to Hold as in PX4. Unknown values are treated as Hold too.
    pub fn from_com_obl_rc_act(value: i32) -> FailsafeAction {
        match value {
            3 => FailsafeAction::Rtl,
            4 => FailsafeAction::Land,
            6 => FailsafeAction::Terminate,
            7 => FailsafeAction::Disarm,
            _ => FailsafeAction::Hold,
        }
    }

    /// The flight mode the action switches to, if it switches mode.
    pub fn mode(self) -> Option<Px4Mode> {
        match self {
            FailsafeAction::Warn | FailsafeAction::Disarm | FailsafeAction::Terminate => None,
            FailsafeAction::Hold => Some(Px4Mode::AutoLoiter),
            FailsafeAction::Rtl => Some(Px4Mode::AutoRtl),
            FailsafeAction::Land => Some(Px4Mode::AutoLand),
        }
    }
}

/// Battery state against `BAT_*_THR`, as PX4's `battery_warning`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BatteryWarning {
    None,
    Low,
    Critical,
    Emergency,
}

impl BatteryWarning {
    /// Classify `remaining` (0..1) with the `BAT_*_THR` parameters.
    pub fn from_remaining(remaining: f64, params: &ParamTable) -> BatteryWarning {
        if !remaining.is_finite() {
            BatteryWarning::None
        } else if remaining < params.f(Param::BAT_EMERGEN_THR) {
            BatteryWarning::Emergency
        } else if remaining < params.f(Param::BAT_CRIT_THR) {
            BatteryWarning::Critical
        } else if remaining < params.f(Param::BAT_LOW_THR) {
            BatteryWarning::Low
        } else {
            BatteryWarning::None
        }
    }

    /// The action for this warning under `COM_LOW_BAT_ACT` (PX4: low only warns).
    pub fn action(self, com_low_bat_act: i32) -> Option<FailsafeAction> {
        use FailsafeAction::{Land, Rtl, Warn};
        match (self, com_low_bat_act) {
            (BatteryWarning::None, _) => None,
            (BatteryWarning::Low, _) | (_, 0) => Some(Warn),
            (_, 1) => Some(Rtl),
            (BatteryWarning::Critical, 3) => Some(Rtl),
            _ => Some(Land),
        }
    }
}

/// The most severe of all active actions (`None` when none is active).
pub fn most_severe(actions: impl IntoIterator<Item = Option<FailsafeAction>>) -> Option<FailsafeAction> {
    actions.into_iter().flatten().max()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn severity_order_is_px4_like() {
        assert!(FailsafeAction::Warn < FailsafeAction::Hold);
        assert!(FailsafeAction::Hold < FailsafeAction::Rtl);
        assert!(FailsafeAction::Rtl < FailsafeAction::Land);
        assert!(FailsafeAction::Land < FailsafeAction::Disarm);
        assert!(FailsafeAction::Disarm < FailsafeAction::Terminate);
    }

    #[test]
    fn most_severe_wins() {
        use FailsafeAction::*;
        assert_eq!(most_severe([None, None]), None);
        assert_eq!(most_severe([Some(Hold), None, Some(Land), Some(Rtl)]), Some(Land));
        assert_eq!(most_severe([Some(Warn)]), Some(Warn));
    }

    #[test]
    fn battery_levels_and_actions() {
        use FailsafeAction::*;
        let p = ParamTable::px4_defaults();
        let w = |r| BatteryWarning::from_remaining(r, &p);
        assert_eq!(w(0.5), BatteryWarning::None);
        assert_eq!(w(0.10), BatteryWarning::Low);
        assert_eq!(w(0.06), BatteryWarning::Critical);
        assert_eq!(w(0.01), BatteryWarning::Emergency);
        assert_eq!(w(f64::NAN), BatteryWarning::None);
        assert_eq!(BatteryWarning::Low.action(2), Some(Warn));
        assert_eq!(BatteryWarning::Critical.action(0), Some(Warn));
        assert_eq!(BatteryWarning::Critical.action(2), Some(Land));
        assert_eq!(BatteryWarning::Critical.action(3), Some(Rtl));
        assert_eq!(BatteryWarning::Emergency.action(3), Some(Land));
        assert_eq!(BatteryWarning::None.action(3), None);
    }

    #[test]
    fn com_obl_rc_act_mapping() {
        use FailsafeAction::*;
        let got: Vec<_> = (0..=7).map(FailsafeAction::from_com_obl_rc_act).collect();
        assert_eq!(got, [Hold, Hold, Hold, Rtl, Land, Hold, Terminate, Disarm]);
        assert_eq!(Hold.mode(), Some(Px4Mode::AutoLoiter));
        assert_eq!(Land.mode(), Some(Px4Mode::AutoLand));
        assert_eq!(Disarm.mode(), None);
    }
}
