//! Reads the events of an AEDAT4 recording (iniVation DV format) with the `aedat` crate:
//! LZ4/ZSTD-compressed flatbuffer packets of `{t µs, x, y, on}`. Only the event stream is
//! read; frames, IMU samples and triggers are counted and skipped.
//!
//! The file's layout is checked first ([`super::aedat_layout`]), so that the decoder only
//! ever sees a verified header and packet lengths that fit in the file. A packet that still
//! cannot be decoded (bad compression, unknown stream, failed verification) is skipped and
//! counted in [`AedatSummary::bad_packets`]; a file that ends early is read up to its last
//! complete packet and reported in [`AedatSummary::truncation`].

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use aedat::base::{Decoder, ParseError, StreamContent};
use serde::Serialize;

use super::aedat_layout::{self, Layout, LayoutError, Truncation};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum AedatError {
    #[error("{path}: {error}")]
    Layout { path: PathBuf, error: LayoutError },
    #[error("{path}: parsing the stream description: {detail}")]
    Description { path: PathBuf, detail: String },
    #[error("{path}: no event stream in the file's description")]
    NoEventStream { path: PathBuf },
}

/// What was in the file besides the events handed to the callback.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct AedatSummary {
    pub width: u16,
    pub height: u16,
    pub file_bytes: u64,
    /// Packet compression named by the header.
    pub compression: String,
    pub event_packets: u64,
    pub frame_packets: u64,
    pub imu_packets: u64,
    pub trigger_packets: u64,
    /// Packets of event streams other than the one read.
    pub other_event_packets: u64,
    /// Packets that could not be decoded or failed verification (skipped).
    pub bad_packets: u64,
    /// Why the first bad packet was skipped.
    pub first_bad_packet: Option<String>,
    /// Set when the file ends before its packet data does.
    pub truncation: Option<Truncation>,
    pub events: u64,
}

/// An open AEDAT4 file.
pub struct AedatEvents {
    path: PathBuf,
    layout: Layout,
    decoder: Decoder,
    stream_id: u32,
    width: u16,
    height: u16,
}

impl std::fmt::Debug for AedatEvents {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AedatEvents")
            .field("path", &self.path)
            .field("layout", &self.layout)
            .field("stream_id", &self.stream_id)
            .field("width", &self.width)
            .field("height", &self.height)
            .finish()
    }
}

/// The decoder's error with its cause: its own messages drop it ("IO error").
fn describe(e: &ParseError) -> String {
    match e {
        ParseError::Io(io) => format!("I/O error: {:?}: {io}", io.kind()),
        other => {
            let mut s = other.to_string();
            let mut cause = std::error::Error::source(other);
            while let Some(c) = cause {
                s = format!("{s}: {c}");
                cause = c.source();
            }
            s
        }
    }
}

impl AedatEvents {
    /// Opens `path`, checks its layout and finds its (first) event stream.
    pub fn open(path: &Path) -> Result<Self, AedatError> {
        let layout =
            aedat_layout::check(path).map_err(|error| AedatError::Layout { path: path.to_owned(), error })?;
        // The decoder reads the verified header again, without its size prefix; an object the
        // verifier found inside the prefix bytes (a crafted header) would make it panic.
        let description = |detail: String| AedatError::Description { path: path.to_owned(), detail };
        let decoder = catch_unwind(|| Decoder::new_from_file(path))
            .map_err(|_| description("the header's layout is not one the decoder can read".into()))?
            .map_err(|e| description(describe(&e)))?;
        let (stream_id, width, height) = decoder
            .id_to_stream
            .iter()
            .filter(|(_, s)| matches!(s.content, StreamContent::Events))
            .map(|(&id, s)| (id, s.width, s.height))
            .min_by_key(|&(id, ..)| id)
            .ok_or_else(|| AedatError::NoEventStream { path: path.to_owned() })?;
        Ok(Self { path: path.to_owned(), layout, decoder, stream_id, width, height })
    }

    /// Sensor size of the event stream (width, height).
    pub fn resolution(&self) -> (u16, u16) {
        (self.width, self.height)
    }

    /// Calls `f(t_us, x, y, on)` for every event of the complete packets, in file order.
    pub fn for_each_event(self, mut f: impl FnMut(i64, i16, i16, bool)) -> AedatSummary {
        let Self { path, layout, mut decoder, stream_id, width, height } = self;
        let mut s = AedatSummary {
            width,
            height,
            file_bytes: layout.file_bytes,
            compression: layout.compression.to_owned(),
            truncation: layout.truncation,
            ..AedatSummary::default()
        };
        if let Some(t) = &s.truncation {
            tracing::warn!(
                file = %path.display(),
                file_bytes = t.file_bytes,
                expected_end_byte = t.expected_end_byte,
                "truncated recording: reading the packets up to byte {}", t.complete_end_byte
            );
        }
        for (n, &offset) in layout.packet_offsets.iter().enumerate() {
            // The layout check leaves one decoder panic possible: a packet that decompresses
            // to fewer bytes than a flatbuffer identifier. It is caught and the packet skipped
            // (the decoder has read the whole packet by then).
            let next = catch_unwind(AssertUnwindSafe(|| decoder.next()));
            let packet = match next {
                Ok(Some(Ok(p))) => p,
                Ok(None) => break,
                Ok(Some(Err(e))) => {
                    s.bad(&format!("packet {n} at byte {offset}: {}", describe(&e)));
                    continue;
                }
                Err(_) => {
                    s.bad(&format!("packet {n} at byte {offset}: too short to hold a flatbuffer"));
                    continue;
                }
            };
            if packet.stream_id != stream_id {
                match decoder.id_to_stream.get(&packet.stream_id).map(|st| st.content) {
                    Some(StreamContent::Frame) => s.frame_packets += 1,
                    Some(StreamContent::Imus) => s.imu_packets += 1,
                    Some(StreamContent::Triggers) => s.trigger_packets += 1,
                    Some(StreamContent::Events) | None => s.other_event_packets += 1,
                }
                continue;
            }
            match aedat::events_generated::size_prefixed_root_as_event_packet(&packet.buffer) {
                Ok(p) => {
                    s.event_packets += 1;
                    for e in p.elements().unwrap_or_default() {
                        f(e.t(), e.x(), e.y(), e.on());
                        s.events += 1;
                    }
                }
                Err(e) => s.bad(&format!("packet {n} at byte {offset}: not a valid event packet: {e}")),
            }
        }
        s
    }
}

impl AedatSummary {
    fn bad(&mut self, why: &str) {
        self.bad_packets += 1;
        tracing::warn!("skipping {why}");
        if self.first_bad_packet.is_none() {
            self.first_bad_packet = Some(why.to_owned());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dvs_stats::aedat_testfiles::{
        DESCRIPTION, FRAMES, LZ4, NONE, TestFile, event_packet, frame_packet, write,
    };
    use crate::dvs_stats::shipped_recording::shipped_recording;

    type Events = Vec<(i64, i16, i16, bool)>;

    fn read(bytes: &[u8]) -> Result<(Events, AedatSummary), AedatError> {
        let dir = tempfile::tempdir().unwrap();
        let file = AedatEvents::open(&write(dir.path(), bytes))?;
        let mut events = Vec::new();
        let s = file.for_each_event(|t, x, y, on| events.push((t, x, y, on)));
        Ok((events, s))
    }

    #[test]
    fn a_missing_or_foreign_file_is_a_clear_error() {
        let e = AedatEvents::open(Path::new("/nonexistent/x.aedat4")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/x.aedat4: opening the file: NotFound"), "{e}");
        let e = read(b"#!AER-DAT2.0\r\nnot an aedat4 file").unwrap_err();
        assert!(matches!(e, AedatError::Layout { error: LayoutError::Signature { .. }, .. }), "{e}");
    }

    #[test]
    fn a_valid_signature_with_a_garbage_header_is_an_error_not_a_panic() {
        let mut bytes = b"#!AER-DAT4.0\r\n".to_vec();
        bytes.extend_from_slice(&[0xff; 64]);
        assert!(matches!(read(&bytes), Err(AedatError::Layout { error: LayoutError::Header(_), .. })));
        let mut bytes = b"#!AER-DAT4.0\r\n".to_vec();
        bytes.extend_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
        bytes.extend_from_slice(&[0xff; 64]);
        let e = read(&bytes).unwrap_err();
        assert!(e.to_string().contains("header: announces 4294967280 bytes"), "{e}");
    }

    /// A header that verifies with its size prefix in front but has its vtable inside the
    /// prefix: the decoder, which reads it without the prefix, would panic on it.
    #[test]
    fn a_header_the_decoder_cannot_read_is_an_error_not_a_panic() {
        // Prefixed view: the length (0x0018_000A) is the vtable (10 bytes long, table 24
        // bytes); the root offset 0x0008_0004 doubles as the vtable's compression and
        // data-table field offsets (4, 8), the next u16 as the description's (16).
        let length = 0x0018_000Au32 as usize;
        let table = 4 + 0x0008_0004usize;
        let mut p = vec![0u8; 4 + length];
        p[..4].copy_from_slice(&(length as u32).to_le_bytes());
        p[4..8].copy_from_slice(&0x0008_0004u32.to_le_bytes());
        p[8..10].copy_from_slice(&16u16.to_le_bytes());
        p[table..table + 4].copy_from_slice(&(table as i32).to_le_bytes());
        let data_start = 14 + 4 + length as i64;
        p[table + 8..table + 16].copy_from_slice(&data_start.to_le_bytes());
        p[table + 16..table + 20].copy_from_slice(&4u32.to_le_bytes());
        let d = DESCRIPTION.as_bytes();
        p[table + 20..table + 24].copy_from_slice(&(d.len() as u32).to_le_bytes());
        p[table + 24..table + 24 + d.len()].copy_from_slice(d);
        let mut bytes = b"#!AER-DAT4.0\r\n".to_vec();
        bytes.extend_from_slice(&p);
        let e = read(&bytes).unwrap_err();
        assert!(e.to_string().contains("not one the decoder can read"), "{e}");
    }

    #[test]
    fn a_small_file_gives_its_events_and_counts_its_packets() {
        for compression in [NONE, LZ4] {
            let mut f = TestFile::events(compression, 3);
            f.packets.insert(1, (FRAMES, frame_packet()));
            let (events, s) = read(&f.bytes()).unwrap();
            assert_eq!(events.len(), 6);
            assert_eq!(events[2..4], [(10, 1, 1, true), (15, 1, 2, false)]);
            assert_eq!((s.width, s.height, s.events, s.event_packets, s.frame_packets), (8, 6, 6, 3, 1));
            assert_eq!((s.bad_packets, s.truncation), (0, None));
        }
    }

    #[test]
    fn bad_packets_are_skipped_and_counted_with_their_reason() {
        let mut f = TestFile::events(LZ4, 3);
        let mut broken = event_packet(&[(7, 0, 0, true)]);
        broken[24] = 0xF0; // the elements offset now points outside the buffer
        f.packets[1].1 = broken;
        let (events, s) = read(&f.bytes()).unwrap();
        assert_eq!((events.len(), s.event_packets, s.bad_packets), (4, 2, 1));
        let why = s.first_bad_packet.unwrap();
        assert!(why.starts_with("packet 1 at byte") && why.contains("not a valid event packet"), "{why}");
    }

    #[test]
    fn a_packet_that_decompresses_to_almost_nothing_is_skipped_not_a_panic() {
        let mut f = TestFile::events(LZ4, 2);
        f.packets[1].1 = vec![0; 4]; // a valid LZ4 frame of 4 bytes: no room for an identifier
        let (events, s) = read(&f.bytes()).unwrap();
        assert_eq!((events.len(), s.event_packets, s.bad_packets), (2, 1, 1), "{s:?}");
        assert!(s.first_bad_packet.unwrap().contains("too short"));
    }

    #[test]
    fn a_truncated_file_is_read_to_its_last_complete_packet_and_reported() {
        let f = TestFile::events(NONE, 3);
        let cut = f.packet_offsets()[2] as usize + 20;
        let (events, s) = read(&f.bytes()[..cut]).unwrap();
        assert_eq!((events.len(), s.event_packets, s.bad_packets), (4, 2, 0));
        let t = s.truncation.expect("reported");
        assert_eq!((t.file_bytes, t.complete_end_byte), (cut as u64, f.packet_offsets()[2]));
    }

    #[test]
    fn an_unknown_stream_is_a_bad_packet() {
        let mut f = TestFile::events(NONE, 2);
        f.packets[0].0 = 9;
        let (_, s) = read(&f.bytes()).unwrap();
        assert_eq!((s.event_packets, s.bad_packets), (1, 1));
        assert!(s.first_bad_packet.unwrap().contains("unknown stream id"));
    }

    /// The shipped recording cut at 3 MB: about half its packets, the cut reported, no error.
    #[test]
    fn the_shipped_recording_cut_short_is_read_up_to_the_cut() {
        let ws = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let full = std::fs::read(shipped_recording(ws).unwrap()).unwrap();
        let (events, s) = read(&full[..3_000_000]).unwrap();
        assert!((20_000..70_000).contains(&events.len()), "{}", events.len());
        let t = s.truncation.expect("reported");
        assert_eq!((t.file_bytes, t.expected_end_byte), (3_000_000, 6_122_043));
        assert!(t.complete_end_byte < 3_000_000 && s.bad_packets == 0, "{s:?}");
    }

    /// The shipped recording, pinned: a wrong polarity, axis or time base would change these.
    #[test]
    fn the_shipped_davis346_recording_decodes_to_its_known_figures() {
        let ws = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let path = shipped_recording(ws).unwrap();
        let file = AedatEvents::open(&path).unwrap();
        assert_eq!(file.resolution(), (346, 260));
        let (mut first, mut last, mut on, mut backwards) = (None, i64::MIN, 0u64, 0u64);
        let (mut x_range, mut y_range) = ((i16::MAX, i16::MIN), (i16::MAX, i16::MIN));
        let s = file.for_each_event(|t, x, y, p| {
            first.get_or_insert(t);
            backwards += u64::from(t < last);
            last = t;
            x_range = (x_range.0.min(x), x_range.1.max(x));
            y_range = (y_range.0.min(y), y_range.1.max(y));
            on += u64::from(p);
        });
        assert_eq!((s.events, on, first, backwards), (78_830, 41_257, Some(1_589_163_147_368_868), 0));
        assert_eq!((x_range, y_range), ((0, 345), (2, 259)));
        assert_eq!(
            (s.event_packets, s.frame_packets, s.imu_packets, s.trigger_packets, s.other_event_packets),
            (236, 59, 236, 177, 0)
        );
        assert_eq!((s.bad_packets, s.truncation, s.compression.as_str()), (0, None, "LZ4"));
    }
}
