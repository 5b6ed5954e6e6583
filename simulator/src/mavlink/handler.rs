//! Turns decoded incoming messages into autopilot calls and replies, PX4 style.
//!
//! [`Handler::handle`] takes one [`Decoded`] item, applies it to anything implementing
//! [`AutopilotPort`] (the simulator, in practice) and the link's [`StreamSchedule`], and
//! pushes the replies (COMMAND_ACK, PARAM_VALUE, requested messages) into a buffer the
//! link sends. Everything it does not act on is counted in [`HandlerCounters`]. No sockets.

use mavlink::dialects::common::{
    COMMAND_ACK_DATA, MISSION_ACK_DATA, MISSION_COUNT_DATA, MavCmd, MavMessage, MavMissionResult, MavResult,
};
use mavlink::{MavHeader, Message};
use nalgebra::UnitQuaternion;
use tracing::debug;

use super::codec::Decoded;
use super::geo::Geodetic;
use super::inbound::{
    CommandPlan, CommandRequest, SetpointReject, mav_result, mode_from_set_mode, plan_command,
    setpoint_from_attitude_target, setpoint_from_global_int, setpoint_from_local_ned,
};
use super::params::{decode_set_value, param_name, param_value, param_value_at, param_value_named};
use super::streams::{IntervalError, Stream, StreamSchedule};
use crate::autopilot::{
    AutopilotCommand, CommandOutcome, OffboardSetpoint, ParamError, ParamTable, ParamValue,
};

/// Most replies a datagram's `PARAM_REQUEST_LIST`s may queue: a list is ~100 replies, and one
/// 64 KB datagram can hold 4 600 list requests. (Every other request is answered with one or
/// two messages, so a datagram's replies stay within a few thousand.)
pub const MAX_REPLIES_PER_DATAGRAM: usize = 2048;

/// What the endpoint needs from the autopilot side.
pub trait AutopilotPort {
    fn command(&mut self, cmd: AutopilotCommand) -> CommandOutcome;
    fn set_offboard_setpoint(&mut self, sp: OffboardSetpoint);
    fn params(&self) -> &ParamTable;
    fn set_param(&mut self, name: &str, value: ParamValue) -> Result<ParamValue, ParamError>;
    /// The vehicle's attitude now (body FRD to local NED), for body-frame setpoints.
    fn att_frd_to_ned(&self) -> UnitQuaternion<f64>;
}

/// A reply to send on the link the request came from.
// Kept inline (no Box) so that replies go through a reused buffer without allocating.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    Message(MavMessage),
    /// The current value of a stream (built from the latest snapshot by the link).
    Stream(Stream),
    AutopilotVersion,
    /// COMMAND_ACK for a command id outside the dialect.
    RawAck {
        command: u16,
        result: MavResult,
        target_system: u8,
        target_component: u8,
    },
}

/// Counts of what incoming traffic did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HandlerCounters {
    pub commands: u64,
    pub commands_accepted: u64,
    /// Commands answered `MAV_RESULT_UNSUPPORTED` (including ids outside the dialect).
    pub commands_unsupported: u64,
    /// Commands answered denied, temporarily rejected or failed.
    pub commands_refused: u64,
    pub set_mode_messages: u64,
    pub setpoints_accepted: u64,
    /// SET_POSITION_TARGET_LOCAL_NED refused for frame, type_mask or non-finite values.
    pub setpoints_rejected: u64,
    pub param_requests: u64,
    pub param_sets: u64,
    /// Parameter reads/sets naming a parameter that does not exist, or a bad value.
    pub param_errors: u64,
    /// Messages addressed to another system or component.
    pub foreign_target: u64,
    /// Heartbeats from peers (ground stations, companions).
    pub peer_heartbeats: u64,
    /// PARAM_REQUEST_LISTs not answered: their datagram had already asked for
    /// [`MAX_REPLIES_PER_DATAGRAM`] replies.
    pub param_lists_refused: u64,
    /// Mission, fence or rally downloads (answered: empty) and uploads (refused).
    pub mission_requests: u64,
    /// Valid messages the autopilot has no use for.
    pub ignored: u64,
}

/// Per-endpoint message handler.
#[derive(Debug, Clone)]
pub struct Handler {
    system_id: u8,
    component_id: u8,
    /// Geodetic point of the local frame's origin.
    origin: Geodetic,
    pub counters: HandlerCounters,
}

impl Handler {
    pub fn new(system_id: u8, component_id: u8, origin: Geodetic) -> Self {
        Self { system_id, component_id, origin, counters: HandlerCounters::default() }
    }

    /// Whether a target (system, component) pair addresses this autopilot (0 = broadcast).
    /// PX4 executes broadcast commands only for a few requests (capabilities, protocol
    /// version) and answers commands for other systems with FAILED; this simulator, the only
    /// vehicle on its links, executes broadcast commands and ignores other systems' silently.
    fn for_us(&self, target_system: Option<u8>, target_component: Option<u8>) -> bool {
        let sys_ok = target_system.is_none_or(|t| t == 0 || t == self.system_id);
        let comp_ok = target_component.is_none_or(|t| t == 0 || t == self.component_id);
        sys_ok && comp_ok
    }

    /// Handles one decoded item at simulated time `now_us`.
    pub fn handle(
        &mut self,
        item: Decoded,
        port: &mut impl AutopilotPort,
        schedule: &mut StreamSchedule,
        now_us: u64,
        out: &mut Vec<Reply>,
    ) {
        match item {
            Decoded::UnknownCommand { header, command, target_system, target_component } => {
                if !self.for_us(Some(target_system), Some(target_component)) {
                    self.counters.foreign_target += 1;
                    return;
                }
                self.counters.commands += 1;
                self.counters.commands_unsupported += 1;
                debug!(command, "unknown command id: unsupported");
                out.push(Reply::RawAck {
                    command,
                    result: MavResult::MAV_RESULT_UNSUPPORTED,
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                });
            }
            Decoded::Message { header, msg, .. } => {
                if header.system_id == u32::from(self.system_id) && header.component_id == self.component_id {
                    // Our own traffic looped back (e.g. a broadcast address).
                    self.counters.ignored += 1;
                    return;
                }
                if !self.for_us(msg.target_system_id(), msg.target_component_id()) {
                    self.counters.foreign_target += 1;
                    return;
                }
                self.handle_message(header, msg, port, schedule, now_us, out);
            }
        }
    }

    // SET_MODE is deprecated in favour of DO_SET_MODE but pymavlink and MAVProxy still send it.
    #[allow(deprecated)]
    fn handle_message(
        &mut self,
        header: MavHeader,
        msg: MavMessage,
        port: &mut impl AutopilotPort,
        schedule: &mut StreamSchedule,
        now_us: u64,
        out: &mut Vec<Reply>,
    ) {
        match msg {
            MavMessage::HEARTBEAT(_) => self.counters.peer_heartbeats += 1,
            MavMessage::COMMAND_LONG(c) => {
                let req = CommandRequest::from_long(&c);
                self.command(header, &req, port, schedule, now_us, out);
            }
            MavMessage::COMMAND_INT(c) => {
                let req = CommandRequest::from_int(&c);
                self.command(header, &req, port, schedule, now_us, out);
            }
            MavMessage::SET_MODE(m) => {
                self.counters.set_mode_messages += 1;
                let outcome = match mode_from_set_mode(m.base_mode.bits(), m.custom_mode) {
                    Some(mode) => port.command(AutopilotCommand::SetMode(mode)),
                    None => CommandOutcome::Denied(format!("unknown custom mode {}", m.custom_mode)),
                };
                debug!(custom_mode = m.custom_mode, ?outcome, "SET_MODE");
                out.push(ack(header, MavCmd::MAV_CMD_DO_SET_MODE, mav_result(&outcome)));
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                let setpoint = setpoint_from_local_ned(&sp, &port.att_frd_to_ned());
                self.offboard_setpoint(setpoint, port);
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(sp) => {
                let setpoint = setpoint_from_global_int(&sp, &self.origin);
                self.offboard_setpoint(setpoint, port);
            }
            MavMessage::SET_ATTITUDE_TARGET(sp) => {
                let setpoint = setpoint_from_attitude_target(&sp);
                self.offboard_setpoint(setpoint, port);
            }
            MavMessage::PARAM_REQUEST_LIST(_) => {
                self.counters.param_requests += 1;
                let table = port.params();
                // One datagram of 14-byte requests would otherwise queue thousands of lists.
                if out.len() + table.len() > MAX_REPLIES_PER_DATAGRAM {
                    self.counters.param_lists_refused += 1;
                    return;
                }
                out.extend((0..table.len()).filter_map(|i| param_value_at(table, i)).map(Reply::Message));
            }
            MavMessage::PARAM_REQUEST_READ(r) => {
                self.counters.param_requests += 1;
                let table = port.params();
                let reply = if r.param_index >= 0 {
                    param_value_at(table, r.param_index as usize)
                } else {
                    param_name(&r.param_id).and_then(|n| param_value_named(table, &n))
                };
                match reply {
                    Some(m) => out.push(Reply::Message(m)),
                    None => self.counters.param_errors += 1,
                }
            }
            MavMessage::PARAM_SET(s) => {
                self.counters.param_sets += 1;
                let Some(name) = param_name(&s.param_id) else {
                    self.counters.param_errors += 1;
                    return;
                };
                let Some(current) = port.params().get(&name) else {
                    self.counters.param_errors += 1;
                    debug!(%name, "PARAM_SET for unknown parameter");
                    return;
                };
                let value = match decode_set_value(current, s.param_value) {
                    Some(v) => match port.set_param(&name, v) {
                        Ok(v) => v,
                        Err(e) => {
                            self.counters.param_errors += 1;
                            debug!(%name, error = %e, "PARAM_SET refused");
                            current
                        }
                    },
                    None => {
                        self.counters.param_errors += 1;
                        current
                    }
                };
                // PX4 answers every PARAM_SET with the value now in force.
                let table = port.params();
                if let Some(index) = table.index_of(&name) {
                    out.push(Reply::Message(param_value(&name, value, index, table.len())));
                }
            }
            // No mission engine: the vehicle holds no mission, fence or rally points, and says
            // so as PX4 does for an empty plan, so that a ground station's download on
            // connect completes at once instead of retrying until it times out; an upload is
            // refused with a MISSION_ACK.
            MavMessage::MISSION_REQUEST_LIST(r) => {
                self.counters.mission_requests += 1;
                out.push(Reply::Message(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: 0,
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                    mission_type: r.mission_type,
                    opaque_id: 0,
                })));
            }
            MavMessage::MISSION_COUNT(c) => {
                self.counters.mission_requests += 1;
                out.push(Reply::Message(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
                    target_system: header.system_id as u8,
                    target_component: header.component_id,
                    mavtype: MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    mission_type: c.mission_type,
                    opaque_id: 0,
                })));
            }
            _ => self.counters.ignored += 1,
        }
    }

    fn offboard_setpoint(
        &mut self,
        setpoint: Result<OffboardSetpoint, SetpointReject>,
        port: &mut impl AutopilotPort,
    ) {
        match setpoint {
            Ok(setpoint) => {
                self.counters.setpoints_accepted += 1;
                port.set_offboard_setpoint(setpoint);
            }
            Err(reason) => {
                self.counters.setpoints_rejected += 1;
                debug!(?reason, "setpoint rejected");
            }
        }
    }

    fn command(
        &mut self,
        header: MavHeader,
        req: &CommandRequest,
        port: &mut impl AutopilotPort,
        schedule: &mut StreamSchedule,
        now_us: u64,
        out: &mut Vec<Reply>,
    ) {
        self.counters.commands += 1;
        let (result, follow_up) = match plan_command(req, &self.origin) {
            CommandPlan::Autopilot(cmd) => {
                let outcome = port.command(cmd);
                debug!(?cmd, ?outcome, "command");
                (mav_result(&outcome), None)
            }
            CommandPlan::RequestMessage { message_id } => match message_id {
                148 => (MavResult::MAV_RESULT_ACCEPTED, Some(Reply::AutopilotVersion)),
                id => match Stream::from_message_id(id) {
                    Some(s) => (MavResult::MAV_RESULT_ACCEPTED, Some(Reply::Stream(s))),
                    // PX4 denies a message it has no stream for.
                    None => (MavResult::MAV_RESULT_DENIED, None),
                },
            },
            CommandPlan::SetMessageInterval { message_id, interval_us } => {
                match schedule.set_interval(message_id, interval_us, now_us) {
                    Ok(()) => (MavResult::MAV_RESULT_ACCEPTED, None),
                    Err(IntervalError::NotStreamed | IntervalError::Heartbeat) => {
                        (MavResult::MAV_RESULT_FAILED, None)
                    }
                    Err(IntervalError::BadInterval) => (MavResult::MAV_RESULT_DENIED, None),
                }
            }
            CommandPlan::SendCapabilities => (MavResult::MAV_RESULT_ACCEPTED, Some(Reply::AutopilotVersion)),
            CommandPlan::Refuse(r) => (r, None),
        };
        match result {
            MavResult::MAV_RESULT_ACCEPTED => self.counters.commands_accepted += 1,
            MavResult::MAV_RESULT_UNSUPPORTED => self.counters.commands_unsupported += 1,
            _ => self.counters.commands_refused += 1,
        }
        out.push(ack(header, req.command, result));
        out.extend(follow_up);
    }
}

/// COMMAND_ACK addressed to the sender of `header`.
pub fn ack(header: MavHeader, command: MavCmd, result: MavResult) -> Reply {
    Reply::Message(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: header.system_id as u8,
        target_component: header.component_id,
    }))
}
