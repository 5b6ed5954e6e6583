//! What an incoming command or setpoint means to the autopilot: pure mappings from
//! `common` messages to [`AutopilotCommand`]s, [`OffboardSetpoint`]s and MAVLink results.
//!
//! The rules are PX4's as MAVSDK, pymavlink and MAVProxy exercise them: unused command
//! params arrive as NaN (MAVSDK) or 0 (pymavlink); `DO_SET_MODE` carries base, main and sub
//! mode unpacked; `SET_POSITION_TARGET_LOCAL_NED` is accepted in `MAV_FRAME_LOCAL_NED`, and
//! in `MAV_FRAME_BODY_NED` for velocity and acceleration (rotated by the current attitude),
//! with the axes its `type_mask` selects; `SET_POSITION_TARGET_GLOBAL_INT` is turned into the
//! same, `SET_ATTITUDE_TARGET` into an attitude or body-rate target.

use mavlink::dialects::common::{
    COMMAND_INT_DATA, COMMAND_LONG_DATA, MavCmd, MavFrame, MavResult, SET_ATTITUDE_TARGET_DATA,
    SET_POSITION_TARGET_GLOBAL_INT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::{UnitQuaternion, Vector3};
use neuronav_protocol::px4::{
    BASE_MODE_CUSTOM_MODE_ENABLED, MAV_FRAME_BODY_NED, MAV_FRAME_LOCAL_NED, Px4Mode, type_mask,
};

use super::geo::Geodetic;
use crate::autopilot::control::AttitudeTarget;
use crate::autopilot::offboard::SetpointRejection;
use crate::autopilot::{AutopilotCommand, CommandOutcome, OffboardSetpoint};

/// `MAV_CMD_COMPONENT_ARM_DISARM` param 2 value that forces arming/disarming.
pub const FORCE_ARM_MAGIC: f32 = 21196.0;

/// A command from `COMMAND_LONG` or `COMMAND_INT`, params normalised to seven floats.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandRequest {
    pub command: MavCmd,
    pub params: [f32; 7],
    pub target_system: u8,
    pub target_component: u8,
    /// `COMMAND_INT`'s frame of x/y/z; `None` for `COMMAND_LONG` (z in its command's own frame).
    pub frame: Option<MavFrame>,
    /// `COMMAND_INT`'s x and y as sent (latitude and longitude in 1e-7 degrees for global
    /// frames; `params[4..6]` hold them as f32, which keeps only ~0.4 m).
    pub xy_int: Option<(i32, i32)>,
}

impl CommandRequest {
    pub fn from_long(c: &COMMAND_LONG_DATA) -> Self {
        Self {
            command: c.command,
            params: [c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7],
            target_system: c.target_system,
            target_component: c.target_component,
            frame: None,
            xy_int: None,
        }
    }

    /// `COMMAND_INT` carries x/y as scaled integers; they become floats (only used for
    /// commands whose x/y the simulator ignores).
    pub fn from_int(c: &COMMAND_INT_DATA) -> Self {
        Self {
            command: c.command,
            params: [c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z],
            target_system: c.target_system,
            target_component: c.target_component,
            frame: Some(c.frame),
            xy_int: Some((c.x, c.y)),
        }
    }
}

/// What the endpoint does with a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandPlan {
    /// Hand it to the autopilot; its outcome becomes the ACK.
    Autopilot(AutopilotCommand),
    /// `MAV_CMD_REQUEST_MESSAGE` (or the legacy `GET_HOME_POSITION`): send message `id`.
    RequestMessage { message_id: u32 },
    /// `MAV_CMD_SET_MESSAGE_INTERVAL`.
    SetMessageInterval { message_id: u32, interval_us: f32 },
    /// `MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`: answer with AUTOPILOT_VERSION.
    SendCapabilities,
    /// Refuse with this outcome without involving the autopilot.
    Refuse(MavResult),
}

/// Maps a command to what should be done with it. `origin` is the geodetic point of the
/// local frame's origin: it turns the AMSL altitude of `NAV_TAKEOFF` param 7 into a height
/// above home and the coordinates of `DO_REPOSITION` into local NED.
// GET_HOME_POSITION and REQUEST_AUTOPILOT_CAPABILITIES are deprecated but still sent by
// MAVSDK and ground stations.
#[allow(deprecated)]
pub fn plan_command(req: &CommandRequest, origin: &Geodetic) -> CommandPlan {
    let home_alt_amsl_m = origin.alt_amsl_m;
    let p = &req.params;
    match req.command {
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
            let force = p[1] == FORCE_ARM_MAGIC;
            if p[0] == 1.0 {
                CommandPlan::Autopilot(AutopilotCommand::Arm { force })
            } else if p[0] == 0.0 {
                CommandPlan::Autopilot(AutopilotCommand::Disarm { force })
            } else {
                CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED)
            }
        }
        MavCmd::MAV_CMD_NAV_TAKEOFF => {
            // Param 7 is AMSL (in a COMMAND_INT with a relative-altitude frame, above home);
            // NaN (MAVSDK) or a value at or below home (pymavlink's 0) means "use
            // MIS_TAKEOFF_ALT".
            let relative = req.frame.and_then(relative_altitude).unwrap_or(false);
            let above_home = f64::from(p[6]) - if relative { 0.0 } else { home_alt_amsl_m };
            let altitude_m = (p[6].is_finite() && above_home > 0.0).then_some(above_home);
            CommandPlan::Autopilot(AutopilotCommand::Takeoff { altitude_m })
        }
        MavCmd::MAV_CMD_DO_REPOSITION => match reposition(req, origin) {
            Some(cmd) => CommandPlan::Autopilot(cmd),
            None => CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED),
        },
        MavCmd::MAV_CMD_NAV_LAND => CommandPlan::Autopilot(AutopilotCommand::Land),
        MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => CommandPlan::Autopilot(AutopilotCommand::ReturnToLaunch),
        MavCmd::MAV_CMD_DO_FLIGHTTERMINATION if p[0].is_finite() => {
            CommandPlan::Autopilot(AutopilotCommand::FlightTermination { terminate: p[0] > 0.5 })
        }
        // Known, but its one parameter is not a number: refused, not "unsupported".
        MavCmd::MAV_CMD_DO_FLIGHTTERMINATION => CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED),
        MavCmd::MAV_CMD_DO_SET_MODE => match mode_from_do_set_mode(p[0], p[1], p[2]) {
            Some(mode) => CommandPlan::Autopilot(AutopilotCommand::SetMode(mode)),
            None => CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED),
        },
        MavCmd::MAV_CMD_REQUEST_MESSAGE => match as_message_id(p[0]) {
            Some(message_id) => CommandPlan::RequestMessage { message_id },
            None => CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED),
        },
        MavCmd::MAV_CMD_GET_HOME_POSITION => CommandPlan::RequestMessage { message_id: 242 },
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => match as_message_id(p[0]) {
            Some(message_id) => CommandPlan::SetMessageInterval { message_id, interval_us: p[1] },
            None => CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED),
        },
        MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => CommandPlan::SendCapabilities,
        _ => CommandPlan::Refuse(MavResult::MAV_RESULT_UNSUPPORTED),
    }
}

fn as_message_id(p: f32) -> Option<u32> {
    ((0.0..=16_777_215.0).contains(&p) && p.fract() == 0.0).then_some(p as u32)
}

/// `DO_SET_MODE`: base mode must enable custom modes; main and sub are PX4's numbers.
pub fn mode_from_do_set_mode(base: f32, main: f32, sub: f32) -> Option<Px4Mode> {
    let byte = |v: f32| (v.is_finite() && (0.0..=255.0).contains(&v)).then_some(v as u8);
    let base = byte(base)?;
    if base & BASE_MODE_CUSTOM_MODE_ENABLED == 0 {
        return None;
    }
    // NaN sub mode (MAVSDK leaves unused params NaN) is "no sub mode".
    let sub = if sub.is_nan() { 0 } else { byte(sub)? };
    Px4Mode::from_main_sub(byte(main)?, sub).ok()
}

/// The `SET_MODE` message: base mode with the custom flag, PX4-packed custom mode.
pub fn mode_from_set_mode(base_mode: u8, custom_mode: u32) -> Option<Px4Mode> {
    if base_mode & BASE_MODE_CUSTOM_MODE_ENABLED == 0 {
        return None;
    }
    Px4Mode::from_custom_mode(custom_mode).ok()
}

/// `MAV_RESULT` for an autopilot outcome.
pub fn mav_result(outcome: &CommandOutcome) -> MavResult {
    match outcome {
        CommandOutcome::Accepted => MavResult::MAV_RESULT_ACCEPTED,
        CommandOutcome::TemporarilyRejected(_) => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        CommandOutcome::Denied(_) => MavResult::MAV_RESULT_DENIED,
        CommandOutcome::Unsupported => MavResult::MAV_RESULT_UNSUPPORTED,
        CommandOutcome::Failed(_) => MavResult::MAV_RESULT_FAILED,
    }
}

/// Converts a `SET_POSITION_TARGET_GLOBAL_INT` (MAVSDK's `set_position_global`) into a
/// setpoint in local NED, with the rules of [`setpoint_from_local_ned`]: latitude and
/// longitude (1e-7 deg) and altitude (AMSL in `MAV_FRAME_GLOBAL(_INT)`, above home in
/// `MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)`) become a local position relative to `origin`;
/// velocity and acceleration are NED already. Other frames (terrain altitude) are refused.
pub fn setpoint_from_global_int(
    m: &SET_POSITION_TARGET_GLOBAL_INT_DATA,
    origin: &Geodetic,
) -> Result<OffboardSetpoint, SetpointReject> {
    let Some(relative) = relative_altitude(m.coordinate_frame) else {
        return Err(SetpointReject::Frame(m.coordinate_frame as u8));
    };
    let alt_amsl_m = f64::from(m.alt) + if relative { origin.alt_amsl_m } else { 0.0 };
    let target =
        Geodetic { lat_deg: f64::from(m.lat_int) * 1e-7, lon_deg: f64::from(m.lon_int) * 1e-7, alt_amsl_m };
    let uses_position = m.type_mask.bits() & type_mask::POSITION_IGNORE != type_mask::POSITION_IGNORE;
    if uses_position && !target.is_valid() {
        return Err(SetpointReject::NotFinite);
    }
    let ned = origin.ned_of(&target);
    let local = SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: m.time_boot_ms,
        x: ned.x as f32,
        y: ned.y as f32,
        z: ned.z as f32,
        vx: m.vx,
        vy: m.vy,
        vz: m.vz,
        afx: m.afx,
        afy: m.afy,
        afz: m.afz,
        yaw: m.yaw,
        yaw_rate: m.yaw_rate,
        type_mask: m.type_mask,
        target_system: m.target_system,
        target_component: m.target_component,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    };
    setpoint_from_local_ned(&local, &UnitQuaternion::identity())
}

/// The altitude reference of a global frame: `Some(false)` AMSL, `Some(true)` above home,
/// `None` for the others (a terrain height is not known here; local frames carry no
/// coordinates).
#[allow(deprecated)]
fn relative_altitude(frame: MavFrame) -> Option<bool> {
    match frame {
        MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => Some(false),
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => Some(true),
        _ => None,
    }
}

/// `MAV_CMD_DO_REPOSITION` (MAVSDK's `goto_location`, a ground station's "go here"): p1
/// ground speed (m/s, ≤ 0 or NaN: the default), p4 yaw (rad, as the spec, MAVSDK and PX4
/// have it; NaN: keep), p5/p6 latitude and longitude (deg; in `COMMAND_INT` x/y in 1e-7 deg;
/// NaN or `INT32_MAX`: stay), p7 altitude (AMSL; above home in a relative-altitude
/// `COMMAND_INT`; NaN: keep). The target is local NED with NaN where it keeps the vehicle's
/// own. `None` for coordinates off the globe, an infinite value, or a `COMMAND_INT` frame
/// that is neither global AMSL nor global relative (terrain heights are not known here;
/// local frames carry no coordinates).
#[allow(deprecated)]
fn reposition(req: &CommandRequest, origin: &Geodetic) -> Option<AutopilotCommand> {
    let p = &req.params;
    let (lat_deg, lon_deg) = match req.xy_int {
        Some((x, y)) if x == i32::MAX || y == i32::MAX => (f64::NAN, f64::NAN),
        Some((x, y)) => (f64::from(x) * 1e-7, f64::from(y) * 1e-7),
        None => (f64::from(p[4]), f64::from(p[5])),
    };
    // COMMAND_LONG (no frame): AMSL.
    let relative = match req.frame {
        None => false,
        Some(frame) => relative_altitude(frame)?,
    };
    let alt_amsl_m = f64::from(p[6]) + if relative { origin.alt_amsl_m } else { 0.0 };
    if [lat_deg, lon_deg, alt_amsl_m, f64::from(p[3]), f64::from(p[0])].iter().any(|v| v.is_infinite()) {
        return None;
    }
    let horizontal = lat_deg.is_finite() && lon_deg.is_finite();
    if horizontal && !(Geodetic { lat_deg, lon_deg, alt_amsl_m: 0.0 }).is_valid() {
        return None;
    }
    let ned = origin.ned_of(&Geodetic {
        lat_deg: if horizontal { lat_deg } else { origin.lat_deg },
        lon_deg: if horizontal { lon_deg } else { origin.lon_deg },
        alt_amsl_m: if alt_amsl_m.is_nan() { origin.alt_amsl_m } else { alt_amsl_m },
    });
    let target_ned = Vector3::new(
        if horizontal { ned.x } else { f64::NAN },
        if horizontal { ned.y } else { f64::NAN },
        if alt_amsl_m.is_nan() { f64::NAN } else { ned.z },
    );
    let yaw_rad = p[3].is_finite().then(|| f64::from(p[3]));
    let speed_m_s = (p[0].is_finite() && p[0] > 0.0).then_some(f64::from(p[0]));
    Some(AutopilotCommand::Reposition { target_ned, yaw_rad, speed_m_s })
}

/// Why a `SET_POSITION_TARGET_LOCAL_NED` was not turned into a setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetpointReject {
    /// Only `MAV_FRAME_LOCAL_NED` and (without position) `MAV_FRAME_BODY_NED` are supported.
    Frame(u8),
    /// The mask selects part of a position/velocity/acceleration group, force with the
    /// acceleration, or nothing.
    Mask(u16),
    /// A selected field is NaN or infinite.
    NotFinite,
    /// The axes it selects cannot be flown (see [`OffboardSetpoint::validate`]).
    Unflyable(SetpointRejection),
}

/// Converts a `SET_POSITION_TARGET_LOCAL_NED` into an [`OffboardSetpoint`] in local NED;
/// `att_frd_to_ned` is the vehicle's attitude now, which turns a `MAV_FRAME_BODY_NED`
/// velocity or acceleration into local NED (as PX4 does, once, when the message arrives).
///
/// Axes are taken one by one, as PX4 does: an ignored axis is a NaN component (e.g. a
/// height with a horizontal velocity). Refused: a selected field that is not finite,
/// `FORCE_SET` with the acceleration used, a position in the body frame, a body-frame
/// velocity or acceleration with some axes ignored, and whatever
/// [`OffboardSetpoint::validate`] refuses (an axis with nothing to track, North and East
/// given unlike).
pub fn setpoint_from_local_ned(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    att_frd_to_ned: &UnitQuaternion<f64>,
) -> Result<OffboardSetpoint, SetpointReject> {
    let frame = m.coordinate_frame as u8;
    let body = match frame {
        MAV_FRAME_LOCAL_NED => false,
        MAV_FRAME_BODY_NED => true,
        _ => return Err(SetpointReject::Frame(frame)),
    };
    let mask = m.type_mask.bits();
    // The axis bits of a group are x, y, z from `low` up.
    let group = |low: u16, v: [f32; 3]| -> Result<Option<Vector3<f64>>, SetpointReject> {
        let mut out = Vector3::repeat(f64::NAN);
        for (k, &c) in v.iter().enumerate() {
            if mask & (low << k) == 0 {
                if !c.is_finite() {
                    return Err(SetpointReject::NotFinite);
                }
                out[k] = c.into();
            }
        }
        Ok(out.iter().any(|c| c.is_finite()).then_some(out))
    };
    let pos_ned = group(type_mask::X_IGNORE, [m.x, m.y, m.z])?;
    let mut vel_ned = group(type_mask::VX_IGNORE, [m.vx, m.vy, m.vz])?;
    let mut accel_ned = group(type_mask::AX_IGNORE, [m.afx, m.afy, m.afz])?;
    if mask & type_mask::FORCE_SET != 0 && accel_ned.is_some() {
        return Err(SetpointReject::Mask(mask));
    }
    if body {
        if pos_ned.is_some() {
            return Err(SetpointReject::Frame(frame));
        }
        // A rotation mixes the axes: a body-frame vector is used whole.
        let whole = |v: &Option<Vector3<f64>>| v.is_none_or(|v| v.iter().all(|c| c.is_finite()));
        if !(whole(&vel_ned) && whole(&accel_ned)) {
            return Err(SetpointReject::Mask(mask));
        }
        vel_ned = vel_ned.map(|v| att_frd_to_ned * v);
        accel_ned = accel_ned.map(|a| att_frd_to_ned * a);
    }
    if pos_ned.is_none() && vel_ned.is_none() && accel_ned.is_none() {
        return Err(SetpointReject::Mask(mask));
    }
    let scalar = |bit: u16, v: f32| -> Result<Option<f64>, SetpointReject> {
        // NaN yaw or yaw rate means "not set" to PX4.
        if mask & bit != 0 || v.is_nan() {
            Ok(None)
        } else if v.is_finite() {
            Ok(Some(v.into()))
        } else {
            Err(SetpointReject::NotFinite)
        }
    };
    let sp = OffboardSetpoint {
        pos_ned,
        vel_ned,
        accel_ned,
        yaw_rad: scalar(type_mask::YAW_IGNORE, m.yaw)?,
        yaw_rate_rad_s: scalar(type_mask::YAW_RATE_IGNORE, m.yaw_rate)?,
        attitude: None,
    };
    sp.validate().map_err(SetpointReject::Unflyable)?;
    Ok(sp)
}

/// `SET_ATTITUDE_TARGET`'s `type_mask` bits.
mod attitude_mask {
    pub const ROLL_RATE_IGNORE: u8 = 1;
    pub const PITCH_RATE_IGNORE: u8 = 2;
    pub const YAW_RATE_IGNORE: u8 = 4;
    pub const THRUST_BODY_SET: u8 = 32;
    pub const THROTTLE_IGNORE: u8 = 64;
    pub const ATTITUDE_IGNORE: u8 = 128;
}

/// Converts a `SET_ATTITUDE_TARGET` (MAVSDK's `set_attitude`, `set_attitude_rate`) into an
/// offboard attitude target, as PX4 does: with the attitude used, `q` (w, x, y, z; body FRD
/// to NED, normalised) with the body yaw rate as feed-forward; otherwise the body rates (an
/// ignored axis is 0), both with the collective `thrust` (0..=1). Refused: the throttle
/// ignored (nothing to lift with), a body thrust vector (`THRUST_BODY_SET`), nothing used, a
/// quaternion that is not finite or not near unit length, and non-finite rates.
pub fn setpoint_from_attitude_target(
    m: &SET_ATTITUDE_TARGET_DATA,
) -> Result<OffboardSetpoint, SetpointReject> {
    use attitude_mask as A;
    let mask = m.type_mask.bits();
    let refuse = Err(SetpointReject::Mask(u16::from(mask)));
    let rates_ignored = A::ROLL_RATE_IGNORE | A::PITCH_RATE_IGNORE | A::YAW_RATE_IGNORE;
    let use_attitude = mask & A::ATTITUDE_IGNORE == 0;
    if mask & (A::THROTTLE_IGNORE | A::THRUST_BODY_SET) != 0
        || (!use_attitude && mask & rates_ignored == rates_ignored)
    {
        return refuse;
    }
    let rate = |bit: u8, v: f32| if mask & bit != 0 { 0.0 } else { f64::from(v) };
    let rates_frd = Vector3::new(
        rate(A::ROLL_RATE_IGNORE, m.body_roll_rate),
        rate(A::PITCH_RATE_IGNORE, m.body_pitch_rate),
        rate(A::YAW_RATE_IGNORE, m.body_yaw_rate),
    );
    let att_frd_to_ned = if use_attitude {
        let q = nalgebra::Quaternion::new(
            f64::from(m.q[0]),
            f64::from(m.q[1]),
            f64::from(m.q[2]),
            f64::from(m.q[3]),
        );
        let norm = q.norm();
        if !(norm.is_finite() && (norm - 1.0).abs() < 0.1) {
            return Err(SetpointReject::NotFinite);
        }
        Some(UnitQuaternion::from_quaternion(q))
    } else {
        None
    };
    let sp = OffboardSetpoint {
        attitude: Some(AttitudeTarget { att_frd_to_ned, rates_frd, thrust_frac: f64::from(m.thrust) }),
        ..OffboardSetpoint::default()
    };
    sp.validate().map_err(SetpointReject::Unflyable)?;
    Ok(sp)
}
