//! The one error type of the protocol crate. Every rejection names what was wrong: the
//! field, the value found and the limit it broke.

use std::fmt;

/// Which binary wire format a decoding or encoding error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WireFormat {
    /// The event batch (`NVEV`), see [`crate::events`].
    EventBatch,
    /// The depth image (`NVDP`), see [`crate::depth`].
    DepthImage,
}

impl fmt::Display for WireFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            WireFormat::EventBatch => "event batch",
            WireFormat::DepthImage => "depth image",
        })
    }
}

/// Why a message, key or value was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProtocolError {
    /// A PX4 (main, sub) mode pair that is not in the mode table.
    #[error("unknown PX4 mode: main {main}, sub {sub}")]
    UnknownPx4Mode { main: u8, sub: u8 },
    /// A HEARTBEAT `custom_mode` whose low 16 bits are not zero.
    #[error("invalid PX4 custom_mode {custom_mode:#010x}: low 16 bits must be zero")]
    InvalidCustomMode { custom_mode: u32 },

    /// A vehicle id that cannot be one chunk of a Zenoh key expression.
    #[error("invalid vehicle id {id:?}: {reason}")]
    InvalidVehicleId { id: String, reason: String },
    /// A key expression that is not one of neuronav's topics.
    #[error("key {key:?} is not a neuronav topic: {reason}")]
    UnknownKey { key: String, reason: String },

    /// The buffer is shorter than the fixed header.
    #[error("{format}: message is {len} bytes, shorter than the {min}-byte header")]
    Truncated { format: WireFormat, len: usize, min: usize },
    /// The first four bytes are not the format's magic.
    #[error("{format}: magic is \"{}\", expected \"{}\"", found.escape_ascii(), expected.escape_ascii())]
    BadMagic { format: WireFormat, found: [u8; 4], expected: [u8; 4] },
    /// A format version this decoder does not read.
    #[error("{format}: version {found} is not supported (this decoder reads version {supported})")]
    UnsupportedVersion { format: WireFormat, found: u16, supported: u16 },
    /// The header length field does not match the version's header size.
    #[error("{format}: header_len is {found}, version 1 requires {expected}")]
    BadHeaderLen { format: WireFormat, found: u16, expected: u16 },
    /// A count or size field disagrees with the number of bytes (or values) present.
    #[error("{format}: {field} = {value} requires {expected} {unit}, but there are {actual}")]
    LengthMismatch {
        format: WireFormat,
        field: &'static str,
        value: u64,
        expected: u64,
        actual: u64,
        unit: &'static str,
    },
    /// A header field outside its allowed range (zero size, non-finite or non-positive
    /// intrinsics, non-unit quaternion, too long a span, ...).
    #[error("{format}: {field} = {value} is out of range: {limit}")]
    FieldOutOfRange { format: WireFormat, field: &'static str, value: String, limit: String },
    /// One event record outside the sensor or the batch span.
    #[error("event batch: event {index}: {field} = {value} is out of range: must be {limit}")]
    EventOutOfRange { index: usize, field: &'static str, value: u64, limit: String },
    /// An event earlier than the event before it.
    #[error(
        "event batch: event {index}: t_offset_us = {t_offset_us} is earlier than the previous \
         event's {previous_us}; offsets must be non-decreasing"
    )]
    EventTimeDecreasing { index: usize, t_offset_us: u32, previous_us: u32 },

    /// A monitoring message that is not valid JSON for its type.
    #[error("JSON {message_type}: {detail}")]
    Json { message_type: &'static str, detail: String },
}
