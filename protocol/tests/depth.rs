//! Depth image v1: round trips, robustness against arbitrary bytes, and one rejection test
//! per validation rule, on messages built by hand from the documented layout.

use neuronav_protocol::ProtocolError;
use neuronav_protocol::depth::{
    CameraIntrinsics, CameraPose, DEPTH_IMAGE_HEADER_LEN, DEPTH_INVALID, DepthImageHeader, DepthImageView,
    encode_depth_image, encoded_len,
};
use proptest::prelude::*;

/// Header fields in wire order.
#[derive(Clone, Copy)]
struct RawHeader {
    magic: [u8; 4],
    version: u16,
    header_len: u16,
    width: u16,
    height: u16,
    seq: u32,
    t_us: u64,
    k: [f32; 4],
    pos: [f64; 3],
    q: [f64; 4],
}

const GOOD: RawHeader = RawHeader {
    magic: *b"NVDP",
    version: 1,
    header_len: 96,
    width: 3,
    height: 2,
    seq: 77,
    t_us: 123_456_789,
    k: [2.0, 2.5, 1.0, 0.5],
    pos: [1.0, -2.0, -1.5],
    q: [0.5, 0.5, 0.5, 0.5],
};

const GOOD_VALUES: [u16; 6] = [0, 1, 1500, 65535, 2000, 0];

fn raw(h: RawHeader, values: &[u16]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&h.magic);
    b.extend_from_slice(&h.version.to_le_bytes());
    b.extend_from_slice(&h.header_len.to_le_bytes());
    b.extend_from_slice(&h.width.to_le_bytes());
    b.extend_from_slice(&h.height.to_le_bytes());
    b.extend_from_slice(&h.seq.to_le_bytes());
    b.extend_from_slice(&h.t_us.to_le_bytes());
    h.k.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
    h.pos.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
    h.q.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
    values.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
    b
}

fn header_of(h: &RawHeader) -> DepthImageHeader {
    DepthImageHeader {
        width: h.width,
        height: h.height,
        seq: h.seq,
        t_us: h.t_us,
        intrinsics: CameraIntrinsics { fx: h.k[0], fy: h.k[1], cx: h.k[2], cy: h.k[3] },
        pose: CameraPose { pos_ned_m: h.pos, q_cam_to_ned_wxyz: h.q },
    }
}

fn parse_err(bytes: &[u8]) -> ProtocolError {
    DepthImageView::parse(bytes).expect_err("must be rejected")
}

fn field_of(e: &ProtocolError) -> &'static str {
    match e {
        ProtocolError::FieldOutOfRange { field, .. } => field,
        other => panic!("not a field error: {other}"),
    }
}

#[test]
fn hand_built_message_decodes_to_the_documented_values() {
    let bytes = raw(GOOD, &GOOD_VALUES);
    assert_eq!(bytes.len() as u64, encoded_len(3, 2));
    let v = DepthImageView::parse(&bytes).unwrap();
    assert_eq!(v.header(), &header_of(&GOOD));
    assert_eq!((v.width(), v.height()), (3, 2));
    assert_eq!(v.get_mm(0, 0), DEPTH_INVALID);
    assert_eq!(v.get_mm(2, 0), 1500);
    assert_eq!(v.get_mm(0, 1), 65535);
    assert_eq!(v.get(3, 0), None);
    assert_eq!(v.get(0, 2), None);
    assert_eq!(v.depth_m(0, 0), None, "0 is invalid");
    assert_eq!(v.depth_m(2, 0), Some(1.5));
    assert_eq!(v.depth_m(1, 1), Some(2.0));
    assert_eq!(v.depth_m(9, 9), None, "outside");
    assert!(v.iter().eq(GOOD_VALUES));
    let rows: Vec<Vec<u16>> = v.rows().map(|r| r.collect()).collect();
    assert_eq!(rows, [vec![0, 1, 1500], vec![65535, 2000, 0]]);
    assert!(v.row(1).unwrap().eq([65535, 2000, 0]));
    assert!(v.row(2).is_none());
    // Iterators borrow the bytes, not the view.
    let rows = DepthImageView::parse(&bytes).unwrap().rows();
    assert_eq!(rows.len(), 2);
    let mut copy = vec![9; 100];
    v.copy_to(&mut copy);
    assert_eq!(copy, GOOD_VALUES);
}

#[test]
#[should_panic(expected = "outside the 3x2 depth image")]
fn get_mm_outside_the_image_panics_like_indexing() {
    let bytes = raw(GOOD, &GOOD_VALUES);
    DepthImageView::parse(&bytes).unwrap().get_mm(3, 0);
}

#[test]
fn unproject_inverts_the_documented_projection() {
    let k = CameraIntrinsics { fx: 400.0, fy: 410.0, cx: 320.0, cy: 240.0 };
    let p = k.unproject(420.0, 158.0, 2.0);
    // u = fx * x / z + cx, v = fy * y / z + cy.
    assert!((k.fx * p[0] / p[2] + k.cx - 420.0).abs() < 1e-4);
    assert!((k.fy * p[1] / p[2] + k.cy - 158.0).abs() < 1e-4);
    assert_eq!(p[2], 2.0);
}

#[test]
fn encoder_writes_the_hand_built_bytes_and_reuses_the_buffer() {
    let mut out = Vec::with_capacity(1024);
    out.push(42);
    let ptr = out.as_ptr();
    encode_depth_image(&header_of(&GOOD), &GOOD_VALUES, &mut out).unwrap();
    assert_eq!(out, raw(GOOD, &GOOD_VALUES));
    assert_eq!(out.as_ptr(), ptr);
}

#[test]
fn framing_rules_are_enforced() {
    let bytes = raw(GOOD, &GOOD_VALUES);
    for len in [0, 1, 4, 95] {
        assert!(matches!(
            parse_err(&bytes[..len]),
            ProtocolError::Truncated { len: l, min: 96, .. } if l == len
        ));
    }
    let e = parse_err(&raw(RawHeader { magic: *b"NVEV", ..GOOD }, &GOOD_VALUES));
    assert!(matches!(e, ProtocolError::BadMagic { found, .. } if &found == b"NVEV"));
    let e = parse_err(&raw(RawHeader { version: 0, ..GOOD }, &GOOD_VALUES));
    assert!(matches!(e, ProtocolError::UnsupportedVersion { found: 0, supported: 1, .. }));
    let e = parse_err(&raw(RawHeader { header_len: 32, ..GOOD }, &GOOD_VALUES));
    assert!(matches!(e, ProtocolError::BadHeaderLen { found: 32, expected: 96, .. }));
    // One value short, one value too many, one stray byte.
    for (values, extra, actual) in
        [(&GOOD_VALUES[..5], 0, 106), (&[0; 7][..], 0, 110), (&GOOD_VALUES[..], 1, 109)]
    {
        let mut b = raw(GOOD, values);
        b.resize(b.len() + extra, 0);
        match parse_err(&b) {
            ProtocolError::LengthMismatch { value: 6, expected: 108, actual: a, .. } => assert_eq!(a, actual),
            other => panic!("{other}"),
        }
    }
    // Declared size far bigger than the message.
    let e = parse_err(&raw(RawHeader { width: u16::MAX, height: u16::MAX, ..GOOD }, &GOOD_VALUES));
    assert!(matches!(e, ProtocolError::LengthMismatch { .. }), "{e}");
}

#[test]
fn lengths_of_the_largest_images_do_not_wrap() {
    // 96 + 2 * w * h needs 34 bits at the largest sizes: in a 32-bit usize it would wrap.
    assert_eq!(encoded_len(u16::MAX, u16::MAX), 8_589_672_546);
    assert_eq!(encoded_len(u16::MAX, u16::MAX), 96 + 2 * 65_535 * 65_535);
    assert_eq!(encoded_len(65_535, 32_769), 4_295_032_926);
    assert!(encoded_len(65_535, 32_769) > u64::from(u32::MAX));
    assert_eq!(encoded_len(1, 1), 98);
    // A message as long as the 32-bit wrapped length (4_295_032_926 mod 2^32 = 65_630) is
    // refused: its values would hold 32_767 pixels of the 2_147_516_415 the header claims.
    let wrapped = (encoded_len(65_535, 32_769) % (1u64 << 32)) as usize;
    assert_eq!(wrapped, 65_630);
    let values = vec![1u16; (wrapped - DEPTH_IMAGE_HEADER_LEN) / 2];
    let bytes = raw(RawHeader { width: 65_535, height: 32_769, ..GOOD }, &values);
    assert_eq!(bytes.len(), wrapped);
    match parse_err(&bytes) {
        ProtocolError::LengthMismatch { value, expected, actual, .. } => {
            assert_eq!((value, expected, actual), (2_147_516_415, 4_295_032_926, 65_630));
        }
        other => panic!("{other}"),
    }
}

#[test]
fn header_value_rules_are_enforced() {
    let check = |h: RawHeader, field: &str| {
        let e = parse_err(&raw(h, &GOOD_VALUES));
        assert_eq!(field_of(&e), field, "{e}");
        // The same header is refused by the encoder.
        let mut out = Vec::new();
        let enc = encode_depth_image(&header_of(&h), &GOOD_VALUES, &mut out).unwrap_err();
        assert_eq!(field_of(&enc), field);
        assert!(out.is_empty());
        e.to_string()
    };
    check(RawHeader { width: 0, ..GOOD }, "width");
    check(RawHeader { height: 0, ..GOOD }, "height");
    for (i, name) in ["fx", "fy"].into_iter().enumerate() {
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let mut k = GOOD.k;
            k[i] = bad;
            let msg = check(RawHeader { k, ..GOOD }, name);
            assert!(msg.contains("finite and > 0"), "{msg}");
        }
    }
    for (i, name) in [(2, "cx"), (3, "cy")] {
        let mut k = GOOD.k;
        k[i] = f32::NEG_INFINITY;
        check(RawHeader { k, ..GOOD }, name);
        k[i] = -5.0; // A principal point outside the image is allowed (cropped images).
        assert!(DepthImageView::parse(&raw(RawHeader { k, ..GOOD }, &GOOD_VALUES)).is_ok());
    }
    for i in 0..3 {
        let mut pos = GOOD.pos;
        pos[i] = f64::NAN;
        check(RawHeader { pos, ..GOOD }, ["pos_ned_m[0]", "pos_ned_m[1]", "pos_ned_m[2]"][i]);
    }
    let mut q = GOOD.q;
    q[3] = f64::INFINITY;
    check(RawHeader { q, ..GOOD }, "q_cam_to_ned_wxyz[3]");
    let msg = check(RawHeader { q: [1.0, 0.0, 0.0, 1e-2], ..GOOD }, "q_cam_to_ned_wxyz (norm)");
    assert!(msg.contains("within 1e-6 of 1"), "{msg}");
    check(RawHeader { q: [0.0; 4], ..GOOD }, "q_cam_to_ned_wxyz (norm)");
    // Inside the tolerance is accepted.
    let ok = RawHeader { q: [1.0 + 5e-7, 0.0, 0.0, 0.0], ..GOOD };
    assert!(DepthImageView::parse(&raw(ok, &GOOD_VALUES)).is_ok());
}

#[test]
fn encoder_checks_the_value_count() {
    let mut out = Vec::new();
    let e = encode_depth_image(&header_of(&GOOD), &[1, 2, 3], &mut out).unwrap_err();
    assert!(matches!(e, ProtocolError::LengthMismatch { expected: 6, actual: 3, .. }), "{e}");
    assert!(out.is_empty());
}

fn valid_image() -> impl Strategy<Value = (DepthImageHeader, Vec<u16>)> {
    let k = (1e-3f32..1e5, 1e-3f32..1e5, -1e4f32..1e4, -1e4f32..1e4);
    let pos = proptest::array::uniform3(-1e6f64..1e6);
    let q = proptest::array::uniform4(-1.0f64..1.0).prop_filter_map("non-zero", |q| {
        let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        (n > 1e-3).then(|| q.map(|c| c / n))
    });
    (1u16..=40, 1u16..=30, any::<u32>(), any::<u64>(), k, pos, q).prop_flat_map(
        |(width, height, seq, t_us, (fx, fy, cx, cy), pos_ned_m, q_cam_to_ned_wxyz)| {
            let h = DepthImageHeader {
                width,
                height,
                seq,
                t_us,
                intrinsics: CameraIntrinsics { fx, fy, cx, cy },
                pose: CameraPose { pos_ned_m, q_cam_to_ned_wxyz },
            };
            let n = h.pixel_count();
            (Just(h), proptest::collection::vec(any::<u16>(), n..=n))
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    #[test]
    fn round_trip((h, values) in valid_image()) {
        let mut buf = Vec::new();
        encode_depth_image(&h, &values, &mut buf).unwrap();
        prop_assert_eq!(buf.len(), DEPTH_IMAGE_HEADER_LEN + 2 * values.len());
        let v = DepthImageView::parse(&buf).unwrap();
        prop_assert_eq!(v.header(), &h);
        prop_assert!(v.iter().eq(values.iter().copied()));
        let (x, y) = (h.width - 1, h.height - 1);
        prop_assert_eq!(v.get_mm(x, y), *values.last().unwrap());
    }

    #[test]
    fn corrupted_messages_never_panic_and_accepted_ones_are_canonical(
        (h, values) in valid_image(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..4),
    ) {
        let mut buf = Vec::new();
        encode_depth_image(&h, &values, &mut buf).unwrap();
        for (at, xor) in flips {
            let i = at.index(buf.len());
            buf[i] ^= xor;
        }
        if let Ok(v) = DepthImageView::parse(&buf) {
            let mut again = Vec::new();
            let decoded: Vec<u16> = v.iter().collect();
            encode_depth_image(v.header(), &decoded, &mut again).unwrap();
            prop_assert_eq!(again, buf);
        }
    }
}

/// Image sizes: small ones (including 0), ones at the top of the u16 range, and any.
fn sizes() -> impl Strategy<Value = (u16, u16)> {
    let dim = || prop_oneof![3 => 0u16..8, 2 => 1u16..64, 1 => 65_500u16..=65_535, 1 => any::<u16>()];
    prop_oneof![
        6 => (dim(), dim()),
        // 2 * w * h just above a multiple of 2^32: a 32-bit wrap would give a short length.
        1 => Just((65_535, 32_769)),
        1 => Just((65_535, 65_535)),
    ]
}

/// How long the body is: near the declared size, near its 32-bit wrap, or anything short.
#[derive(Debug, Clone)]
enum BodyLen {
    Exact(i64),
    Wrapped32(i64),
    Any(u64),
}

fn body_len() -> impl Strategy<Value = BodyLen> {
    prop_oneof![
        3 => Just(BodyLen::Exact(0)),
        1 => (-2i64..=2).prop_map(BodyLen::Exact),
        1 => (-2i64..=2).prop_map(BodyLen::Wrapped32),
        1 => (0u64..300).prop_map(BodyLen::Any),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        if let Ok(v) = DepthImageView::parse(&bytes) {
            prop_assert_eq!(v.iter().len(), v.header().pixel_count());
        }
    }

    /// A valid header prefix with arbitrary sizes and tail, so the size checks are exercised.
    #[test]
    fn arbitrary_sizes_never_panic(
        width in 0u16..6, height in 0u16..6, tail in proptest::collection::vec(any::<u8>(), 0..80),
    ) {
        let mut bytes = raw(RawHeader { width, height, ..GOOD }, &[]);
        bytes.extend_from_slice(&tail);
        let expect_ok = width > 0 && height > 0 && tail.len() == 2 * usize::from(width) * usize::from(height);
        prop_assert_eq!(DepthImageView::parse(&bytes).is_ok(), expect_ok);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    /// A valid magic, version and header length, then arbitrary header fields and body: any
    /// size up to 65535 x 65535 with a short body (including the lengths a 32-bit wrap of
    /// `2 * width * height` would give), and valid or arbitrary intrinsics and pose. Decoding
    /// never panics, accepts exactly the messages the rules allow, and what it accepts is
    /// consistent through every accessor.
    #[test]
    fn any_header_behind_a_valid_prefix_is_decoded_consistently(
        (width, height) in sizes(),
        k in prop_oneof![4 => Just(GOOD.k), 1 => any::<[u32; 4]>().prop_map(|b| b.map(f32::from_bits))],
        pos in prop_oneof![4 => Just(GOOD.pos), 1 => any::<[u64; 3]>().prop_map(|b| b.map(f64::from_bits))],
        q in prop_oneof![
            3 => Just(GOOD.q),
            1 => Just([1.0, 0.0, 0.0, 0.0]),
            1 => any::<[u64; 4]>().prop_map(|b| b.map(f64::from_bits)),
        ],
        (seq, t_us) in any::<(u32, u64)>(),
        body_len in body_len(),
        fill in any::<u16>(),
    ) {
        let header = RawHeader { width, height, seq, t_us, k, pos, q, ..GOOD };
        let exact = 2 * u64::from(width) * u64::from(height);
        let len = match body_len {
            BodyLen::Exact(delta) => exact.saturating_add_signed(delta).min(10_000),
            BodyLen::Wrapped32(delta) => (exact % (1 << 32)).saturating_add_signed(delta).min(70_000),
            BodyLen::Any(n) => n,
        } as usize;
        let values: Vec<u16> = (0..len / 2).map(|i| fill.wrapping_add(i as u16)).collect();
        let mut bytes = raw(header, &values);
        if len % 2 == 1 {
            bytes.push(0xA5);
        }
        let fields_ok = header_of(&header).validate().is_ok();
        let expect_ok = fields_ok && len as u64 == exact;
        match DepthImageView::parse(&bytes) {
            Err(e) => {
                prop_assert!(!expect_ok, "rejected: {}", e);
                if fields_ok {
                    let is_length = matches!(e, ProtocolError::LengthMismatch { .. });
                    prop_assert!(is_length, "{}", e);
                }
            }
            Ok(v) => {
                prop_assert!(expect_ok);
                let (w, h) = (usize::from(width), usize::from(height));
                prop_assert_eq!(v.header(), &header_of(&header));
                prop_assert_eq!(bytes.len() as u64, encoded_len(width, height));
                prop_assert_eq!(v.header().pixel_count(), w * h);
                prop_assert_eq!(v.iter().len(), w * h);
                prop_assert!(v.iter().eq(values.iter().copied()));
                prop_assert_eq!(v.rows().len(), h);
                prop_assert!(v.rows().all(|r| r.len() == w));
                prop_assert_eq!(v.get(width - 1, height - 1), values.last().copied());
                prop_assert_eq!(v.get(0, 0), values.first().copied());
                prop_assert_eq!(v.get(width, 0), None);
                prop_assert_eq!(v.get(0, height), None);
                prop_assert!(v.row(height - 1).is_some_and(|r| r.len() == w));
                prop_assert!(v.row(height).is_none());
                let mut again = Vec::new();
                encode_depth_image(v.header(), &values, &mut again).unwrap();
                prop_assert_eq!(again, bytes);
            }
        }
    }
}
