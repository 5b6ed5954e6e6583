//! Datagram decoding and frame encoding: bytes ↔ rust-mavlink `common` messages.
//!
//! A UDP datagram may hold any number of MAVLink 1 or 2 frames, and anything else a broken
//! or hostile peer sends. [`decode_datagram`] scans it, validates each candidate frame with
//! rust-mavlink (CRC with the dialect's CRC_EXTRA, payload parse) and hands every good
//! message to a callback. Everything else is skipped and counted in [`DecodeCounters`];
//! nothing here can panic on any input. [`FrameEncoder`] serialises outgoing messages as
//! MAVLink 2 from one system/component with a per-link sequence number.
//!
//! This module knows nothing of sockets, the autopilot or what a message means.

use mavlink::consts::{self, v2};
use mavlink::dialects::common::{COMMAND_ACK_DATA, MavMessage, MavResult};
use mavlink::{
    MAV_STX, MAV_STX_V2, MAVLinkV1MessageRaw, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message,
    MessageData, calculate_crc,
};

/// Why bytes of a datagram were not turned into messages, and how much good traffic there was.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeCounters {
    /// Datagrams received.
    pub datagrams: u64,
    /// Frames that passed CRC and parsed into a known message.
    pub frames_ok: u64,
    /// Bytes that were not part of any valid frame (noise, resynchronisation).
    pub garbage_bytes: u64,
    /// Candidate frames whose checksum did not match.
    pub bad_crc: u64,
    /// Frames whose message id is not in the `common` dialect (CRC cannot be checked).
    pub unknown_messages: u64,
    /// Frames that passed CRC but whose payload did not parse (e.g. an enum value out of range).
    pub malformed: u64,
    /// Candidate frames cut off by the end of the datagram.
    pub truncated: u64,
}

impl DecodeCounters {
    /// Total number of rejected candidate frames (not the stray bytes between frames, which
    /// `garbage_bytes` counts), for a quick health figure.
    pub fn rejected(&self) -> u64 {
        self.bad_crc + self.unknown_messages + self.malformed + self.truncated
    }

    /// Adds another set of counters to this one.
    pub fn add(&mut self, o: &DecodeCounters) {
        self.datagrams += o.datagrams;
        self.frames_ok += o.frames_ok;
        self.garbage_bytes += o.garbage_bytes;
        self.bad_crc += o.bad_crc;
        self.unknown_messages += o.unknown_messages;
        self.malformed += o.malformed;
        self.truncated += o.truncated;
    }
}

/// One decoded item of a datagram.
// Messages are kept inline (no Box): they are moved into a reused buffer, never allocated.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    /// A valid message of the `common` dialect.
    Message { header: MavHeader, version: MavlinkVersion, msg: MavMessage },
    /// A valid `COMMAND_LONG`/`COMMAND_INT` frame whose command id is not in the dialect.
    /// It still deserves a `COMMAND_ACK` with `MAV_RESULT_UNSUPPORTED`.
    UnknownCommand { header: MavHeader, command: u16, target_system: u8, target_component: u8 },
}

/// Outcome of examining one candidate frame at the start of a slice.
#[allow(clippy::large_enum_variant)]
enum Candidate {
    /// A complete, valid frame of `len` bytes.
    Frame(usize, Decoded),
    /// A known message that failed to parse; `len` bytes may be skipped.
    Malformed(usize),
    /// An id outside the dialect; `len` bytes if the frame boundary looks right.
    Unknown(usize),
    BadCrc,
    Truncated,
    /// The marker byte does not start a plausible frame.
    NotAFrame,
}

/// Decodes every frame in `buf`, calling `on_item` for each valid one, counting the rest.
pub fn decode_datagram(buf: &[u8], counters: &mut DecodeCounters, on_item: impl FnMut(Decoded)) {
    decode_datagram_scanned(buf, counters, on_item);
}

/// Positions examined by the unknown-id check while decoding `buf` (for tests: it must stay
/// linear in the datagram's length).
#[cfg(test)]
pub(super) fn unknown_id_scan_work(buf: &[u8]) -> usize {
    decode_datagram_scanned(buf, &mut DecodeCounters::default(), |_| {}).examined
}

fn decode_datagram_scanned(
    buf: &[u8],
    counters: &mut DecodeCounters,
    mut on_item: impl FnMut(Decoded),
) -> ScanMemo {
    counters.datagrams += 1;
    let mut i = 0;
    // A candidate cut off by the datagram's end may be a real frame cut short, or noise holding
    // a marker and a large length: scanning goes on past it, and it counts as truncated only
    // if no frame follows.
    let mut truncated = false;
    let mut scan = ScanMemo::default();
    while i < buf.len() {
        let rest = &buf[i..];
        let candidate = match rest[0] {
            MAV_STX_V2 => examine_v2(rest),
            MAV_STX => examine_v1(rest),
            _ => Candidate::NotAFrame,
        };
        match candidate {
            Candidate::Frame(len, item) => {
                counters.frames_ok += 1;
                on_item(item);
                i += len;
                truncated = false;
            }
            Candidate::Malformed(len) => {
                counters.malformed += 1;
                i += len;
            }
            Candidate::Unknown(len) => {
                // Its CRC cannot be checked, so only trust the length if the frame ends where
                // the datagram ends or where another frame starts, and no valid frame starts
                // inside it; otherwise this was noise that happened to hold a marker.
                let next = rest.get(len).copied();
                if matches!(next, None | Some(MAV_STX) | Some(MAV_STX_V2))
                    && !scan.frame_starts_within(buf, i, len)
                {
                    counters.unknown_messages += 1;
                    i += len;
                } else {
                    counters.garbage_bytes += 1;
                    i += 1;
                }
            }
            Candidate::BadCrc => {
                counters.bad_crc += 1;
                counters.garbage_bytes += 1;
                i += 1;
            }
            Candidate::Truncated => {
                truncated = true;
                counters.garbage_bytes += 1;
                i += 1;
            }
            Candidate::NotAFrame => {
                counters.garbage_bytes += 1;
                i += 1;
            }
        }
    }
    counters.truncated += truncated as u64;
    scan
}

/// What one datagram's scan already knows about where CRC-valid frames start, so that each
/// position is examined at most once however many unknown-id candidates overlap it (a
/// crafted datagram of overlapping ones would otherwise cost quadratic time).
#[derive(Debug, Default)]
struct ScanMemo {
    /// No CRC-valid frame starts below this (beyond the positions already passed).
    clean_to: usize,
    /// The start of the next CRC-valid frame found ahead.
    valid_at: Option<usize>,
    /// Positions examined so far.
    examined: usize,
}

impl ScanMemo {
    /// Whether a CRC-valid frame starts in `buf[i + 1..i + len]` (it may run past it).
    fn frame_starts_within(&mut self, buf: &[u8], i: usize, len: usize) -> bool {
        let end = (i + len).min(buf.len());
        if let Some(v) = self.valid_at.filter(|&v| v > i) {
            // Everything between the scan that found `v` and `v` is clean.
            return v < end;
        }
        for j in (i + 1).max(self.clean_to)..end {
            self.examined += 1;
            if starts_valid_frame(&buf[j..]) {
                (self.clean_to, self.valid_at) = (j, Some(j));
                return true;
            }
        }
        self.clean_to = self.clean_to.max(end);
        false
    }
}

/// Whether a CRC-valid frame (parsable or not) starts at `rest[0]`.
fn starts_valid_frame(rest: &[u8]) -> bool {
    let candidate = match rest[0] {
        MAV_STX_V2 => examine_v2(rest),
        MAV_STX => examine_v1(rest),
        _ => return false,
    };
    matches!(candidate, Candidate::Frame(..) | Candidate::Malformed(_))
}

/// Whether `id` is a message of the `common` dialect.
fn is_known(id: u32) -> bool {
    MavMessage::default_message_from_id(id).is_some()
}

fn examine_v2(rest: &[u8]) -> Candidate {
    const MIN: usize = consts::STX_SIZE + v2::MIN_HEADER_SIZE;
    if rest.len() < MIN {
        return Candidate::Truncated;
    }
    let payload_len = usize::from(rest[consts::PAYLOAD_LEN_OFFSET]);
    let iflags = rest[v2::INCOMPAT_FLAGS_OFFSET];
    if iflags & !v2::SUPPORTED_IFLAGS != 0 {
        return Candidate::NotAFrame;
    }
    let header_len = if iflags & v2::IFLAG_SYSID32 != 0 { v2::MAX_HEADER_SIZE } else { v2::MIN_HEADER_SIZE };
    let signature = if iflags & v2::IFLAG_SIGNED != 0 { v2::SIGNATURE_SIZE } else { 0 };
    let len = consts::STX_SIZE + header_len + payload_len + consts::CHECKSUM_SIZE + signature;
    if rest.len() < len {
        return Candidate::Truncated;
    }
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.as_mut_slice()[..len].copy_from_slice(&rest[..len]);
    let id = raw.message_id();
    if !is_known(id) {
        return Candidate::Unknown(len);
    }
    if !raw.has_valid_crc::<MavMessage>() {
        return Candidate::BadCrc;
    }
    let header =
        MavHeader { system_id: raw.system_id(), component_id: raw.component_id(), sequence: raw.sequence() };
    parse(len, header, MavlinkVersion::V2, id, raw.payload())
}

fn examine_v1(rest: &[u8]) -> Candidate {
    const MIN: usize = consts::STX_SIZE + consts::v1::HEADER_SIZE;
    if rest.len() < MIN {
        return Candidate::Truncated;
    }
    let payload_len = usize::from(rest[consts::PAYLOAD_LEN_OFFSET]);
    let len = MIN + payload_len + consts::CHECKSUM_SIZE;
    if rest.len() < len {
        return Candidate::Truncated;
    }
    let mut raw = MAVLinkV1MessageRaw::new();
    raw.as_mut_slice()[..len].copy_from_slice(&rest[..len]);
    let id = u32::from(raw.message_id());
    if !is_known(id) {
        return Candidate::Unknown(len);
    }
    if !raw.has_valid_crc::<MavMessage>() {
        return Candidate::BadCrc;
    }
    let header = MavHeader {
        system_id: u32::from(raw.system_id()),
        component_id: raw.component_id(),
        sequence: raw.sequence(),
    };
    parse(len, header, MavlinkVersion::V1, id, raw.payload())
}

/// `COMMAND_LONG` and `COMMAND_INT` ids, whose `command` field may hold ids the dialect lacks.
const COMMAND_INT_ID: u32 = 75;
const COMMAND_LONG_ID: u32 = 76;

fn parse(len: usize, header: MavHeader, version: MavlinkVersion, id: u32, payload: &[u8]) -> Candidate {
    match MavMessage::parse(version, id, payload) {
        Ok(msg) => Candidate::Frame(len, Decoded::Message { header, version, msg }),
        Err(_) if id == COMMAND_LONG_ID || id == COMMAND_INT_ID => {
            match unknown_command_fields(id, payload) {
                Some((command, target_system, target_component)) => Candidate::Frame(
                    len,
                    Decoded::UnknownCommand { header, command, target_system, target_component },
                ),
                None => Candidate::Malformed(len),
            }
        }
        Err(_) => Candidate::Malformed(len),
    }
}

/// (command, target_system, target_component) of a command frame that failed to parse.
/// MAVLink 2 trims trailing zero bytes, so short payloads are zero-extended first.
fn unknown_command_fields(id: u32, payload: &[u8]) -> Option<(u16, u8, u8)> {
    // COMMAND_LONG: 7 × f32, command u16 @28, target_system @30, target_component @31.
    // COMMAND_INT: 4 × f32, x i32, y i32, z f32, command u16 @28, target_system @30, ...
    let offset = if id == COMMAND_LONG_ID || id == COMMAND_INT_ID {
        28
    } else {
        return None;
    };
    let mut full = [0u8; 64];
    let n = payload.len().min(full.len());
    full[..n].copy_from_slice(&payload[..n]);
    let command = u16::from_le_bytes([full[offset], full[offset + 1]]);
    // If the command id alone parses, the dialect knows it and some other field was out of
    // range: that frame is malformed, not an unknown command.
    let mut probe = [0u8; 64];
    probe[offset..offset + 2].copy_from_slice(&command.to_le_bytes());
    if MavMessage::parse(MavlinkVersion::V2, id, &probe[..offset + 5]).is_ok() {
        return None;
    }
    Some((command, full[offset + 2], full[offset + 3]))
}

/// Serialises messages as MAVLink 2 frames from one system/component.
#[derive(Debug)]
pub struct FrameEncoder {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    raw: Box<MAVLinkV2MessageRaw>,
}

impl FrameEncoder {
    pub fn new(system_id: u8, component_id: u8) -> Self {
        Self { system_id, component_id, sequence: 0, raw: Box::new(MAVLinkV2MessageRaw::new()) }
    }

    fn next_header(&mut self) -> MavHeader {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        header
    }

    /// Encodes `msg` into a frame and returns its bytes (valid until the next call).
    pub fn encode(&mut self, msg: &MavMessage) -> &[u8] {
        let header = self.next_header();
        self.raw.serialize_message(header, msg);
        self.raw.raw_bytes()
    }

    /// Encodes a `COMMAND_ACK` for a command id the dialect lacks: an ACK is serialised with
    /// a placeholder command and the two command bytes are patched before the CRC is redone.
    pub fn encode_ack_for_raw_command(
        &mut self,
        command: u16,
        result: MavResult,
        target_system: u8,
        target_component: u8,
    ) -> &[u8] {
        let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            result,
            target_system,
            target_component,
            ..COMMAND_ACK_DATA::DEFAULT
        });
        let header = self.next_header();
        self.raw.serialize_message(header, &ack);
        let payload_offset = consts::STX_SIZE + v2::MIN_HEADER_SIZE;
        let payload_len = usize::from(self.raw.payload_length());
        let buf = self.raw.as_mut_slice();
        buf[payload_offset..payload_offset + 2].copy_from_slice(&command.to_le_bytes());
        let crc_end = payload_offset + payload_len;
        let crc = calculate_crc(&buf[consts::STX_SIZE..crc_end], COMMAND_ACK_DATA::EXTRA_CRC);
        buf[crc_end..crc_end + 2].copy_from_slice(&crc.to_le_bytes());
        self.raw.raw_bytes()
    }

    /// The sequence number the next frame will carry.
    pub fn sequence(&self) -> u8 {
        self.sequence
    }
}

/// Convenience for tests and clients: encodes one message as a MAVLink 2 frame.
pub fn encode_v2(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(header, msg);
    raw.raw_bytes().to_vec()
}

/// Convenience for tests: encodes one message as a MAVLink 1 frame.
pub fn encode_v1(header: MavHeader, msg: &MavMessage) -> Vec<u8> {
    let mut raw = MAVLinkV1MessageRaw::new();
    raw.serialize_message(header, msg);
    raw.raw_bytes().to_vec()
}

/// The message id of a message (for logging and stream bookkeeping).
pub fn message_id(msg: &MavMessage) -> u32 {
    msg.message_id()
}
