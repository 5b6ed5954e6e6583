//! Small AEDAT4 files built byte by byte for the reader's tests: an IOHeader and event packets
//! laid out as flatbuffers by hand, uncompressed or as LZ4 frames of stored blocks, so that
//! each test can damage exactly the part it is about.

use std::path::{Path, PathBuf};

use super::aedat_layout::SIGNATURE;

/// `Compression::None` and `Compression::Lz4` of the IOHeader.
pub(crate) const NONE: i32 = 0;
pub(crate) const LZ4: i32 = 1;
/// Stream ids of the description: events, frames.
pub(crate) const EVENTS: u32 = 0;
pub(crate) const FRAMES: u32 = 1;

/// A file: its compression, its packets (stream id, payload before compression) and whether
/// it ends with a data table (which the header then points at).
#[derive(Debug, Clone)]
pub(crate) struct TestFile {
    pub compression: i32,
    pub packets: Vec<(u32, Vec<u8>)>,
    pub data_table: bool,
}

impl TestFile {
    /// `n` event packets of two events each on an 8×6 sensor: packet k holds
    /// (t = 10k µs, x = k, y = 1, ON) and (t = 10k + 5 µs, x = k, y = 2, OFF).
    pub fn events(compression: i32, n: usize) -> Self {
        let packets = (0..n as i64)
            .map(|k| (EVENTS, event_packet(&[(10 * k, k as i16, 1, true), (10 * k + 5, k as i16, 2, false)])))
            .collect();
        Self { compression, packets, data_table: true }
    }

    fn header(&self, data_table_byte: i64) -> Vec<u8> {
        io_header(self.compression, data_table_byte, DESCRIPTION)
    }

    fn stored(&self, payload: &[u8]) -> Vec<u8> {
        if self.compression == LZ4 { lz4_stored(payload) } else { payload.to_vec() }
    }

    /// Byte offset of each packet.
    pub fn packet_offsets(&self) -> Vec<u64> {
        let mut at = (SIGNATURE.len() + 4 + self.header(0).len()) as u64;
        self.packets
            .iter()
            .map(|(_, p)| {
                let here = at;
                at += 8 + self.stored(p).len() as u64;
                here
            })
            .collect()
    }

    /// Where the data table starts (the end of the packets).
    pub fn data_table_byte(&self) -> u64 {
        let start = (SIGNATURE.len() + 4 + self.header(0).len()) as u64;
        start + self.packets.iter().map(|(_, p)| 8 + self.stored(p).len() as u64).sum::<u64>()
    }

    /// The whole file.
    pub fn bytes(&self) -> Vec<u8> {
        let table = if self.data_table { self.data_table_byte() as i64 } else { -1 };
        let header = self.header(table);
        let mut out = SIGNATURE.to_vec();
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        for (id, p) in &self.packets {
            let p = self.stored(p);
            out.extend_from_slice(&id.to_le_bytes());
            out.extend_from_slice(&(p.len() as u32).to_le_bytes());
            out.extend_from_slice(&p);
        }
        if self.data_table {
            out.extend_from_slice(&[0xAB; 24]); // not read
        }
        out
    }
}

/// Writes `bytes` to `dir/test.aedat4`.
pub(crate) fn write(dir: &Path, bytes: &[u8]) -> PathBuf {
    let path = dir.join("test.aedat4");
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Stream 0: events on an 8×6 sensor; stream 1: frames.
pub(crate) const DESCRIPTION: &str = concat!(
    r#"<dv version="2.0"><node name="outInfo" path="/mainloop/Recorder/outInfo/">"#,
    r#"<node name="0" path="/mainloop/Recorder/outInfo/0/">"#,
    r#"<attr key="typeIdentifier" type="string">EVTS</attr>"#,
    r#"<node name="info" path="/mainloop/Recorder/outInfo/0/info/">"#,
    r#"<attr key="sizeX" type="int">8</attr><attr key="sizeY" type="int">6</attr></node></node>"#,
    r#"<node name="1" path="/mainloop/Recorder/outInfo/1/">"#,
    r#"<attr key="typeIdentifier" type="string">FRME</attr>"#,
    r#"<node name="info" path="/mainloop/Recorder/outInfo/1/info/">"#,
    r#"<attr key="sizeX" type="int">8</attr><attr key="sizeY" type="int">6</attr></node></node>"#,
    r#"</node></dv>"#
);

/// An IOHeader flatbuffer, laid out to follow its 4-byte size prefix (the header length):
/// root offset, vtable (4 + 3 fields), table, description string.
pub(crate) fn io_header(compression: i32, data_table_byte: i64, description: &str) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&20u32.to_le_bytes()); // root: the table at 20
    for v in [10u16, 20, 4, 8, 16] {
        b.extend_from_slice(&v.to_le_bytes()); // vtable at 4: sizes, then field offsets
    }
    b.extend_from_slice(&[0; 6]);
    b.extend_from_slice(&16i32.to_le_bytes()); // table at 20: vtable at 20 − 16
    b.extend_from_slice(&compression.to_le_bytes());
    b.extend_from_slice(&data_table_byte.to_le_bytes()); // at 28: 8-aligned after the prefix
    b.extend_from_slice(&4u32.to_le_bytes()); // description at 36 + 4
    b.extend_from_slice(&(description.len() as u32).to_le_bytes());
    b.extend_from_slice(description.as_bytes());
    b.push(0);
    while b.len() % 4 != 0 {
        b.push(0);
    }
    b
}

/// A size-prefixed EventPacket flatbuffer ("EVTS") of `(t µs, x, y, on)` events.
pub(crate) fn event_packet(events: &[(i64, i16, i16, bool)]) -> Vec<u8> {
    let mut b = vec![0; 4]; // size prefix, set last
    b.extend_from_slice(&16u32.to_le_bytes()); // root: the table at 4 + 16
    b.extend_from_slice(b"EVTS");
    for v in [6u16, 8, 4] {
        b.extend_from_slice(&v.to_le_bytes()); // vtable at 12
    }
    b.extend_from_slice(&[0; 2]);
    b.extend_from_slice(&8i32.to_le_bytes()); // table at 20: vtable at 20 − 8
    b.extend_from_slice(&4u32.to_le_bytes()); // elements at 24 + 4
    b.extend_from_slice(&(events.len() as u32).to_le_bytes());
    for &(t, x, y, on) in events {
        b.extend_from_slice(&t.to_le_bytes());
        b.extend_from_slice(&x.to_le_bytes());
        b.extend_from_slice(&y.to_le_bytes());
        b.extend_from_slice(&[u8::from(on), 0, 0, 0]);
    }
    let size = (b.len() - 4) as u32;
    b[..4].copy_from_slice(&size.to_le_bytes());
    b
}

/// A size-prefixed buffer with the frame identifier ("FRME") and nothing the reader looks at.
pub(crate) fn frame_packet() -> Vec<u8> {
    let mut b = 12u32.to_le_bytes().to_vec();
    b.extend_from_slice(&[0; 4]);
    b.extend_from_slice(b"FRME");
    b.extend_from_slice(&[0; 8]);
    b
}

/// An LZ4 frame holding `data` as one stored (uncompressed) block: magic, FLG (version 1,
/// independent blocks, no checksums), BD (64 kB blocks), header checksum, block, end mark.
pub(crate) fn lz4_stored(data: &[u8]) -> Vec<u8> {
    let mut b = vec![0x04, 0x22, 0x4D, 0x18, 0x60, 0x40, 0x82];
    if !data.is_empty() {
        b.extend_from_slice(&(data.len() as u32 | 0x8000_0000).to_le_bytes());
        b.extend_from_slice(data);
    }
    b.extend_from_slice(&0u32.to_le_bytes());
    b
}
