//! Golden byte vectors: the checked-in files under `tests/golden/` pin the v1 wire formats,
//! so that neither the encoder nor the decoder can drift silently.
//!
//! The files are written by [`golden_event_batch`] and [`golden_depth_image`] below. After a
//! deliberate format change (which also needs a new version number), regenerate them with
//!
//! ```text
//! NEURONAV_REGENERATE_GOLDEN=1 cargo test --release -p neuronav-protocol --test golden
//! ```
//!
//! `tests/python/test_wire_formats.py` decodes the same files with Python's `struct` and
//! numpy from the crate docs alone and checks the same values.

use std::path::PathBuf;

use neuronav_protocol::depth::{
    CameraIntrinsics, CameraPose, DepthImageHeader, DepthImageView, encode_depth_image,
};
use neuronav_protocol::events::{Event, EventBatchHeader, EventBatchView, Polarity, encode_event_batch};

fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name)
}

/// Writes the file when regenerating, then returns what is checked in.
fn golden(name: &str, encoded: &[u8]) -> Vec<u8> {
    // Tests run in parallel and two of them touch each file.
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let path = golden_path(name);
    if std::env::var_os("NEURONAV_REGENERATE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, encoded).unwrap();
    }
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// 8x6 sensor, six events: both corners, both polarities, equal times, offsets 0 and span.
fn golden_event_batch() -> (EventBatchHeader, Vec<Event>) {
    let header =
        EventBatchHeader { width: 8, height: 6, seq: 42, t_start_us: 1_700_000_000_123_456, span_us: 1_000 };
    let ev = |x, y, t_offset_us, on: bool| Event {
        x,
        y,
        t_offset_us,
        polarity: if on { Polarity::On } else { Polarity::Off },
    };
    let events = vec![
        ev(0, 0, 0, false),
        ev(7, 5, 0, true),
        ev(3, 2, 250, true),
        ev(3, 2, 250, false),
        ev(6, 1, 999, false),
        ev(1, 4, 1_000, true),
    ];
    (header, events)
}

/// 4x3 image from a forward-looking camera on a level vehicle facing North: camera (RDF) to
/// NED is the rotation (w, x, y, z) = (0.5, 0.5, 0.5, 0.5). Two invalid pixels, one maximum.
fn golden_depth_image() -> (DepthImageHeader, Vec<u16>) {
    let header = DepthImageHeader {
        width: 4,
        height: 3,
        seq: 7,
        t_us: 1_700_000_000_200_000,
        intrinsics: CameraIntrinsics { fx: 3.5, fy: 3.25, cx: 1.5, cy: 1.0 },
        pose: CameraPose { pos_ned_m: [1.25, -2.5, -1.5], q_cam_to_ned_wxyz: [0.5, 0.5, 0.5, 0.5] },
    };
    let values = vec![0, 1000, 1500, 2000, 2500, 65535, 0, 1234, 4321, 500, 750, 9999];
    (header, values)
}

/// (encoder output, checked-in file) for the event batch.
fn event_batch_bytes() -> (Vec<u8>, Vec<u8>) {
    let (h, events) = golden_event_batch();
    let mut buf = Vec::new();
    encode_event_batch(&h, &events, &mut buf).unwrap();
    let file = golden("event_batch_v1.bin", &buf);
    (buf, file)
}

/// (encoder output, checked-in file) for the depth image.
fn depth_image_bytes() -> (Vec<u8>, Vec<u8>) {
    let (h, values) = golden_depth_image();
    let mut buf = Vec::new();
    encode_depth_image(&h, &values, &mut buf).unwrap();
    let file = golden("depth_image_v1.bin", &buf);
    (buf, file)
}

#[test]
fn event_batch_encoder_reproduces_the_golden_bytes() {
    let (buf, file) = event_batch_bytes();
    assert_eq!(buf, file, "encoder output differs from tests/golden/event_batch_v1.bin");
}

#[test]
fn event_batch_decoder_reads_the_golden_values() {
    let (_, file) = event_batch_bytes();
    assert_eq!(file.len(), 32 + 6 * 8);
    // A few bytes straight from the layout table.
    assert_eq!(&file[0..4], b"NVEV");
    assert_eq!(&file[4..8], &[1, 0, 32, 0]);
    assert_eq!(&file[12..16], &[6, 0, 0, 0]);
    // Second record: x = 7, y = 5, tp = 1 << 31 | 0.
    assert_eq!(&file[40..48], &[7, 0, 5, 0, 0, 0, 0, 0x80]);
    let v = EventBatchView::parse(&file).unwrap();
    let (h, events) = golden_event_batch();
    assert_eq!(v.header(), &h);
    assert_eq!(v.iter().collect::<Vec<_>>(), events);
    assert_eq!(v.header().t_start_us + u64::from(v.get(5).unwrap().t_offset_us), 1_700_000_000_124_456);
}

#[test]
fn depth_image_encoder_reproduces_the_golden_bytes() {
    let (buf, file) = depth_image_bytes();
    assert_eq!(buf, file, "encoder output differs from tests/golden/depth_image_v1.bin");
}

#[test]
fn depth_image_decoder_reads_the_golden_values() {
    let (_, file) = depth_image_bytes();
    assert_eq!(file.len(), 96 + 2 * 12);
    assert_eq!(&file[0..4], b"NVDP");
    assert_eq!(&file[4..12], &[1, 0, 96, 0, 4, 0, 3, 0]);
    assert_eq!(&file[24..28], &3.5f32.to_le_bytes());
    assert_eq!(&file[64..72], &0.5f64.to_le_bytes());
    // Pixel (1, 1) is value 5: 65535.
    assert_eq!(&file[96 + 10..96 + 12], &[0xFF, 0xFF]);
    let v = DepthImageView::parse(&file).unwrap();
    let (h, values) = golden_depth_image();
    assert_eq!(v.header(), &h);
    assert!(v.iter().eq(values));
    assert_eq!(v.get_mm(1, 1), 65535);
    assert_eq!(v.depth_m(0, 0), None);
    assert_eq!(v.depth_m(3, 2), Some(9.999));
}
