//! PX4 and MAVLink conventions shared by the companion and the simulator.
//!
//! PX4 packs its flight mode into HEARTBEAT `custom_mode` as
//! `(main_mode << 16) | (sub_mode << 24)`; `DO_SET_MODE` carries the same two numbers
//! unpacked in params 2 and 3. This module is the single place that encoding lives. It does
//! no I/O and knows nothing of any MAVLink crate: values are plain integers.

use crate::ProtocolError;

/// System id of the autopilot (PX4 default `MAV_SYS_ID`).
pub const AUTOPILOT_SYSTEM_ID: u8 = 1;
/// Component id of the autopilot (`MAV_COMP_ID_AUTOPILOT1`). MAVSDK only accepts an
/// autopilot whose messages come from this component.
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;
/// Component id the companion uses (`MAV_COMP_ID_ONBOARD_COMPUTER`).
pub const COMPANION_COMPONENT_ID: u8 = 191;
/// System id a ground station uses (QGroundControl, MAVProxy default).
pub const GCS_SYSTEM_ID: u8 = 255;

/// PX4 SITL GCS link: the autopilot sends from this local UDP port ...
pub const PX4_GCS_LOCAL_PORT: u16 = 18570;
/// ... to this remote port on the ground station (QGC, MAVProxy, pymavlink `udpin:0.0.0.0:14550`).
pub const PX4_GCS_REMOTE_PORT: u16 = 14550;
/// PX4 SITL offboard/API link: the autopilot sends from this local UDP port ...
pub const PX4_API_LOCAL_PORT: u16 = 14580;
/// ... to this remote port on the API client (MAVSDK `udpin://0.0.0.0:14540`, the companion).
pub const PX4_API_REMOTE_PORT: u16 = 14540;

/// `SET_POSITION_TARGET_LOCAL_NED.type_mask` bits: a set bit means "ignore this field".
pub mod type_mask {
    pub const X_IGNORE: u16 = 1;
    pub const Y_IGNORE: u16 = 2;
    pub const Z_IGNORE: u16 = 4;
    pub const VX_IGNORE: u16 = 8;
    pub const VY_IGNORE: u16 = 16;
    pub const VZ_IGNORE: u16 = 32;
    pub const AX_IGNORE: u16 = 64;
    pub const AY_IGNORE: u16 = 128;
    pub const AZ_IGNORE: u16 = 256;
    /// Interpret acceleration fields as force: PX4 (and the simulator) refuse it with the
    /// acceleration used and ignore it otherwise (it is set in the widely copied
    /// velocity-only mask 0xFC7).
    pub const FORCE_SET: u16 = 512;
    pub const YAW_IGNORE: u16 = 1024;
    pub const YAW_RATE_IGNORE: u16 = 2048;

    /// All three position fields ignored.
    pub const POSITION_IGNORE: u16 = X_IGNORE | Y_IGNORE | Z_IGNORE;
    /// All three velocity fields ignored.
    pub const VELOCITY_IGNORE: u16 = VX_IGNORE | VY_IGNORE | VZ_IGNORE;
    /// All three acceleration fields ignored.
    pub const ACCELERATION_IGNORE: u16 = AX_IGNORE | AY_IGNORE | AZ_IGNORE;

    /// Velocity and yaw used, everything else ignored: what MAVSDK's `set_velocity_ned`
    /// sends (2503, 0x9C7).
    pub const VELOCITY_YAW: u16 = POSITION_IGNORE | ACCELERATION_IGNORE | YAW_RATE_IGNORE;
    /// Velocity only (3527, 0xDC7).
    pub const VELOCITY_ONLY: u16 = VELOCITY_YAW | YAW_IGNORE;
    /// Position and yaw used (what MAVSDK's `set_position_ned` sends, 2552, 0x9F8).
    pub const POSITION_YAW: u16 = VELOCITY_IGNORE | ACCELERATION_IGNORE | YAW_RATE_IGNORE;
}

/// `MAV_FRAME_LOCAL_NED`: offboard setpoints in the local NED frame.
pub const MAV_FRAME_LOCAL_NED: u8 = 1;
/// `MAV_FRAME_BODY_NED`: offboard velocity and acceleration in the vehicle's body frame
/// (forward, right, down), rotated into local NED by the current attitude, as PX4 does
/// (MAVSDK's `set_velocity_body`).
pub const MAV_FRAME_BODY_NED: u8 = 8;

/// `base_mode` flag: custom mode enabled.
pub const BASE_MODE_CUSTOM_MODE_ENABLED: u8 = 1;
/// `base_mode` flag: vehicle armed.
pub const BASE_MODE_SAFETY_ARMED: u8 = 128;

/// PX4 main modes (`PX4_CUSTOM_MAIN_MODE_*`).
pub mod main_mode {
    pub const MANUAL: u8 = 1;
    pub const ALTCTL: u8 = 2;
    pub const POSCTL: u8 = 3;
    pub const AUTO: u8 = 4;
    pub const ACRO: u8 = 5;
    pub const OFFBOARD: u8 = 6;
    pub const STABILIZED: u8 = 7;
}

/// PX4 AUTO sub modes (`PX4_CUSTOM_SUB_MODE_AUTO_*`).
pub mod auto_sub_mode {
    pub const READY: u8 = 1;
    pub const TAKEOFF: u8 = 2;
    pub const LOITER: u8 = 3;
    pub const MISSION: u8 = 4;
    pub const RTL: u8 = 5;
    pub const LAND: u8 = 6;
}

/// The PX4 flight modes neuronav knows. The discriminant-free enum keeps the wire numbers in
/// one table ([`Px4Mode::main_sub`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Px4Mode {
    Manual,
    Stabilized,
    Acro,
    Altctl,
    Posctl,
    AutoReady,
    AutoTakeoff,
    /// "Hold" in QGroundControl and MAVSDK.
    AutoLoiter,
    AutoMission,
    AutoRtl,
    AutoLand,
    Offboard,
}

impl Px4Mode {
    /// Every mode, in a fixed order.
    pub const ALL: [Px4Mode; 12] = [
        Px4Mode::Manual,
        Px4Mode::Stabilized,
        Px4Mode::Acro,
        Px4Mode::Altctl,
        Px4Mode::Posctl,
        Px4Mode::AutoReady,
        Px4Mode::AutoTakeoff,
        Px4Mode::AutoLoiter,
        Px4Mode::AutoMission,
        Px4Mode::AutoRtl,
        Px4Mode::AutoLand,
        Px4Mode::Offboard,
    ];

    /// The PX4 (main mode, sub mode) pair; sub mode is 0 outside AUTO.
    pub const fn main_sub(self) -> (u8, u8) {
        match self {
            Px4Mode::Manual => (main_mode::MANUAL, 0),
            Px4Mode::Stabilized => (main_mode::STABILIZED, 0),
            Px4Mode::Acro => (main_mode::ACRO, 0),
            Px4Mode::Altctl => (main_mode::ALTCTL, 0),
            Px4Mode::Posctl => (main_mode::POSCTL, 0),
            Px4Mode::AutoReady => (main_mode::AUTO, auto_sub_mode::READY),
            Px4Mode::AutoTakeoff => (main_mode::AUTO, auto_sub_mode::TAKEOFF),
            Px4Mode::AutoLoiter => (main_mode::AUTO, auto_sub_mode::LOITER),
            Px4Mode::AutoMission => (main_mode::AUTO, auto_sub_mode::MISSION),
            Px4Mode::AutoRtl => (main_mode::AUTO, auto_sub_mode::RTL),
            Px4Mode::AutoLand => (main_mode::AUTO, auto_sub_mode::LAND),
            Px4Mode::Offboard => (main_mode::OFFBOARD, 0),
        }
    }

    /// HEARTBEAT `custom_mode`: `(main << 16) | (sub << 24)`.
    pub const fn custom_mode(self) -> u32 {
        let (main, sub) = self.main_sub();
        ((main as u32) << 16) | ((sub as u32) << 24)
    }

    /// Mode from a (main, sub) pair, as carried unpacked by `DO_SET_MODE` params 2 and 3.
    /// Outside AUTO the sub mode is ignored, as PX4 does; AUTO with sub mode 0 is rejected.
    pub fn from_main_sub(main: u8, sub: u8) -> Result<Px4Mode, ProtocolError> {
        let sub = if main == main_mode::AUTO { sub } else { 0 };
        Px4Mode::ALL
            .into_iter()
            .find(|m| m.main_sub() == (main, sub))
            .ok_or(ProtocolError::UnknownPx4Mode { main, sub })
    }

    /// Mode from a HEARTBEAT `custom_mode`. The low 16 bits must be zero. Unlike
    /// [`Px4Mode::from_main_sub`] the sub mode counts everywhere: a HEARTBEAT reports what
    /// the vehicle flies, and PX4 reports modes this enum does not name with a sub mode
    /// outside AUTO (POSCTL sub 1 is Orbit, sub 2 Position Slow), which are rejected rather
    /// than read as POSCTL.
    pub fn from_custom_mode(custom_mode: u32) -> Result<Px4Mode, ProtocolError> {
        if custom_mode & 0xFFFF != 0 {
            return Err(ProtocolError::InvalidCustomMode { custom_mode });
        }
        let main = ((custom_mode >> 16) & 0xFF) as u8;
        let sub = ((custom_mode >> 24) & 0xFF) as u8;
        Px4Mode::ALL
            .into_iter()
            .find(|m| m.main_sub() == (main, sub))
            .ok_or(ProtocolError::UnknownPx4Mode { main, sub })
    }

    /// The name PX4 and QGroundControl show (`"OFFBOARD"`, `"AUTO.LOITER"`, ...), also the
    /// names pymavlink's `set_mode` accepts.
    pub const fn name(self) -> &'static str {
        match self {
            Px4Mode::Manual => "MANUAL",
            Px4Mode::Stabilized => "STABILIZED",
            Px4Mode::Acro => "ACRO",
            Px4Mode::Altctl => "ALTCTL",
            Px4Mode::Posctl => "POSCTL",
            Px4Mode::AutoReady => "AUTO.READY",
            Px4Mode::AutoTakeoff => "AUTO.TAKEOFF",
            Px4Mode::AutoLoiter => "AUTO.LOITER",
            Px4Mode::AutoMission => "AUTO.MISSION",
            Px4Mode::AutoRtl => "AUTO.RTL",
            Px4Mode::AutoLand => "AUTO.LAND",
            Px4Mode::Offboard => "OFFBOARD",
        }
    }
}

impl std::fmt::Display for Px4Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn custom_modes_match_px4_table() {
        assert_eq!(Px4Mode::Posctl.custom_mode(), 196_608);
        assert_eq!(Px4Mode::AutoTakeoff.custom_mode(), 33_816_576);
        assert_eq!(Px4Mode::AutoLoiter.custom_mode(), 50_593_792);
        assert_eq!(Px4Mode::AutoRtl.custom_mode(), 84_148_224);
        assert_eq!(Px4Mode::AutoLand.custom_mode(), 100_925_440);
        assert_eq!(Px4Mode::Offboard.custom_mode(), 393_216);
    }

    #[test]
    fn every_mode_round_trips() {
        for m in Px4Mode::ALL {
            assert_eq!(Px4Mode::from_custom_mode(m.custom_mode()).unwrap(), m);
            let (main, sub) = m.main_sub();
            assert_eq!(Px4Mode::from_main_sub(main, sub).unwrap(), m);
        }
    }

    #[test]
    fn unknown_modes_are_rejected() {
        assert!(Px4Mode::from_main_sub(4, 0).is_err());
        assert!(Px4Mode::from_main_sub(99, 0).is_err());
        assert!(Px4Mode::from_custom_mode(393_216 | 1).is_err());
        // Outside AUTO the sub mode of DO_SET_MODE is ignored, as PX4 does; a HEARTBEAT's
        // counts (PX4's Orbit is POSCTL with sub mode 1).
        assert_eq!(Px4Mode::from_main_sub(6, 3).unwrap(), Px4Mode::Offboard);
        assert_eq!(
            Px4Mode::from_custom_mode(Px4Mode::Posctl.custom_mode() | 1 << 24),
            Err(ProtocolError::UnknownPx4Mode { main: 3, sub: 1 })
        );
    }

    #[test]
    fn modes_have_distinct_encodings_and_names() {
        let mut codes: Vec<u32> = Px4Mode::ALL.iter().map(|m| m.custom_mode()).collect();
        let mut names: Vec<&str> = Px4Mode::ALL.iter().map(|m| m.name()).collect();
        codes.sort_unstable();
        codes.dedup();
        names.sort_unstable();
        names.dedup();
        assert_eq!((codes.len(), names.len()), (12, 12));
        assert_eq!(Px4Mode::AutoLoiter.to_string(), "AUTO.LOITER");
        assert_eq!(serde_json::to_string(&Px4Mode::AutoRtl).unwrap(), "\"auto_rtl\"");
        assert_eq!(serde_json::from_str::<Px4Mode>("\"offboard\"").unwrap(), Px4Mode::Offboard);
        assert_eq!(
            Px4Mode::from_custom_mode(0x0700_0000 | 4 << 16),
            Err(ProtocolError::UnknownPx4Mode { main: 4, sub: 7 })
        );
    }

    #[test]
    fn type_masks_match_mavsdk() {
        assert_eq!(type_mask::VELOCITY_YAW, 2503);
        assert_eq!(type_mask::VELOCITY_ONLY, 3527);
        assert_eq!(type_mask::POSITION_YAW, 2552);
    }
}
