//! Tests of the pure MAVLink mapping: setpoint masks, commands and their ACKs, modes in the
//! heartbeat, health bits, parameters, all against the real autopilot inside a real `Sim`.

use mavlink::MavHeader;
use mavlink::dialects::common::*;
use nalgebra::{UnitQuaternion, Vector3};
use neuronav_protocol::px4::{Px4Mode, type_mask};

use super::codec::Decoded;
use super::geo::Geodetic;
use super::handler::{Handler, Reply};
use super::inbound::*;
use super::params::{param_id, param_name};
use super::streams::{StreamRates, StreamSchedule};
use super::telemetry::{self, Snapshot};
use crate::autopilot::offboard::SetpointRejection;
use crate::autopilot::{AutopilotCommand, ParamValue};
use crate::scenario::Scenario;
use crate::sim::Sim;

fn sim() -> Sim {
    let scenario = Scenario::from_toml_str(include_str!("../../scenarios/default.toml")).unwrap();
    Sim::new(&scenario).unwrap()
}

fn setpoint(mask: u16, frame: MavFrame) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
    SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 0,
        x: 1.0,
        y: 2.0,
        z: -3.0,
        vx: 0.5,
        vy: -0.5,
        vz: 0.1,
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: 0.7,
        yaw_rate: 0.2,
        type_mask: PositionTargetTypemask::from_bits_retain(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: frame,
    }
}

/// A level vehicle facing North.
fn level() -> UnitQuaternion<f64> {
    UnitQuaternion::identity()
}

#[test]
fn body_frame_velocity_is_rotated_by_the_attitude_and_force_is_ignored_without_acceleration() {
    // MAVSDK's set_velocity_body: velocity and yaw rate in MAV_FRAME_BODY_NED (0x5C7).
    // Deprecated in the MAVLink spec (for BODY_FRD), but what MAVSDK and PX4 use.
    #[allow(deprecated)]
    let body = MavFrame::MAV_FRAME_BODY_NED;
    let mask = type_mask::VELOCITY_ONLY & !type_mask::YAW_RATE_IGNORE;
    let facing_east = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let sp = setpoint_from_local_ned(&setpoint(mask, body), &facing_east).unwrap();
    // Forward 0.5, right -0.5, down 0.1 → East 0.5, North 0.5, down 0.1.
    let v = sp.vel_ned.unwrap();
    assert!((v - Vector3::new(0.5, 0.5, f64::from(0.1f32))).norm() < 1e-6, "{v}");
    assert_eq!(sp.yaw_rate_rad_s, Some(f64::from(0.2f32)));
    // A position makes no sense in the body frame.
    let pos = setpoint(type_mask::POSITION_YAW, body);
    assert_eq!(setpoint_from_local_ned(&pos, &facing_east), Err(SetpointReject::Frame(8)));
    // The velocity-only mask scripts copy from DroneKit (0xFC7) has FORCE_SET with the
    // acceleration ignored: PX4 flies it.
    let dronekit = 0b0000_1111_1100_0111;
    let sp = setpoint_from_local_ned(&setpoint(dronekit, body), &level()).unwrap();
    assert_eq!(sp.vel_ned, Some(Vector3::new(0.5, -0.5, f64::from(0.1f32))));
    // Force with the acceleration used is refused.
    let force_acc = type_mask::POSITION_IGNORE | type_mask::VELOCITY_IGNORE | type_mask::FORCE_SET;
    assert!(matches!(
        setpoint_from_local_ned(&setpoint(force_acc, MavFrame::MAV_FRAME_LOCAL_NED), &level()),
        Err(SetpointReject::Mask(_))
    ));
}

#[test]
fn mavsdk_velocity_yaw_mask_gives_velocity_and_yaw() {
    let sp =
        setpoint_from_local_ned(&setpoint(type_mask::VELOCITY_YAW, MavFrame::MAV_FRAME_LOCAL_NED), &level())
            .unwrap();
    assert_eq!(sp.vel_ned, Some(Vector3::new(0.5, -0.5, f64::from(0.1f32))));
    assert_eq!(sp.yaw_rad, Some(f64::from(0.7f32)));
    assert_eq!((sp.pos_ned, sp.accel_ned, sp.yaw_rate_rad_s), (None, None, None));

    let sp =
        setpoint_from_local_ned(&setpoint(type_mask::VELOCITY_ONLY, MavFrame::MAV_FRAME_LOCAL_NED), &level())
            .unwrap();
    assert!(sp.vel_ned.is_some() && sp.yaw_rad.is_none());

    let sp =
        setpoint_from_local_ned(&setpoint(type_mask::POSITION_YAW, MavFrame::MAV_FRAME_LOCAL_NED), &level())
            .unwrap();
    assert_eq!(sp.pos_ned, Some(Vector3::new(1.0, 2.0, -3.0)));
    assert!(sp.vel_ned.is_none());
}

#[test]
fn axes_are_taken_one_by_one_and_force_empty_masks_other_frames_and_nan_are_refused() {
    let local = MavFrame::MAV_FRAME_LOCAL_NED;
    // vx, vy used but vz ignored, and nothing else for z: the height is left to nobody.
    let partial = type_mask::VELOCITY_ONLY | type_mask::VZ_IGNORE;
    assert_eq!(
        setpoint_from_local_ned(&setpoint(partial, local), &level()),
        Err(SetpointReject::Unflyable(SetpointRejection::NothingToTrack))
    );
    // A height with a horizontal velocity, as pymavlink scripts fly (PX4 takes it per axis).
    let height_and_vxy = type_mask::X_IGNORE
        | type_mask::Y_IGNORE
        | type_mask::VZ_IGNORE
        | type_mask::ACCELERATION_IGNORE
        | type_mask::YAW_IGNORE
        | type_mask::YAW_RATE_IGNORE;
    let sp = setpoint_from_local_ned(&setpoint(height_and_vxy, local), &level()).unwrap();
    let (p, v) = (sp.pos_ned.unwrap(), sp.vel_ned.unwrap());
    assert!(p.x.is_nan() && p.y.is_nan() && p.z == -3.0, "{p}");
    assert!(v.x == 0.5 && v.y == -0.5 && v.z.is_nan(), "{v}");
    // North without East.
    let split = type_mask::VELOCITY_ONLY & !type_mask::POSITION_IGNORE | type_mask::Y_IGNORE;
    assert_eq!(
        setpoint_from_local_ned(&setpoint(split, local), &level()),
        Err(SetpointReject::Unflyable(SetpointRejection::SplitHorizontal))
    );
    // A body-frame velocity is rotated whole: no ignored axes.
    #[allow(deprecated)]
    let body = MavFrame::MAV_FRAME_BODY_NED;
    assert_eq!(
        setpoint_from_local_ned(&setpoint(partial, body), &level()),
        Err(SetpointReject::Mask(partial))
    );
    let force = type_mask::POSITION_IGNORE | type_mask::VELOCITY_IGNORE | type_mask::FORCE_SET;
    assert!(matches!(
        setpoint_from_local_ned(&setpoint(force, local), &level()),
        Err(SetpointReject::Mask(_))
    ));
    let nothing = type_mask::POSITION_IGNORE | type_mask::VELOCITY_IGNORE | type_mask::ACCELERATION_IGNORE;
    assert!(matches!(
        setpoint_from_local_ned(&setpoint(nothing, local), &level()),
        Err(SetpointReject::Mask(_))
    ));
    assert_eq!(
        setpoint_from_local_ned(&setpoint(type_mask::VELOCITY_ONLY, MavFrame::MAV_FRAME_BODY_FRD), &level()),
        Err(SetpointReject::Frame(12))
    );
    let mut nan = setpoint(type_mask::VELOCITY_ONLY, local);
    nan.vx = f32::NAN;
    assert_eq!(setpoint_from_local_ned(&nan, &level()), Err(SetpointReject::NotFinite));
    // NaN yaw with the yaw bit clear is "no yaw", as in PX4.
    let mut nan_yaw = setpoint(type_mask::VELOCITY_YAW, local);
    nan_yaw.yaw = f32::NAN;
    assert_eq!(setpoint_from_local_ned(&nan_yaw, &level()).unwrap().yaw_rad, None);
}

fn long(command: MavCmd, params: [f32; 7]) -> CommandRequest {
    CommandRequest { command, params, target_system: 1, target_component: 1, frame: None, xy_int: None }
}

#[test]
fn commands_map_like_px4_with_nan_and_zero_params() {
    let nan = [f32::NAN; 7];
    let origin = Geodetic::default();
    let plan = |c, p| plan_command(&long(c, p), &origin);
    use AutopilotCommand as A;
    assert_eq!(
        plan(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        CommandPlan::Autopilot(A::Arm { force: false })
    );
    assert_eq!(
        plan(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        CommandPlan::Autopilot(A::Disarm { force: true })
    );
    assert_eq!(
        plan(MavCmd::MAV_CMD_NAV_TAKEOFF, nan),
        CommandPlan::Autopilot(A::Takeoff { altitude_m: None })
    );
    assert_eq!(
        plan(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7]),
        CommandPlan::Autopilot(A::Takeoff { altitude_m: None })
    );
    let mut amsl = [f32::NAN; 7];
    amsl[6] = 491.0;
    assert_eq!(
        plan(MavCmd::MAV_CMD_NAV_TAKEOFF, amsl),
        CommandPlan::Autopilot(A::Takeoff { altitude_m: Some(3.0) })
    );
    // COMMAND_INT: z in its frame; relative altitude is above home, global is AMSL.
    let int_takeoff = |frame: MavFrame, z: f32| {
        let mut p = [f32::NAN; 7];
        p[6] = z;
        let req = CommandRequest { frame: Some(frame), ..long(MavCmd::MAV_CMD_NAV_TAKEOFF, p) };
        plan_command(&req, &Geodetic::default())
    };
    assert_eq!(
        int_takeoff(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, 10.0),
        CommandPlan::Autopilot(A::Takeoff { altitude_m: Some(10.0) })
    );
    assert_eq!(
        int_takeoff(MavFrame::MAV_FRAME_GLOBAL, 498.0),
        CommandPlan::Autopilot(A::Takeoff { altitude_m: Some(10.0) })
    );
    assert_eq!(plan(MavCmd::MAV_CMD_NAV_LAND, nan), CommandPlan::Autopilot(A::Land));
    let term = |p1| plan(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, [p1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(term(1.0), CommandPlan::Autopilot(A::FlightTermination { terminate: true }));
    assert_eq!(term(0.0), CommandPlan::Autopilot(A::FlightTermination { terminate: false }));
    assert_eq!(term(f32::NAN), CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED));
    assert_eq!(plan(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, nan), CommandPlan::Autopilot(A::ReturnToLaunch));
    // MAVSDK offboard.start() and stop(); pymavlink set_mode('OFFBOARD').
    let mode =
        |p1, p2, p3| plan(MavCmd::MAV_CMD_DO_SET_MODE, [p1, p2, p3, f32::NAN, f32::NAN, f32::NAN, f32::NAN]);
    assert_eq!(mode(129.0, 6.0, 0.0), CommandPlan::Autopilot(A::SetMode(Px4Mode::Offboard)));
    assert_eq!(mode(129.0, 4.0, 3.0), CommandPlan::Autopilot(A::SetMode(Px4Mode::AutoLoiter)));
    assert_eq!(mode(29.0, 6.0, 0.0), CommandPlan::Autopilot(A::SetMode(Px4Mode::Offboard)));
    assert_eq!(mode(0.0, 6.0, 0.0), CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED));
    assert_eq!(mode(1.0, 4.0, 0.0), CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED));
    assert_eq!(
        plan(MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        CommandPlan::RequestMessage { message_id: 148 }
    );
    assert_eq!(
        plan(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [245.0, 200_000.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        CommandPlan::SetMessageInterval { message_id: 245, interval_us: 200_000.0 }
    );
    assert_eq!(
        plan(MavCmd::MAV_CMD_DO_SET_SERVO, nan),
        CommandPlan::Refuse(MavResult::MAV_RESULT_UNSUPPORTED)
    );
    assert_eq!(mode_from_set_mode(1, Px4Mode::AutoLand.custom_mode()), Some(Px4Mode::AutoLand));
    assert_eq!(mode_from_set_mode(0, Px4Mode::AutoLand.custom_mode()), None);
}

#[test]
fn heartbeat_carries_px4_custom_mode_armed_flag_and_state() {
    let mut s = Snapshot::at_rest();
    s.mode = Px4Mode::Offboard;
    s.armed = true;
    let MavMessage::HEARTBEAT(hb) = telemetry::heartbeat(&s) else { panic!() };
    assert_eq!(hb.custom_mode, 393_216);
    // CUSTOM_MODE_ENABLED | AUTO | GUIDED | STABILIZE | SAFETY_ARMED, as PX4 in OFFBOARD.
    assert_eq!(hb.base_mode.bits(), 1 | 4 | 8 | 16 | 128);
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(hb.system_status, MavState::MAV_STATE_ACTIVE);
    s.armed = false;
    s.mode = Px4Mode::AutoLoiter;
    let MavMessage::HEARTBEAT(hb) = telemetry::heartbeat(&s) else { panic!() };
    assert_eq!((hb.custom_mode, hb.base_mode.bits()), (50_593_792, 1 | 4 | 8 | 16));
    assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
    // As PX4: a low-battery warning leaves a flight active; a failsafe that acts is critical
    // while armed; once landed and disarmed the vehicle is standing by again.
    use crate::autopilot::FailsafeAction;
    let state = |armed: bool, failsafe: Option<FailsafeAction>| {
        let s = Snapshot { armed, failsafe, ..Snapshot::at_rest() };
        let MavMessage::HEARTBEAT(hb) = telemetry::heartbeat(&s) else { panic!() };
        hb.system_status
    };
    assert_eq!(state(true, Some(FailsafeAction::Warn)), MavState::MAV_STATE_ACTIVE);
    assert_eq!(state(true, Some(FailsafeAction::Land)), MavState::MAV_STATE_CRITICAL);
    assert_eq!(state(false, Some(FailsafeAction::Land)), MavState::MAV_STATE_STANDBY);
    assert_eq!(state(false, Some(FailsafeAction::Terminate)), MavState::MAV_STATE_FLIGHT_TERMINATION);
}

#[test]
fn prearm_bit_follows_prearm_checks_and_battery_energy_is_in_hectojoules() {
    let mut s = Snapshot::at_rest();
    let prearm = MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
    let MavMessage::SYS_STATUS(st) = telemetry::sys_status(&s) else { panic!() };
    assert!(st.onboard_control_sensors_health.contains(prearm));
    assert_eq!(st.onboard_control_sensors_present_extended.bits(), 0);
    s.prearm_ok = false;
    let MavMessage::SYS_STATUS(st) = telemetry::sys_status(&s) else { panic!() };
    assert!(!st.onboard_control_sensors_health.contains(prearm));
    assert!(st.onboard_control_sensors_present.contains(prearm));
    s.battery.consumed_j = 12_345.0;
    s.battery.consumed_mah = 150.4;
    s.battery.current_a = 9.87;
    let MavMessage::BATTERY_STATUS(b) = telemetry::battery_status(&s) else { panic!() };
    assert_eq!((b.energy_consumed, b.current_consumed, b.current_battery), (123, 150, 987));
}

struct Bench {
    sim: Sim,
    handler: Handler,
    schedule: StreamSchedule,
    out: Vec<Reply>,
}

impl Bench {
    fn new() -> Self {
        Self {
            sim: sim(),
            handler: Handler::new(1, 1, Geodetic::default()),
            schedule: StreamSchedule::new(&StreamRates::default(), 0),
            out: Vec::new(),
        }
    }

    fn send(&mut self, msg: MavMessage) -> Vec<Reply> {
        let header = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
        let item = Decoded::Message { header, version: mavlink::MavlinkVersion::V2, msg };
        self.handler.handle(item, &mut self.sim, &mut self.schedule, 0, &mut self.out);
        std::mem::take(&mut self.out)
    }

    fn command(&mut self, command: MavCmd, p: [f32; 7], target: (u8, u8)) -> Vec<Reply> {
        self.send(MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: target.0,
            target_component: target.1,
            confirmation: 0,
        }))
    }
}

fn ack_of(replies: &[Reply]) -> &COMMAND_ACK_DATA {
    match replies.first() {
        Some(Reply::Message(MavMessage::COMMAND_ACK(a))) => a,
        other => panic!("expected a COMMAND_ACK first, got {other:?}"),
    }
}

#[test]
fn commands_reach_the_autopilot_and_are_acked_to_the_sender() {
    let mut b = Bench::new();
    let r = b.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    let ack = ack_of(&r);
    assert_eq!(
        (ack.command, ack.result),
        (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, MavResult::MAV_RESULT_ACCEPTED)
    );
    assert_eq!((ack.target_system, ack.target_component), (255, 190));
    assert!(b.sim.autopilot().status().armed);
    // OFFBOARD without a setpoint stream is refused by the autopilot, not by the endpoint.
    let r = b.command(MavCmd::MAV_CMD_DO_SET_MODE, [129.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    assert_ne!(ack_of(&r).result, MavResult::MAV_RESULT_ACCEPTED);
    let r = b.command(MavCmd::MAV_CMD_DO_SET_SERVO, [0.0; 7], (1, 1));
    assert_eq!(ack_of(&r).result, MavResult::MAV_RESULT_UNSUPPORTED);
    let r = b.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    assert_eq!(r.get(1), Some(&Reply::AutopilotVersion));
    // A command for another system is neither executed nor answered.
    let r = b.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7], (42, 1));
    assert!(r.is_empty());
    assert!(b.sim.autopilot().status().armed);
    let c = b.handler.counters;
    assert_eq!((c.commands, c.commands_accepted, c.commands_unsupported, c.foreign_target), (4, 2, 1, 1));
}

#[test]
fn setpoints_reach_the_autopilot_and_bad_ones_are_counted() {
    let mut b = Bench::new();
    let mut sp = setpoint(type_mask::VELOCITY_ONLY, MavFrame::MAV_FRAME_LOCAL_NED);
    sp.target_system = 0;
    sp.target_component = 0; // pymavlink scripts often broadcast
    for _ in 0..3 {
        assert!(b.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp.clone())).is_empty());
    }
    b.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(setpoint(0, MavFrame::MAV_FRAME_BODY_FRD)));
    assert_eq!(b.sim.autopilot().status().offboard_setpoints_received, 3);
    assert_eq!((b.handler.counters.setpoints_accepted, b.handler.counters.setpoints_rejected), (3, 1));
}

#[test]
fn params_are_read_set_and_listed_with_count_and_index() {
    let mut b = Bench::new();
    let count = b.sim.autopilot().params().len();
    let r = b.send(MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    assert_eq!(r.len(), count);
    for (i, reply) in r.iter().enumerate() {
        let Reply::Message(MavMessage::PARAM_VALUE(p)) = reply else { panic!() };
        assert_eq!((usize::from(p.param_index), usize::from(p.param_count)), (i, count));
    }
    let set = |value: f32, param_type| {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: param_id("COM_OBL_RC_ACT"),
            param_type,
        })
    };
    let r = b.send(set(f32::from_bits(4), MavParamType::MAV_PARAM_TYPE_INT32));
    let Some(Reply::Message(MavMessage::PARAM_VALUE(p))) = r.first() else { panic!("{r:?}") };
    assert_eq!((p.param_value.to_bits(), p.param_type), (4, MavParamType::MAV_PARAM_TYPE_INT32));
    assert_eq!(b.sim.autopilot().params().get("COM_OBL_RC_ACT"), Some(ParamValue::I32(4)));
    let read = MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: param_id("NO_SUCH_PARAM"),
    });
    assert!(b.send(read).is_empty());
    assert_eq!(b.handler.counters.param_errors, 1);
    assert_eq!(param_name(&param_id("COM_OF_LOSS_T")).as_deref(), Some("COM_OF_LOSS_T"));
}

#[test]
#[allow(deprecated)] // SET_MODE is deprecated but still sent by pymavlink and MAVProxy
fn command_int_and_set_mode_message_work_like_command_long() {
    let mut b = Bench::new();
    let int = |command, p1: f32, p2: f32| {
        MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: p1,
            param2: p2,
            param3: f32::NAN,
            param4: f32::NAN,
            x: 0,
            y: 0,
            z: f32::NAN,
            command,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            current: 0,
            autocontinue: 0,
        })
    };
    let r = b.send(int(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0));
    assert_eq!(ack_of(&r).result, MavResult::MAV_RESULT_ACCEPTED);
    assert!(b.sim.autopilot().status().armed);
    let r = b.send(int(MavCmd::MAV_CMD_NAV_TAKEOFF, f32::NAN, f32::NAN));
    assert_eq!(ack_of(&r).result, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(b.sim.autopilot().status().mode, Px4Mode::AutoTakeoff);
    let set_mode = MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: Px4Mode::AutoLand.custom_mode(),
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    let r = b.send(set_mode);
    let ack = ack_of(&r);
    assert_eq!((ack.command, ack.result), (MavCmd::MAV_CMD_DO_SET_MODE, MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(b.sim.autopilot().status().mode, Px4Mode::AutoLand);
    assert_eq!(b.handler.counters.set_mode_messages, 1);
}

#[test]
fn set_message_interval_and_request_message_use_the_link_schedule() {
    let mut b = Bench::new();
    let r =
        b.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [245.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    assert_eq!(ack_of(&r).result, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(b.schedule.interval_of(super::streams::Stream::ExtendedSysState), Some(100_000));
    let r =
        b.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [9999.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    assert_eq!(ack_of(&r).result, MavResult::MAV_RESULT_FAILED, "PX4: no such stream");
    let r = b.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    assert_eq!(ack_of(&r).result, MavResult::MAV_RESULT_FAILED, "the HEARTBEAT stays on");
    assert_eq!(b.schedule.interval_of(super::streams::Stream::Heartbeat), Some(1_000_000));
    let r = b.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    assert_eq!(r.get(1), Some(&Reply::Stream(super::streams::Stream::HomePosition)));
    let r = b.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [395.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], (1, 1));
    assert_eq!(ack_of(&r).result, MavResult::MAV_RESULT_DENIED, "PX4: no such stream");
    assert_eq!(r.len(), 1);
}

#[test]
fn mission_downloads_get_an_empty_plan_and_uploads_a_refusal() {
    let mut b = Bench::new();
    for mission_type in [MavMissionType::MAV_MISSION_TYPE_MISSION, MavMissionType::MAV_MISSION_TYPE_FENCE] {
        let out = b.send(MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type,
        }));
        let [Reply::Message(MavMessage::MISSION_COUNT(c))] = out.as_slice() else { panic!("{out:?}") };
        assert_eq!(
            (c.count, c.mission_type, c.target_system, c.target_component),
            (0, mission_type, 255, 190)
        );
    }
    let out = b.send(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 3,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }));
    let [Reply::Message(MavMessage::MISSION_ACK(a))] = out.as_slice() else { panic!("{out:?}") };
    assert_eq!(a.mavtype, MavMissionResult::MAV_MISSION_UNSUPPORTED);
    assert_eq!(b.handler.counters.mission_requests, 3);
}

#[test]
fn a_datagram_of_list_requests_queues_a_bounded_number_of_replies() {
    let mut b = Bench::new();
    let count = b.sim.autopilot().params().len();
    let header = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
    // 4 600 requests, as one 64 KB datagram can hold, handled into one reply list.
    for _ in 0..4600 {
        let msg =
            MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA { target_system: 1, target_component: 1 });
        let item = Decoded::Message { header, version: mavlink::MavlinkVersion::V2, msg };
        b.handler.handle(item, &mut b.sim, &mut b.schedule, 0, &mut b.out);
    }
    let lists = super::handler::MAX_REPLIES_PER_DATAGRAM / count;
    assert_eq!(b.out.len(), lists * count);
    assert_eq!(b.handler.counters.param_lists_refused, 4600 - lists as u64);
}

#[test]
fn reposition_maps_coordinates_to_local_ned_and_keeps_what_is_not_given() {
    let origin = Geodetic::default();
    let here = origin.offset_ned(&Vector3::new(10.0, -5.0, -7.0));
    // MAVSDK's goto_location: COMMAND_INT, global frame (AMSL), x/y in 1e-7 degrees.
    let req = CommandRequest {
        frame: Some(MavFrame::MAV_FRAME_GLOBAL),
        xy_int: Some((here.lat_e7(), here.lon_e7())),
        ..long(
            MavCmd::MAV_CMD_DO_REPOSITION,
            [-1.0, 1.0, 0.0, std::f32::consts::FRAC_PI_2, 0.0, 0.0, here.alt_amsl_m as f32],
        )
    };
    let CommandPlan::Autopilot(AutopilotCommand::Reposition { target_ned, yaw_rad, speed_m_s }) =
        plan_command(&req, &origin)
    else {
        panic!()
    };
    assert!((target_ned - Vector3::new(10.0, -5.0, -7.0)).norm() < 0.02, "{target_ned}");
    assert_eq!((yaw_rad, speed_m_s), (Some(f64::from(std::f32::consts::FRAC_PI_2)), None), "yaw in radians");
    // Relative altitude only (no position: INT32_MAX), at 2 m/s.
    let req = CommandRequest {
        frame: Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT),
        xy_int: Some((i32::MAX, i32::MAX)),
        ..long(MavCmd::MAV_CMD_DO_REPOSITION, [2.0, 1.0, 0.0, f32::NAN, 0.0, 0.0, 12.0])
    };
    let CommandPlan::Autopilot(AutopilotCommand::Reposition { target_ned, yaw_rad, speed_m_s }) =
        plan_command(&req, &origin)
    else {
        panic!()
    };
    assert!(target_ned.x.is_nan() && target_ned.y.is_nan() && (target_ned.z + 12.0).abs() < 1e-4);
    assert_eq!((yaw_rad, speed_m_s), (None, Some(2.0)));
    // Off the globe, or infinite: denied.
    let bad = long(MavCmd::MAV_CMD_DO_REPOSITION, [-1.0, 1.0, 0.0, 0.0, 95.0, 8.0, 500.0]);
    assert_eq!(plan_command(&bad, &origin), CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED));
    let bad = long(MavCmd::MAV_CMD_DO_REPOSITION, [-1.0, 1.0, 0.0, 0.0, 47.0, 8.0, f32::INFINITY]);
    assert_eq!(plan_command(&bad, &origin), CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED));
    // Terrain heights and local frames: refused, not read as AMSL coordinates.
    for frame in [MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT, MavFrame::MAV_FRAME_LOCAL_NED] {
        let req = CommandRequest { frame: Some(frame), ..req };
        assert_eq!(
            plan_command(&req, &origin),
            CommandPlan::Refuse(MavResult::MAV_RESULT_DENIED),
            "{frame:?}"
        );
    }
}

#[test]
fn global_int_setpoints_become_local_positions() {
    let origin = Geodetic::default();
    let p = origin.offset_ned(&Vector3::new(30.0, -20.0, -4.0));
    let global = |frame, alt: f32| SET_POSITION_TARGET_GLOBAL_INT_DATA {
        time_boot_ms: 0,
        lat_int: p.lat_e7(),
        lon_int: p.lon_e7(),
        alt,
        vx: 0.0,
        vy: 0.0,
        vz: 0.0,
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: 0.5,
        yaw_rate: 0.0,
        type_mask: PositionTargetTypemask::from_bits_retain(type_mask::POSITION_YAW),
        target_system: 1,
        target_component: 1,
        coordinate_frame: frame,
    };
    // AMSL, and above home (MAVSDK's set_position_global uses the relative frame).
    for sp in
        [global(MavFrame::MAV_FRAME_GLOBAL, 492.0), global(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, 4.0)]
    {
        let out = setpoint_from_global_int(&sp, &origin).unwrap();
        let pos = out.pos_ned.unwrap();
        assert!((pos - Vector3::new(30.0, -20.0, -4.0)).norm() < 0.02, "{pos}");
        assert_eq!(out.yaw_rad, Some(f64::from(0.5f32)));
    }
    // Terrain altitude is not known here.
    let terrain = global(MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT, 4.0);
    assert_eq!(setpoint_from_global_int(&terrain, &origin), Err(SetpointReject::Frame(10)));
    // Through the handler, into the autopilot's stream.
    let mut b = Bench::new();
    b.send(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(global(MavFrame::MAV_FRAME_GLOBAL, 492.0)));
    assert_eq!(b.handler.counters.setpoints_accepted, 1);
}

#[test]
fn attitude_targets_map_like_px4() {
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
    let c = q.coords; // (x, y, z, w)
    let target = |mask: u8, thrust: f32| SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: 0,
        q: [c.w as f32, c.x as f32, c.y as f32, c.z as f32],
        body_roll_rate: 0.1,
        body_pitch_rate: 0.2,
        body_yaw_rate: 0.3,
        thrust,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::from_bits_retain(mask),
        thrust_body: [0.0; 3],
    };
    // MAVSDK's set_attitude: attitude and thrust, rates ignored.
    let sp = setpoint_from_attitude_target(&target(0b0000_0111, 0.6)).unwrap();
    let a = sp.attitude.unwrap();
    assert!(a.att_frd_to_ned.unwrap().angle_to(&q) < 1e-6);
    assert_eq!((a.rates_frd, a.thrust_frac), (Vector3::zeros(), f64::from(0.6f32)));
    // set_attitude_rate: rates and thrust, attitude ignored.
    let sp = setpoint_from_attitude_target(&target(0b1000_0000, 0.5)).unwrap();
    let a = sp.attitude.unwrap();
    assert!(a.att_frd_to_ned.is_none());
    assert!((a.rates_frd - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-6);
    // Refused: nothing used, no throttle, a thrust above 1, a broken quaternion.
    assert!(setpoint_from_attitude_target(&target(0b1000_0111, 0.5)).is_err());
    assert!(setpoint_from_attitude_target(&target(0b0100_0111, 0.5)).is_err());
    assert_eq!(
        setpoint_from_attitude_target(&target(0b0000_0111, 1.5)),
        Err(SetpointReject::Unflyable(SetpointRejection::BadAttitude))
    );
    let mut broken = target(0b0000_0111, 0.5);
    broken.q = [0.0; 4];
    assert_eq!(setpoint_from_attitude_target(&broken), Err(SetpointReject::NotFinite));
    // Through the handler, into the autopilot's stream.
    let mut b = Bench::new();
    b.send(MavMessage::SET_ATTITUDE_TARGET(target(0b0000_0111, 0.6)));
    b.send(MavMessage::SET_ATTITUDE_TARGET(broken));
    assert_eq!((b.handler.counters.setpoints_accepted, b.handler.counters.setpoints_rejected), (1, 1));
}
