//! The validation rules of event batch v1 (see the parent module for the layout): the
//! header and length checks, the fast branch-free record check, and the slow path that
//! names the first broken rule.

use super::{
    EVENT_BATCH_HEADER_LEN, EVENT_BATCH_MAGIC, EVENT_BATCH_VERSION, EVENT_RECORD_LEN, Event,
    EventBatchHeader, FORMAT, MAX_T_OFFSET_US,
};
use crate::ProtocolError;

fn read_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn read_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn read_u64(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// Checks the header and the total length; returns the header and the record count.
pub(super) fn parse_header(b: &[u8]) -> Result<(EventBatchHeader, usize), ProtocolError> {
    if b.len() < EVENT_BATCH_HEADER_LEN {
        return Err(ProtocolError::Truncated { format: FORMAT, len: b.len(), min: EVENT_BATCH_HEADER_LEN });
    }
    let magic = [b[0], b[1], b[2], b[3]];
    if magic != EVENT_BATCH_MAGIC {
        return Err(ProtocolError::BadMagic { format: FORMAT, found: magic, expected: EVENT_BATCH_MAGIC });
    }
    let version = read_u16(b, 4);
    if version != EVENT_BATCH_VERSION {
        return Err(ProtocolError::UnsupportedVersion {
            format: FORMAT,
            found: version,
            supported: EVENT_BATCH_VERSION,
        });
    }
    let header_len = read_u16(b, 6);
    if usize::from(header_len) != EVENT_BATCH_HEADER_LEN {
        return Err(ProtocolError::BadHeaderLen {
            format: FORMAT,
            found: header_len,
            expected: EVENT_BATCH_HEADER_LEN as u16,
        });
    }
    let header = EventBatchHeader {
        width: read_u16(b, 8),
        height: read_u16(b, 10),
        t_start_us: read_u64(b, 16),
        span_us: read_u32(b, 24),
        seq: read_u32(b, 28),
    };
    header.validate()?;
    let count = read_u32(b, 12);
    let expected = EVENT_BATCH_HEADER_LEN as u64 + EVENT_RECORD_LEN as u64 * u64::from(count);
    if b.len() as u64 != expected {
        return Err(ProtocolError::LengthMismatch {
            format: FORMAT,
            field: "count",
            value: count.into(),
            expected,
            actual: b.len() as u64,
            unit: "bytes",
        });
    }
    Ok((header, count as usize))
}

/// True if every record is inside the sensor and the span and times never decrease.
///
/// Branch-free over independent pairs (record, previous record) so that it vectorises.
/// Offsets start at `>= 0` and never decrease, so checking the last one against `span_us`
/// bounds them all.
#[inline]
pub(super) fn records_valid(records: &[[u8; EVENT_RECORD_LEN]], w: u16, h: u16, span_us: u32) -> bool {
    /// `(x | y << 16, t_offset_us)`: 32-bit lanes compare more cheaply than 16-bit ones.
    #[inline(always)]
    fn words(r: &[u8; EVENT_RECORD_LEN]) -> (u32, u32) {
        let v = u64::from_le_bytes(*r);
        (v as u32, (v >> 32) as u32 & MAX_T_OFFSET_US)
    }
    let (Some(first), Some(last)) = (records.first(), records.last()) else {
        return true;
    };
    let (w, h) = (u32::from(w), u32::from(h));
    let (xy, _) = words(first);
    let mut bad = ((xy & 0xFFFF) >= w) | ((xy >> 16) >= h) | (words(last).1 > span_us);
    for (r, p) in records[1..].iter().zip(records) {
        let (xy, t) = words(r);
        let (_, t_prev) = words(p);
        bad |= ((xy & 0xFFFF) >= w) | ((xy >> 16) >= h) | (t < t_prev);
    }
    !bad
}

/// [`records_valid`] for events about to be encoded (`t_offset_us` is not masked here, so
/// an offset that would spill into the polarity bit fails `<= span_us`).
#[inline]
pub(super) fn events_valid(events: &[Event], h: &EventBatchHeader) -> bool {
    let (w, ht, span_us) = (h.width, h.height, h.span_us);
    let Some(first) = events.first() else {
        return true;
    };
    let mut bad = (first.x >= w) | (first.y >= ht) | (first.t_offset_us > span_us);
    for (e, p) in events[1..].iter().zip(events) {
        let t = e.t_offset_us;
        bad |= (e.x >= w) | (e.y >= ht) | (t > span_us) | (t < p.t_offset_us);
    }
    !bad
}

/// The first rule broken by a record, in record order (slow path, only on bad input).
pub(super) fn first_record_error(
    h: &EventBatchHeader,
    fields: impl Iterator<Item = (u16, u16, u32)>,
) -> ProtocolError {
    let mut prev = 0u32;
    for (index, (x, y, t)) in fields.enumerate() {
        let out_of_range =
            |field, value: u64, limit: String| ProtocolError::EventOutOfRange { index, field, value, limit };
        if x >= h.width {
            return out_of_range("x", x.into(), format!("< width ({})", h.width));
        }
        if y >= h.height {
            return out_of_range("y", y.into(), format!("< height ({})", h.height));
        }
        if t > h.span_us {
            return out_of_range("t_offset_us", t.into(), format!("<= span_us ({})", h.span_us));
        }
        if t < prev {
            return ProtocolError::EventTimeDecreasing { index, t_offset_us: t, previous_us: prev };
        }
        prev = t;
    }
    // Only reached if the fast check and this one disagree, which would be a bug here.
    ProtocolError::EventOutOfRange {
        index: 0,
        field: "record",
        value: 0,
        limit: "internal check mismatch".to_owned(),
    }
}
