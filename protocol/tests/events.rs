//! Event batch v1: round trips, robustness against arbitrary bytes, and one rejection test
//! per validation rule. Rejection inputs are built by hand from the documented layout, not
//! by the encoder, so that encoder and decoder cannot agree on a mistake.

use neuronav_protocol::ProtocolError;
use neuronav_protocol::events::{
    EVENT_BATCH_HEADER_LEN, Event, EventBatchHeader, EventBatchView, MAX_T_OFFSET_US, Polarity,
    encode_event_batch, encoded_len,
};
use proptest::prelude::*;

/// Header fields in wire order, so a test can break any one of them.
#[derive(Clone, Copy)]
struct RawHeader {
    magic: [u8; 4],
    version: u16,
    header_len: u16,
    width: u16,
    height: u16,
    count: u32,
    t_start_us: u64,
    span_us: u32,
    seq: u32,
}

const GOOD: RawHeader = RawHeader {
    magic: *b"NVEV",
    version: 1,
    header_len: 32,
    width: 346,
    height: 260,
    count: 3,
    t_start_us: 5_000_000,
    span_us: 1_000,
    seq: 9,
};

/// Bytes of a message with header `h` and records `(x, y, tp)`.
fn raw(h: RawHeader, records: &[(u16, u16, u32)]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&h.magic);
    b.extend_from_slice(&h.version.to_le_bytes());
    b.extend_from_slice(&h.header_len.to_le_bytes());
    b.extend_from_slice(&h.width.to_le_bytes());
    b.extend_from_slice(&h.height.to_le_bytes());
    b.extend_from_slice(&h.count.to_le_bytes());
    b.extend_from_slice(&h.t_start_us.to_le_bytes());
    b.extend_from_slice(&h.span_us.to_le_bytes());
    b.extend_from_slice(&h.seq.to_le_bytes());
    for &(x, y, tp) in records {
        b.extend_from_slice(&x.to_le_bytes());
        b.extend_from_slice(&y.to_le_bytes());
        b.extend_from_slice(&tp.to_le_bytes());
    }
    b
}

const GOOD_RECORDS: [(u16, u16, u32); 3] = [(0, 0, 0), (345, 259, 500 | 1 << 31), (10, 20, 1_000)];

fn parse_err(bytes: &[u8]) -> ProtocolError {
    EventBatchView::parse(bytes).expect_err("must be rejected")
}

#[test]
fn hand_built_message_decodes_to_the_documented_values() {
    let bytes = raw(GOOD, &GOOD_RECORDS);
    assert_eq!(bytes.len(), encoded_len(3));
    let v = EventBatchView::parse(&bytes).unwrap();
    let h = v.header();
    assert_eq!((h.width, h.height, h.seq), (346, 260, 9));
    assert_eq!((h.t_start_us, h.span_us, h.t_end_us()), (5_000_000, 1_000, 5_001_000));
    assert_eq!(v.len(), 3);
    assert!(!v.is_empty());
    let on = Event { x: 345, y: 259, t_offset_us: 500, polarity: Polarity::On };
    assert_eq!(v.get(1), Some(on));
    assert_eq!(v.get(3), None);
    assert_eq!(v.iter().len(), 3);
    assert_eq!(v.iter().next_back().unwrap().t_offset_us, 1_000);
    assert_eq!(v.iter().nth(1), Some(on));
    let pols: Vec<Polarity> = v.iter().map(|e| e.polarity).collect();
    assert_eq!(pols, [Polarity::Off, Polarity::On, Polarity::Off]);
    assert_eq!(v.record_bytes(), &bytes[32..]);
    assert_eq!((&v).into_iter().count(), 3);
    assert_eq!(Polarity::On.sign(), 1);
    assert_eq!(Polarity::Off.sign(), -1);
}

#[test]
fn encoder_writes_the_hand_built_bytes_and_reuses_the_buffer() {
    let h = EventBatchHeader { width: 346, height: 260, seq: 9, t_start_us: 5_000_000, span_us: 1_000 };
    let v = EventBatchView::parse(&raw(GOOD, &GOOD_RECORDS)).unwrap().iter().collect::<Vec<_>>();
    let mut out = Vec::with_capacity(4096);
    out.extend_from_slice(b"stale contents");
    let ptr = out.as_ptr();
    encode_event_batch(&h, &v, &mut out).unwrap();
    assert_eq!(out, raw(GOOD, &GOOD_RECORDS));
    assert_eq!(out.as_ptr(), ptr, "capacity was reused, not reallocated");
}

#[test]
fn empty_batch_is_valid() {
    let bytes = raw(RawHeader { count: 0, ..GOOD }, &[]);
    let v = EventBatchView::parse(&bytes).unwrap();
    assert!(v.is_empty());
    assert_eq!(v.iter().next(), None);
}

#[test]
fn short_buffers_are_truncated() {
    let bytes = raw(GOOD, &GOOD_RECORDS);
    for len in 0..EVENT_BATCH_HEADER_LEN {
        assert!(matches!(
            parse_err(&bytes[..len]),
            ProtocolError::Truncated { len: l, min: 32, .. } if l == len
        ));
    }
}

#[test]
fn header_rules_are_enforced() {
    let recs = &GOOD_RECORDS;
    let e = parse_err(&raw(RawHeader { magic: *b"NVDP", ..GOOD }, recs));
    assert!(matches!(e, ProtocolError::BadMagic { found, .. } if &found == b"NVDP"), "{e}");
    assert!(e.to_string().contains("\"NVDP\", expected \"NVEV\""), "readable magic: {e}");
    let e = parse_err(&raw(RawHeader { version: 2, ..GOOD }, recs));
    assert!(matches!(e, ProtocolError::UnsupportedVersion { found: 2, supported: 1, .. }));
    for header_len in [0, 31, 33, 64] {
        let e = parse_err(&raw(RawHeader { header_len, ..GOOD }, recs));
        assert!(matches!(e, ProtocolError::BadHeaderLen { found, expected: 32, .. } if found == header_len));
    }
    let e = parse_err(&raw(RawHeader { width: 0, ..GOOD }, recs));
    assert!(matches!(e, ProtocolError::FieldOutOfRange { field: "width", .. }), "{e}");
    let e = parse_err(&raw(RawHeader { height: 0, ..GOOD }, recs));
    assert!(matches!(e, ProtocolError::FieldOutOfRange { field: "height", .. }), "{e}");
    let e = parse_err(&raw(RawHeader { span_us: MAX_T_OFFSET_US + 1, ..GOOD }, recs));
    assert!(matches!(e, ProtocolError::FieldOutOfRange { field: "span_us", .. }), "{e}");
    assert!(e.to_string().contains("2147483648"), "{e}");
    let e = parse_err(&raw(RawHeader { t_start_us: u64::MAX - 999, ..GOOD }, recs));
    assert!(matches!(e, ProtocolError::FieldOutOfRange { field: "t_start_us", .. }), "{e}");
    // The largest start time that still fits.
    assert!(EventBatchView::parse(&raw(RawHeader { t_start_us: u64::MAX - 1000, ..GOOD }, recs)).is_ok());
}

#[test]
fn count_must_match_the_length() {
    for count in [2u32, 4, u32::MAX] {
        let e = parse_err(&raw(RawHeader { count, ..GOOD }, &GOOD_RECORDS));
        match e {
            ProtocolError::LengthMismatch { field: "count", value, expected, actual, .. } => {
                assert_eq!(value, u64::from(count));
                assert_eq!(expected, 32 + 8 * u64::from(count));
                assert_eq!(actual, 56);
            }
            other => panic!("{other}"),
        }
    }
    // A stray byte after the last record.
    let mut bytes = raw(GOOD, &GOOD_RECORDS);
    bytes.push(0);
    assert!(matches!(parse_err(&bytes), ProtocolError::LengthMismatch { actual: 57, .. }));
}

#[test]
fn records_outside_the_sensor_or_span_are_rejected_at_their_index() {
    let cases: [((u16, u16, u32), &str, u64); 5] = [
        ((346, 0, 600), "x", 346),
        ((0, 260, 600), "y", 260),
        ((u16::MAX, 0, 600), "x", 65535),
        ((0, 0, 1_001), "t_offset_us", 1_001),
        ((0, 0, (1 << 31) | 1_001), "t_offset_us", 1_001),
    ];
    for (rec, field, value) in cases {
        let recs = [GOOD_RECORDS[0], GOOD_RECORDS[1], rec];
        match parse_err(&raw(GOOD, &recs)) {
            ProtocolError::EventOutOfRange { index: 2, field: f, value: v, limit } => {
                assert_eq!((f, v), (field, value));
                assert!(!limit.is_empty());
            }
            other => panic!("{rec:?}: {other}"),
        }
    }
    let e = parse_err(&raw(GOOD, &[(346, 0, 0), (0, 0, 0), (0, 0, 0)]));
    assert!(e.to_string().contains("event 0: x = 346"), "{e}");
    assert!(e.to_string().contains("< width (346)"), "{e}");
}

#[test]
fn decreasing_times_are_rejected() {
    let recs = [(1, 1, 10), (2, 2, 9 | 1 << 31), (3, 3, 11)];
    match parse_err(&raw(GOOD, &recs)) {
        ProtocolError::EventTimeDecreasing { index: 1, t_offset_us: 9, previous_us: 10 } => {}
        other => panic!("{other}"),
    }
    // Equal times are fine.
    assert!(EventBatchView::parse(&raw(GOOD, &[(1, 1, 10), (2, 2, 10), (3, 3, 10)])).is_ok());
}

#[test]
fn encoder_rejects_what_the_decoder_rejects_and_leaves_out_empty() {
    let h = EventBatchHeader { width: 10, height: 10, seq: 0, t_start_us: 0, span_us: 100 };
    let ev = |x, y, t| Event { x, y, t_offset_us: t, polarity: Polarity::On };
    let mut out = vec![1, 2, 3];
    let bad_events = [
        (vec![ev(10, 0, 0)], "x"),
        (vec![ev(0, 10, 0)], "y"),
        (vec![ev(0, 0, 101)], "t_offset_us"),
        (vec![ev(0, 0, 1 << 31)], "t_offset_us"),
    ];
    for (events, field) in bad_events {
        let e = encode_event_batch(&h, &events, &mut out).unwrap_err();
        assert!(matches!(e, ProtocolError::EventOutOfRange { field: f, .. } if f == field), "{e}");
        assert!(out.is_empty());
    }
    let e = encode_event_batch(&h, &[ev(0, 0, 5), ev(0, 0, 4)], &mut out).unwrap_err();
    assert!(matches!(e, ProtocolError::EventTimeDecreasing { index: 1, .. }), "{e}");
    let zero = EventBatchHeader { width: 0, ..h };
    assert!(matches!(
        encode_event_batch(&zero, &[], &mut out),
        Err(ProtocolError::FieldOutOfRange { field: "width", .. })
    ));
    let long = EventBatchHeader { span_us: MAX_T_OFFSET_US + 1, ..h };
    assert!(encode_event_batch(&long, &[], &mut out).is_err());
}

/// A valid batch: header plus sorted events inside it.
fn valid_batch() -> impl Strategy<Value = (EventBatchHeader, Vec<Event>)> {
    (1u16..=1280, 1u16..=720, 0u32..=MAX_T_OFFSET_US, any::<u32>(), 0u64..(1 << 62)).prop_flat_map(
        |(width, height, span_us, seq, t_start_us)| {
            let h = EventBatchHeader { width, height, seq, t_start_us, span_us };
            let event = (0..width, 0..height, 0..=span_us, any::<bool>()).prop_map(|(x, y, t, on)| Event {
                x,
                y,
                t_offset_us: t,
                polarity: if on { Polarity::On } else { Polarity::Off },
            });
            let events = proptest::collection::vec(event, 0..300).prop_map(|mut v| {
                v.sort_by_key(|e| e.t_offset_us);
                v
            });
            (Just(h), events)
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    #[test]
    fn round_trip((h, events) in valid_batch()) {
        let mut buf = Vec::new();
        encode_event_batch(&h, &events, &mut buf).unwrap();
        prop_assert_eq!(buf.len(), encoded_len(events.len()));
        let v = EventBatchView::parse(&buf).unwrap();
        prop_assert_eq!(v.header(), &h);
        prop_assert_eq!(v.len(), events.len());
        prop_assert!(v.iter().eq(events.iter().copied()));
        for (i, e) in events.iter().enumerate() {
            prop_assert_eq!(v.get(i), Some(*e));
        }
    }

    /// Flipping bytes of a valid message: the decoder either rejects it or accepts a message
    /// that re-encodes to exactly the same bytes (there is one encoding of each batch).
    #[test]
    fn corrupted_messages_never_panic_and_accepted_ones_are_canonical(
        (h, events) in valid_batch(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..4),
    ) {
        let mut buf = Vec::new();
        encode_event_batch(&h, &events, &mut buf).unwrap();
        for (at, xor) in flips {
            let i = at.index(buf.len());
            buf[i] ^= xor;
        }
        if let Ok(v) = EventBatchView::parse(&buf) {
            let decoded: Vec<Event> = v.iter().collect();
            let mut again = Vec::new();
            encode_event_batch(v.header(), &decoded, &mut again).unwrap();
            prop_assert_eq!(again, buf);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        if let Ok(v) = EventBatchView::parse(&bytes) {
            prop_assert_eq!(bytes.len(), encoded_len(v.len()));
            prop_assert_eq!(v.iter().count(), v.len());
        }
    }

    /// Arbitrary records behind a plausible header, so the record checks are exercised.
    #[test]
    fn arbitrary_records_never_panic(
        width in 0u16..8, height in 0u16..8, span_us in 0u32..64, count_delta in -1i64..=1,
        records in proptest::collection::vec(any::<(u16, u16, u32)>(), 0..40),
    ) {
        let recs: Vec<_> = records.iter().map(|&(x, y, tp)| (x % 9, y % 9, tp & 0x8000_003F)).collect();
        let count = (recs.len() as i64 + count_delta).max(0) as u32;
        let bytes = raw(RawHeader { width, height, span_us, count, ..GOOD }, &recs);
        let ok = EventBatchView::parse(&bytes).is_ok();
        let expect_ok = width > 0 && height > 0 && count as usize == recs.len()
            && recs.iter().all(|&(x, y, tp)| x < width && y < height && tp & MAX_T_OFFSET_US <= span_us)
            && recs.windows(2).all(|w| w[0].2 & MAX_T_OFFSET_US <= w[1].2 & MAX_T_OFFSET_US);
        prop_assert_eq!(ok, expect_ok);
    }
}

/// How the records of [`any_header_behind_a_valid_prefix_is_decoded_consistently`] relate
/// to the header.
#[derive(Debug, Clone)]
enum Records {
    /// Inside the sensor and the span, offsets sorted: valid if the header is.
    Fit,
    /// As `Fit`, then one record breaks one rule, by `by` past its limit (`Break`), or
    /// is replaced by arbitrary bits (`Any`).
    FitButOne(prop::sample::Index, Break),
    /// Arbitrary bits.
    Raw,
}

#[derive(Debug, Clone)]
enum Break {
    X(u16),
    Y(u16),
    PastSpan(u32),
    BeforePrevious(u32),
    Any((u16, u16, u32)),
}

fn records_mode() -> impl Strategy<Value = Records> {
    let broken = prop_oneof![
        (0u16..3).prop_map(Break::X),
        (0u16..3).prop_map(Break::Y),
        (0u32..3).prop_map(Break::PastSpan),
        (0u32..3).prop_map(Break::BeforePrevious),
        any::<(u16, u16, u32)>().prop_map(Break::Any),
    ];
    prop_oneof![
        3 => Just(Records::Fit),
        3 => (any::<prop::sample::Index>(), broken).prop_map(|(i, b)| Records::FitButOne(i, b)),
        1 => Just(Records::Raw),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    /// A valid magic, version and header length, then arbitrary header fields (any size up
    /// to 65535 x 65535, start times near the end of u64, spans past the 31-bit limit),
    /// records and count. Decoding never panics, accepts exactly what the rules allow, and
    /// what it accepts is consistent through every accessor.
    #[test]
    fn any_header_behind_a_valid_prefix_is_decoded_consistently(
        width in prop_oneof![0u16..4, 1u16..=1280, 65_000u16..=65_535, any::<u16>()],
        height in prop_oneof![0u16..4, 1u16..=720, 65_000u16..=65_535, any::<u16>()],
        t_start_us in prop_oneof![0u64..1 << 40, u64::MAX - (1 << 32)..=u64::MAX, any::<u64>()],
        span_us in prop_oneof![0u32..64, MAX_T_OFFSET_US - 2..=MAX_T_OFFSET_US + 2, any::<u32>()],
        seq in any::<u32>(),
        raw_records in proptest::collection::vec(any::<(u16, u16, u32)>(), 0..40),
        mode in records_mode(),
        count in prop_oneof![4 => Just(None), 1 => (-2i64..=2).prop_map(Some), 1 => any::<u32>().prop_map(|c| Some(i64::from(c)))],
    ) {
        let mut recs = raw_records.clone();
        if !matches!(mode, Records::Raw) {
            let (w, h, span) = (width.max(1), height.max(1), span_us.min(MAX_T_OFFSET_US));
            for r in &mut recs {
                *r = (r.0 % w, r.1 % h, (r.2 & 1 << 31) | ((r.2 & MAX_T_OFFSET_US) % (span + 1)));
            }
            recs.sort_by_key(|r| r.2 & MAX_T_OFFSET_US);
        }
        if let (Records::FitButOne(i, b), false) = (&mode, recs.is_empty()) {
            let i = i.index(recs.len());
            let r = &mut recs[i];
            let polarity = r.2 & 1 << 31;
            match *b {
                Break::X(by) => r.0 = width.wrapping_add(by),
                Break::Y(by) => r.1 = height.wrapping_add(by),
                Break::PastSpan(by) => r.2 = polarity | (span_us.wrapping_add(1 + by) & MAX_T_OFFSET_US),
                Break::BeforePrevious(by) => {
                    let previous = if i == 0 { 0 } else { recs[i - 1].2 & MAX_T_OFFSET_US };
                    recs[i].2 = polarity | (previous.wrapping_sub(1 + by) & MAX_T_OFFSET_US);
                }
                Break::Any(any) => *r = any,
            }
        }
        let n = recs.len() as i64;
        let count = match count {
            None => n,
            Some(d) if d.abs() <= 2 => (n + d).max(0),
            Some(c) => c,
        } as u32;
        let header = RawHeader { width, height, count, t_start_us, span_us, seq, ..GOOD };
        let bytes = raw(header, &recs);

        let offset = |tp: u32| tp & MAX_T_OFFSET_US;
        let expect_ok = width > 0
            && height > 0
            && span_us <= MAX_T_OFFSET_US
            && t_start_us.checked_add(u64::from(span_us)).is_some()
            && count as usize == recs.len()
            && recs.iter().all(|&(x, y, tp)| x < width && y < height && offset(tp) <= span_us)
            && recs.windows(2).all(|w| offset(w[0].2) <= offset(w[1].2));
        match EventBatchView::parse(&bytes) {
            Err(e) => prop_assert!(!expect_ok, "rejected: {}", e),
            Ok(v) => {
                prop_assert!(expect_ok);
                let h = v.header();
                prop_assert_eq!(
                    (h.width, h.height, h.t_start_us, h.span_us, h.seq),
                    (width, height, t_start_us, span_us, seq)
                );
                prop_assert_eq!(h.t_end_us(), t_start_us + u64::from(span_us));
                prop_assert_eq!(v.len(), count as usize);
                prop_assert_eq!(v.is_empty(), count == 0);
                prop_assert_eq!(bytes.len(), encoded_len(v.len()));
                prop_assert_eq!(v.record_bytes(), &bytes[EVENT_BATCH_HEADER_LEN..]);
                prop_assert_eq!(v.iter().len(), v.len());
                prop_assert_eq!(v.iter().count(), v.len());
                prop_assert_eq!(v.get(v.len()), None);
                let events: Vec<Event> = v.iter().collect();
                let mut previous = 0;
                for (i, (e, &(x, y, tp))) in events.iter().zip(&recs).enumerate() {
                    prop_assert_eq!(v.get(i), Some(*e));
                    prop_assert_eq!((e.x, e.y, e.t_offset_us), (x, y, offset(tp)));
                    prop_assert_eq!(e.polarity == Polarity::On, tp >> 31 == 1);
                    prop_assert!(e.x < width && e.y < height, "event {} at ({}, {})", i, e.x, e.y);
                    prop_assert!(e.t_offset_us <= span_us && e.t_offset_us >= previous);
                    prop_assert!(t_start_us.checked_add(u64::from(e.t_offset_us)).is_some());
                    previous = e.t_offset_us;
                }
                prop_assert!(v.iter().rev().eq(events.iter().rev().copied()));
                let mut again = Vec::new();
                encode_event_batch(h, &events, &mut again).unwrap();
                prop_assert_eq!(again, bytes);
            }
        }
    }
}
