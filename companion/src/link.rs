//! The MAVLink link to the autopilot.
//!
//! [`AutopilotTracker`] is the pure core: fed decoded HEARTBEATs and clock ticks (time is an
//! argument), it knows whether the link is up, whether the vehicle is armed and which PX4
//! mode it is in, and reports changes as [`LinkEvent`]s. [`parse_datagram`] turns one UDP
//! datagram into MAVLink messages, counting what it had to throw away. The socket loop lives
//! in [`crate::daemon`].

use mavlink::dialects::common::{MavAutopilot, MavMessage, MavModeFlag};
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion};
use neuronav_protocol::px4::Px4Mode;

/// What the companion currently knows of the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AutopilotView {
    pub armed: bool,
    /// `None` when the autopilot reports a custom mode PX4 does not define.
    pub mode: Option<Px4Mode>,
    pub custom_mode: u32,
}

/// A change worth logging or acting on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkEvent {
    /// First HEARTBEAT after start or after a loss.
    Connected(AutopilotView),
    ModeChanged {
        from: Option<Px4Mode>,
        to: Option<Px4Mode>,
    },
    ArmedChanged {
        armed: bool,
    },
    /// No HEARTBEAT for longer than the timeout.
    Lost,
}

/// Counters of everything the link received, kept or dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    pub datagrams: u64,
    pub messages: u64,
    pub heartbeats: u64,
    /// Datagrams in which no valid MAVLink v2 frame was found (garbage, bad CRC, truncated).
    pub garbage_datagrams: u64,
    /// Valid frames from systems other than the followed autopilot.
    pub foreign_messages: u64,
    /// CRC-valid frames whose payload the dialect cannot decode (e.g. an enum value newer
    /// than it); skipped, the rest of their datagram still read.
    pub undecodable_messages: u64,
    /// Times the followed autopilot's HEARTBEAT stopped for longer than the timeout.
    pub losses: u64,
}

/// Follows one autopilot's HEARTBEATs.
#[derive(Debug, Clone)]
pub struct AutopilotTracker {
    autopilot_system_id: u8,
    timeout_s: f64,
    last_heartbeat_s: Option<f64>,
    view: Option<AutopilotView>,
    counters: LinkCounters,
}

impl AutopilotTracker {
    pub fn new(autopilot_system_id: u8, timeout_s: f64) -> Self {
        Self {
            autopilot_system_id,
            timeout_s,
            last_heartbeat_s: None,
            view: None,
            counters: LinkCounters::default(),
        }
    }

    /// The autopilot as last seen, `None` while the link is down.
    pub fn view(&self) -> Option<AutopilotView> {
        self.view
    }

    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// Feed one decoded message received at `t_s`, appending the changes it caused to
    /// `events`; true if it was a HEARTBEAT of the followed autopilot.
    pub fn on_message(
        &mut self,
        t_s: f64,
        header: &MavHeader,
        msg: &MavMessage,
        events: &mut Vec<LinkEvent>,
    ) -> bool {
        self.counters.messages += 1;
        if header.system_id != u32::from(self.autopilot_system_id) {
            self.counters.foreign_messages += 1;
            return false;
        }
        let MavMessage::HEARTBEAT(hb) = msg else { return false };
        // Only the autopilot component counts (MAVSDK's rule): a camera or gimbal on the
        // same system also sends HEARTBEATs.
        if hb.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID {
            return false;
        }
        self.counters.heartbeats += 1;
        self.last_heartbeat_s = Some(t_s);
        let now = AutopilotView {
            armed: hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
            mode: Px4Mode::from_custom_mode(hb.custom_mode).ok(),
            custom_mode: hb.custom_mode,
        };
        match self.view.replace(now) {
            None => events.push(LinkEvent::Connected(now)),
            Some(before) => {
                if before.mode != now.mode || before.custom_mode != now.custom_mode {
                    events.push(LinkEvent::ModeChanged { from: before.mode, to: now.mode });
                }
                if before.armed != now.armed {
                    events.push(LinkEvent::ArmedChanged { armed: now.armed });
                }
            }
        }
        true
    }

    /// Advance the clock to `t_s`; reports [`LinkEvent::Lost`] once when the HEARTBEAT stops.
    pub fn on_tick(&mut self, t_s: f64) -> Option<LinkEvent> {
        let last = self.last_heartbeat_s?;
        if self.view.is_some() && t_s - last > self.timeout_s {
            self.view = None;
            self.counters.losses += 1;
            return Some(LinkEvent::Lost);
        }
        None
    }

    /// Count one received datagram, as [`parse_datagram`] found it.
    pub fn count_datagram(&mut self, parsed: Parsed) {
        self.counters.datagrams += 1;
        self.counters.undecodable_messages += parsed.undecodable as u64;
        if parsed.valid == 0 {
            self.counters.garbage_datagrams += 1;
        }
    }
}

/// What [`parse_datagram`] found in one datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Parsed {
    /// Frames decoded.
    pub valid: usize,
    /// CRC-valid frames whose payload did not decode (skipped).
    pub undecodable: usize,
}

/// Decode every valid MAVLink v2 frame in one datagram into `out` (cleared first). Bytes
/// that are not a valid frame (garbage, bad CRC, unknown message ids) are skipped, and so is
/// a CRC-valid frame whose payload does not decode: the frames after it are still read.
pub fn parse_datagram(bytes: &[u8], out: &mut Vec<(MavHeader, MavMessage)>) -> Parsed {
    out.clear();
    let mut reader = MavlinkReader::new(bytes);
    let mut undecodable = 0;
    // The reader resynchronises on the next start byte after a bad frame, consumes a frame
    // it could not decode, and reports the end of input as an I/O error. Every call
    // consumes at least one byte: the bound only guards against a reader that would not.
    for _ in 0..=bytes.len() {
        match reader.read_message::<MavMessage>(MavlinkVersion::V2) {
            Ok(frame) => out.push(frame),
            Err(MessageReadError::Parse(_)) => undecodable += 1,
            Err(_) => break,
        }
    }
    Parsed { valid: out.len(), undecodable }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{HEARTBEAT_DATA, MavState, MavType};

    fn heartbeat(custom_mode: u32, armed: bool) -> MavMessage {
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: base,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    fn frame(sys: u32, msg: &MavMessage) -> Vec<u8> {
        let mut buf = Vec::new();
        let header = MavHeader { system_id: sys, component_id: 1, sequence: 0 };
        mavlink::write_v2_msg(&mut buf, header, msg).unwrap();
        buf
    }

    #[test]
    fn tracks_connect_mode_arm_and_loss() {
        let mut t = AutopilotTracker::new(1, 3.0);
        let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        let mut ev = Vec::new();
        t.on_message(0.0, &h, &heartbeat(Px4Mode::AutoLoiter.custom_mode(), false), &mut ev);
        assert_eq!(
            ev,
            vec![LinkEvent::Connected(AutopilotView {
                armed: false,
                mode: Some(Px4Mode::AutoLoiter),
                custom_mode: 50_593_792
            })]
        );
        ev.clear();
        t.on_message(1.0, &h, &heartbeat(Px4Mode::Offboard.custom_mode(), true), &mut ev);
        assert_eq!(
            ev,
            vec![
                LinkEvent::ModeChanged { from: Some(Px4Mode::AutoLoiter), to: Some(Px4Mode::Offboard) },
                LinkEvent::ArmedChanged { armed: true },
            ]
        );
        assert_eq!(t.on_tick(3.9), None);
        assert_eq!(t.on_tick(4.1), Some(LinkEvent::Lost));
        assert_eq!(t.on_tick(5.0), None, "loss is reported once");
        assert_eq!(t.view(), None);
        assert_eq!(t.counters().losses, 1);
    }

    #[test]
    fn other_systems_are_counted_not_followed() {
        let mut t = AutopilotTracker::new(1, 3.0);
        let mut ev = Vec::new();
        let h = MavHeader { system_id: 7, component_id: 1, sequence: 0 };
        t.on_message(0.0, &h, &heartbeat(0, false), &mut ev);
        assert!(ev.is_empty());
        assert_eq!(t.counters().foreign_messages, 1);
        assert_eq!(t.view(), None);
    }

    #[test]
    fn datagram_parser_keeps_valid_frames_around_garbage() {
        let hb = heartbeat(Px4Mode::Offboard.custom_mode(), true);
        let mut bytes = vec![0xFD, 0x09, 0x00, 0x13, 0x37];
        bytes.extend(frame(1, &hb));
        let mut corrupt = frame(1, &hb);
        let n = corrupt.len();
        corrupt[n - 1] ^= 0xFF; // bad CRC
        bytes.extend(corrupt);
        bytes.extend(frame(1, &hb));
        let mut out = Vec::new();
        parse_datagram(&bytes, &mut out);
        assert_eq!(out.len(), 2, "two valid frames survive, the corrupt one is dropped");
        parse_datagram(&[0xFF; 64], &mut out);
        assert!(out.is_empty());
    }

    /// A CRC-valid frame the dialect cannot decode (a MAV_TYPE newer than it) is skipped and
    /// counted; the HEARTBEAT after it in the same datagram still arrives.
    #[test]
    fn an_undecodable_frame_does_not_hide_the_rest_of_its_datagram() {
        let hb = heartbeat(Px4Mode::Offboard.custom_mode(), true);
        let mut odd = frame(1, &hb);
        odd[10 + 4] = 250; // payload byte 4: mavtype
        let len = odd.len();
        let crc = mavlink::calculate_crc(&odd[1..len - 2], 50); // HEARTBEAT's CRC_EXTRA
        odd[len - 2..].copy_from_slice(&crc.to_le_bytes());
        let mut bytes = odd;
        bytes.extend(frame(1, &hb));
        let mut out = Vec::new();
        assert_eq!(parse_datagram(&bytes, &mut out), Parsed { valid: 1, undecodable: 1 });
        assert_eq!(out[0].1, hb);
        let mut t = AutopilotTracker::new(1, 3.0);
        t.count_datagram(Parsed { valid: 1, undecodable: 1 });
        assert_eq!((t.counters().undecodable_messages, t.counters().garbage_datagrams), (1, 0));
    }
}
