//! Event batch v1: a burst of DVS events from one sensor, binary, little-endian.
//!
//! This module encodes and decodes the payload of `neuronav/<id>/sensors/dvs`. It does not
//! produce events (the simulator's DVS emulator or a camera driver does) and does not
//! interpret them (the companion's detector does).
//!
//! # Layout
//!
//! A message is a 32-byte header followed by `count` records of 8 bytes. All integers are
//! little-endian and unsigned. The total length is exactly `32 + 8 * count` bytes.
//!
//! | offset | size | type | field | meaning and constraint |
//! |---:|---:|---|---|---|
//! | 0 | 4 | `[u8; 4]` | magic | `b"NVEV"` (`4E 56 45 56`) |
//! | 4 | 2 | `u16` | version | `1` |
//! | 6 | 2 | `u16` | header_len | `32`, offset of the first record |
//! | 8 | 2 | `u16` | width | sensor width in pixels, `>= 1` |
//! | 10 | 2 | `u16` | height | sensor height in pixels, `>= 1` |
//! | 12 | 4 | `u32` | count | number of records; `len == 32 + 8 * count` |
//! | 16 | 8 | `u64` | t_start_us | batch start time, µs (sensor clock: sim time or hardware time); `t_start_us + span_us < 2^64` |
//! | 24 | 4 | `u32` | span_us | batch length, µs, `<= 2^31 - 1`; events lie in `[t_start_us, t_start_us + span_us]` |
//! | 28 | 4 | `u32` | seq | batch sequence number of this sensor, `+1` per batch, wraps; gaps mean lost batches |
//!
//! Each record, at offset `32 + 8 * i`:
//!
//! | offset | size | type | field | meaning and constraint |
//! |---:|---:|---|---|---|
//! | 0 | 2 | `u16` | x | column, 0 = left, `x < width` |
//! | 2 | 2 | `u16` | y | row, 0 = top, `y < height` |
//! | 4 | 4 | `u32` | tp | bit 31: polarity (1 = ON, brighter; 0 = OFF, darker); bits 0..=30: `t_offset_us` |
//!
//! `t_offset_us = tp & 0x7FFF_FFFF` is the event time relative to `t_start_us`, so the absolute
//! time is `t_start_us + t_offset_us`. Offsets are non-decreasing through the batch and
//! `<= span_us`. There are no reserved bits: every bit of header and records has the meaning
//! above. An empty batch (`count = 0`) is valid and says "no events in this span".
//!
//! In numpy, after checking the header:
//!
//! ```text
//! rec = np.frombuffer(buf, dtype=np.dtype([("x", "<u2"), ("y", "<u2"), ("tp", "<u4")]), count=count, offset=32)
//! t_us = t_start_us + (rec["tp"] & 0x7FFFFFFF).astype(np.uint64);  on = (rec["tp"] >> 31).astype(bool)
//! ```
//!
//! and with `struct`: header `struct.unpack_from("<4sHHHHIQII", buf, 0)`, record `i`
//! `struct.unpack_from("<HHI", buf, 32 + 8 * i)`.
//!
//! A decoder rejects, with [`ProtocolError`], any message that breaks one of these rules;
//! [`EventBatchView::parse`] checks all of them in one pass and then reads the records in
//! place, without copying or allocating.
//!
//! The version changes only when the layout does; a v1 decoder rejects other versions.
//!
//! # Example
//!
//! ```
//! use neuronav_protocol::events::{Event, EventBatchHeader, EventBatchView, Polarity, encode_event_batch};
//!
//! let header = EventBatchHeader { width: 346, height: 260, seq: 0, t_start_us: 1_000, span_us: 500 };
//! let events = [Event { x: 10, y: 20, t_offset_us: 0, polarity: Polarity::On }];
//! let mut buf = Vec::new(); // keep it: later batches reuse its capacity
//! encode_event_batch(&header, &events, &mut buf)?;
//!
//! let batch = EventBatchView::parse(&buf)?; // validates everything, copies nothing
//! for e in batch.iter() {
//!     assert_eq!((e.x, e.y, batch.header().t_start_us + u64::from(e.t_offset_us)), (10, 20, 1_000));
//! }
//! # Ok::<(), neuronav_protocol::ProtocolError>(())
//! ```

use crate::ProtocolError;
use crate::error::WireFormat;

mod check;
use check::{events_valid, first_record_error, parse_header, records_valid};

/// `b"NVEV"`.
pub const EVENT_BATCH_MAGIC: [u8; 4] = *b"NVEV";
/// The version this module writes and reads.
pub const EVENT_BATCH_VERSION: u16 = 1;
/// Header size of version 1, bytes.
pub const EVENT_BATCH_HEADER_LEN: usize = 32;
/// Size of one event record, bytes.
pub const EVENT_RECORD_LEN: usize = 8;
/// Largest `t_offset_us` (and `span_us`) the 31-bit time field can carry: about 35.8 min.
pub const MAX_T_OFFSET_US: u32 = 0x7FFF_FFFF;

const POLARITY_BIT: u32 = 1 << 31;
const FORMAT: WireFormat = WireFormat::EventBatch;

/// Sign of the brightness change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Polarity {
    /// Log intensity fell by at least the contrast threshold.
    Off = 0,
    /// Log intensity rose by at least the contrast threshold.
    On = 1,
}

impl Polarity {
    /// `+1` for ON, `-1` for OFF.
    pub const fn sign(self) -> i8 {
        match self {
            Polarity::Off => -1,
            Polarity::On => 1,
        }
    }
}

/// One DVS event. Its absolute time is `header.t_start_us + t_offset_us`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Event {
    /// Column, 0 = left.
    pub x: u16,
    /// Row, 0 = top.
    pub y: u16,
    /// Time after the batch start, µs (`<= span_us <= 2^31 - 1`).
    pub t_offset_us: u32,
    pub polarity: Polarity,
}

impl Event {
    #[inline(always)]
    fn from_record(r: &[u8; EVENT_RECORD_LEN]) -> Event {
        let v = u64::from_le_bytes(*r);
        let tp = (v >> 32) as u32;
        Event {
            x: v as u16,
            y: (v >> 16) as u16,
            t_offset_us: tp & MAX_T_OFFSET_US,
            polarity: if tp & POLARITY_BIT != 0 { Polarity::On } else { Polarity::Off },
        }
    }

    #[inline(always)]
    fn to_record(self) -> [u8; EVENT_RECORD_LEN] {
        let tp = ((self.polarity as u32) << 31) | self.t_offset_us;
        let v = self.x as u64 | (self.y as u64) << 16 | (tp as u64) << 32;
        v.to_le_bytes()
    }
}

/// The batch-wide fields of an event batch (the event count is implied by the events).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct EventBatchHeader {
    /// Sensor width, pixels.
    pub width: u16,
    /// Sensor height, pixels.
    pub height: u16,
    /// Batch sequence number, +1 per batch of this sensor, wrapping.
    pub seq: u32,
    /// Batch start time, µs.
    pub t_start_us: u64,
    /// Batch length, µs; every event's offset is `<= span_us`.
    pub span_us: u32,
}

impl EventBatchHeader {
    /// Batch end time, µs (`t_start_us + span_us`, saturating).
    pub fn t_end_us(&self) -> u64 {
        self.t_start_us.saturating_add(u64::from(self.span_us))
    }

    /// Checks the header rules of the layout (sizes, span); the encoder and the decoder both
    /// apply it.
    pub fn validate(&self) -> Result<(), ProtocolError> {
        let out_of_range = |field, value: u64, limit: &str| ProtocolError::FieldOutOfRange {
            format: FORMAT,
            field,
            value: value.to_string(),
            limit: limit.to_owned(),
        };
        if self.width == 0 {
            return Err(out_of_range("width", 0, "must be at least 1"));
        }
        if self.height == 0 {
            return Err(out_of_range("height", 0, "must be at least 1"));
        }
        if self.span_us > MAX_T_OFFSET_US {
            return Err(out_of_range(
                "span_us",
                self.span_us.into(),
                "must be at most 2147483647 (31-bit time offsets)",
            ));
        }
        if self.t_start_us.checked_add(u64::from(self.span_us)).is_none() {
            return Err(out_of_range(
                "t_start_us",
                self.t_start_us,
                &format!("t_start_us + span_us ({}) must fit in u64", self.span_us),
            ));
        }
        Ok(())
    }
}

/// Bytes an encoded batch of `count` events takes (it wraps for counts over ~2²⁹ on a
/// 32-bit target, which could not hold such a batch anyway; decoding checks lengths in u64).
pub const fn encoded_len(count: usize) -> usize {
    EVENT_BATCH_HEADER_LEN + EVENT_RECORD_LEN * count
}

/// Encodes a batch into `out`, which is cleared first; its capacity is reused, so a caller
/// that keeps one buffer does not allocate once it is large enough.
///
/// Checks the same rules as [`EventBatchView::parse`]: on error `out` is left empty.
pub fn encode_event_batch(
    h: &EventBatchHeader,
    events: &[Event],
    out: &mut Vec<u8>,
) -> Result<(), ProtocolError> {
    out.clear();
    h.validate()?;
    let count = u32::try_from(events.len()).map_err(|_| ProtocolError::FieldOutOfRange {
        format: FORMAT,
        field: "count",
        value: events.len().to_string(),
        limit: format!("must be at most {}", u32::MAX),
    })?;
    if !events_valid(events, h) {
        let fields = events.iter().map(|e| (e.x, e.y, e.t_offset_us));
        return Err(first_record_error(h, fields));
    }
    out.reserve(encoded_len(events.len()));
    out.extend_from_slice(&EVENT_BATCH_MAGIC);
    out.extend_from_slice(&EVENT_BATCH_VERSION.to_le_bytes());
    out.extend_from_slice(&(EVENT_BATCH_HEADER_LEN as u16).to_le_bytes());
    out.extend_from_slice(&h.width.to_le_bytes());
    out.extend_from_slice(&h.height.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&h.t_start_us.to_le_bytes());
    out.extend_from_slice(&h.span_us.to_le_bytes());
    out.extend_from_slice(&h.seq.to_le_bytes());

    let start = out.len();
    out.resize(start + EVENT_RECORD_LEN * events.len(), 0);
    let (records, _) = out[start..].as_chunks_mut::<EVENT_RECORD_LEN>();
    for (dst, e) in records.iter_mut().zip(events) {
        *dst = e.to_record();
    }
    Ok(())
}

/// A validated event batch, borrowing the message bytes; records are decoded on access.
#[derive(Debug, Clone, Copy)]
pub struct EventBatchView<'a> {
    header: EventBatchHeader,
    records: &'a [[u8; EVENT_RECORD_LEN]],
}

impl<'a> EventBatchView<'a> {
    /// Checks every rule of the layout (see the module docs) in one pass over the bytes.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, ProtocolError> {
        let (header, count) = parse_header(bytes)?;
        let (records, rest) = bytes[EVENT_BATCH_HEADER_LEN..].as_chunks::<EVENT_RECORD_LEN>();
        debug_assert!(rest.is_empty() && records.len() == count);

        if !records_valid(records, header.width, header.height, header.span_us) {
            let fields = records.iter().map(|r| {
                let e = Event::from_record(r);
                (e.x, e.y, e.t_offset_us)
            });
            return Err(first_record_error(&header, fields));
        }
        Ok(EventBatchView { header, records })
    }

    /// The batch-wide fields.
    pub fn header(&self) -> &EventBatchHeader {
        &self.header
    }

    /// Number of events.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// True when the batch has no events.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// Event `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<Event> {
        self.records.get(i).map(Event::from_record)
    }

    /// The events in order, decoded on the fly.
    pub fn iter(&self) -> EventIter<'a> {
        EventIter { inner: self.records.iter() }
    }

    /// The raw record bytes (`8 * len()` bytes, layout in the module docs).
    pub fn record_bytes(&self) -> &'a [u8] {
        self.records.as_flattened()
    }
}

impl<'a> IntoIterator for &EventBatchView<'a> {
    type Item = Event;
    type IntoIter = EventIter<'a>;
    fn into_iter(self) -> EventIter<'a> {
        self.iter()
    }
}

/// Iterator over the events of an [`EventBatchView`].
#[derive(Debug, Clone)]
pub struct EventIter<'a> {
    inner: std::slice::Iter<'a, [u8; EVENT_RECORD_LEN]>,
}

impl Iterator for EventIter<'_> {
    type Item = Event;

    #[inline]
    fn next(&mut self) -> Option<Event> {
        self.inner.next().map(Event::from_record)
    }

    #[inline]
    fn size_hint(&self) -> (usize, Option<usize>) {
        self.inner.size_hint()
    }

    #[inline]
    fn nth(&mut self, n: usize) -> Option<Event> {
        self.inner.nth(n).map(Event::from_record)
    }

    #[inline]
    fn fold<B, F: FnMut(B, Event) -> B>(self, init: B, mut f: F) -> B {
        self.inner.fold(init, |acc, r| f(acc, Event::from_record(r)))
    }
}

impl DoubleEndedIterator for EventIter<'_> {
    #[inline]
    fn next_back(&mut self) -> Option<Event> {
        self.inner.next_back().map(Event::from_record)
    }
}

impl ExactSizeIterator for EventIter<'_> {}
impl std::iter::FusedIterator for EventIter<'_> {}
