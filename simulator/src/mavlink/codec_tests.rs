//! Tests of datagram decoding: good frames in any number and version, and every kind of
//! bad input counted, never panicking.

use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkReader, MessageData};
use proptest::prelude::*;

use super::codec::*;

fn gcs() -> MavHeader {
    MavHeader { system_id: 255, component_id: 190, sequence: 3 }
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn arm() -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 1.0,
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        target_system: 1,
        target_component: 1,
        ..COMMAND_LONG_DATA::DEFAULT
    })
}

fn decode(buf: &[u8]) -> (Vec<Decoded>, DecodeCounters) {
    let mut c = DecodeCounters::default();
    let mut out = Vec::new();
    decode_datagram(buf, &mut c, |d| out.push(d));
    (out, c)
}

fn msg(d: &Decoded) -> &MavMessage {
    match d {
        Decoded::Message { msg, .. } => msg,
        other => panic!("expected a message, got {other:?}"),
    }
}

#[test]
fn several_frames_of_both_versions_in_one_datagram() {
    let mut buf = encode_v2(gcs(), &heartbeat());
    buf.extend(encode_v1(gcs(), &heartbeat()));
    buf.extend(encode_v2(gcs(), &arm()));
    let (items, c) = decode(&buf);
    assert_eq!(items.len(), 3);
    assert_eq!(msg(&items[0]), &heartbeat());
    assert_eq!(msg(&items[2]), &arm());
    match &items[1] {
        Decoded::Message { version, header, .. } => {
            assert_eq!(*version, mavlink::MavlinkVersion::V1);
            assert_eq!(header.system_id, 255);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(c.frames_ok, 3);
    assert_eq!(c.garbage_bytes, 0);
    assert_eq!(c.rejected(), 0);
}

#[test]
fn bad_crc_is_counted_and_the_next_frame_still_decodes() {
    let mut bad = encode_v2(gcs(), &arm());
    let n = bad.len();
    bad[n - 1] ^= 0x5A;
    let mut buf = bad.clone();
    buf.extend(encode_v2(gcs(), &heartbeat()));
    let (items, c) = decode(&buf);
    assert_eq!(items.len(), 1, "the corrupted arm must not come through");
    assert_eq!(msg(&items[0]), &heartbeat());
    assert_eq!(c.bad_crc, 1);
    assert!(c.garbage_bytes >= bad.len() as u64 - 1);
}

#[test]
fn noise_truncation_and_unknown_ids_are_counted() {
    let (items, c) = decode(&[0x00, 0x11, 0x22, 0x33]);
    assert!(items.is_empty());
    assert_eq!(c.garbage_bytes, 4);

    let frame = encode_v2(gcs(), &arm());
    let (items, c) = decode(&frame[..frame.len() - 3]);
    assert!(items.is_empty());
    assert_eq!(c.truncated, 1);
    assert_eq!(c.garbage_bytes, frame.len() as u64 - 3);

    // Noise holding a marker and a length past the datagram's end does not hide the frames
    // after it.
    for noise in [&[0xFE, 0xFF, 0x00][..], &[0xFD, 0xFF], &[0xFD]] {
        let mut buf = noise.to_vec();
        buf.extend(encode_v2(gcs(), &heartbeat()));
        let (items, c) = decode(&buf);
        assert_eq!(items.len(), 1, "{noise:?}");
        assert_eq!((c.truncated, c.garbage_bytes), (0, noise.len() as u64), "{noise:?}");
    }

    // A well-formed frame whose id (0x0ABCDE) is not in the dialect, followed by a good one.
    let mut buf = vec![0xFD, 4, 0, 0, 7, 255, 190, 0xDE, 0xBC, 0x0A, 1, 2, 3, 4, 0, 0];
    buf.extend(encode_v2(gcs(), &heartbeat()));
    let (items, c) = decode(&buf);
    assert_eq!(items.len(), 1);
    assert_eq!(c.unknown_messages, 1);
    assert_eq!(c.garbage_bytes, 0);
}

#[test]
fn a_command_outside_the_dialect_is_reported_for_an_unsupported_ack() {
    let mut frame = encode_v2(gcs(), &arm());
    // Patch the command id (payload offset 10 + 28) to 31999 and redo the CRC.
    frame[38..40].copy_from_slice(&31_999u16.to_le_bytes());
    let crc_end = frame.len() - 2;
    let crc = mavlink::calculate_crc(&frame[1..crc_end], COMMAND_LONG_DATA::EXTRA_CRC);
    frame[crc_end..].copy_from_slice(&crc.to_le_bytes());
    let (items, c) = decode(&frame);
    assert_eq!(c.frames_ok, 1);
    match &items[..] {
        [Decoded::UnknownCommand { command, target_system, target_component, header }] => {
            assert_eq!((*command, *target_system, *target_component), (31_999, 1, 1));
            assert_eq!(header.system_id, 255);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn raw_ack_for_an_unknown_command_is_a_valid_frame() {
    let mut enc = FrameEncoder::new(1, 1);
    let bytes = enc.encode_ack_for_raw_command(31_999, MavResult::MAV_RESULT_UNSUPPORTED, 255, 190).to_vec();
    // rust-mavlink's own reader accepts it: the CRC is right. Its command is not in the
    // dialect, so parsing stops at the enum, but the frame itself must pass the CRC check.
    let mut reader = MavlinkReader::new(&bytes[..]);
    let raw = reader.read_any_raw_message::<MavMessage>();
    let raw = raw.expect("frame with a valid CRC");
    assert_eq!(raw.message_id(), 77);
    assert_eq!(&raw.payload()[..2], &31_999u16.to_le_bytes());
    assert_eq!(raw.payload()[2], MavResult::MAV_RESULT_UNSUPPORTED as u8);
}

#[test]
fn encoder_counts_sequence_and_frames_parse_with_rust_mavlink() {
    let mut enc = FrameEncoder::new(1, 1);
    let mut all = Vec::new();
    for _ in 0..3 {
        all.extend_from_slice(enc.encode(&heartbeat()));
    }
    assert_eq!(enc.sequence(), 3);
    let mut reader = MavlinkReader::new(&all[..]);
    for seq in 0..3u8 {
        let (h, m) = reader.read_any_message::<MavMessage>().expect("valid frame");
        assert_eq!((h.system_id, h.component_id, h.sequence), (1, 1, seq));
        assert_eq!(m, heartbeat());
    }
}

/// Overlapping unknown-id candidates that each end on a marker (v2 headers of id 0xFCxxxx
/// interleaved with v1 markers), a valid HEARTBEAT every 240 bytes: every frame is found, and
/// each position is examined at most once (it was once per overlapping candidate, ~2 000
/// times for a 64 KB datagram).
#[test]
fn overlapping_unknown_candidates_cost_linear_work_and_lose_no_frame() {
    let hb = encode_v2(gcs(), &heartbeat());
    let mut buf = Vec::new();
    let mut frames = 0;
    while buf.len() + 240 + hb.len() <= 64_000 {
        for _ in 0..60 {
            buf.extend_from_slice(&[0xFD, 0xFC, 0x00, 0xFE]);
        }
        buf.extend_from_slice(&hb);
        frames += 1;
    }
    let (items, c) = decode(&buf);
    assert_eq!(items.len(), frames, "{c:?}");
    assert!(items.iter().all(|d| msg(d) == &heartbeat()));
    let work = unknown_id_scan_work(&buf);
    assert!(work <= buf.len(), "{work} positions examined for {} bytes", buf.len());
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic_and_are_all_accounted(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let (items, c) = decode(&bytes);
        prop_assert_eq!(c.datagrams, 1);
        prop_assert_eq!(c.frames_ok as usize, items.len());
    }

    /// Noise with frame markers in it (0xFD, 0xFE) makes candidate frames that fail their
    /// CRC, are cut off or hold an unknown message id; the scan still finds the real frame.
    #[test]
    fn a_good_frame_survives_noise_with_markers_in_front(
        noise in proptest::collection::vec(prop_oneof![Just(0xFDu8), Just(0xFEu8), any::<u8>()], 0..64),
    ) {
        let mut buf = noise.clone();
        let good = encode_v2(gcs(), &arm());
        buf.extend(&good);
        let (items, c) = decode(&buf);
        prop_assert!(items.last().is_some_and(|d| msg(d) == &arm()), "{:?} {:?} good {}", items, c, good.len());
        prop_assert_eq!(c.frames_ok as usize, items.len());
        // Every noise byte is garbage or inside a rejected candidate.
        prop_assert!(c.garbage_bytes <= noise.len() as u64);
    }

    #[test]
    fn a_good_frame_survives_noise_in_front(noise in proptest::collection::vec(0u8..0xF0, 0..64)) {
        let mut buf = noise.clone();
        buf.extend(encode_v2(gcs(), &arm()));
        let (items, c) = decode(&buf);
        prop_assert_eq!(items.len(), 1);
        prop_assert_eq!(c.garbage_bytes, noise.len() as u64);
    }
}
