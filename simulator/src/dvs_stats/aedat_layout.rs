//! Checks the layout of an AEDAT4 file before the `aedat` decoder reads it, since that decoder
//! trusts the file: it reads the header with flatbuffers' unchecked root (garbage panics) and
//! allocates whatever length a header or packet announces (a huge one aborts).
//!
//! An AEDAT4 file is the signature `#!AER-DAT4.0\r\n`, a `u32` little-endian header length,
//! the header (a flatbuffer `IOHeader`: compression, data-table position, the XML stream
//! description), then packets of `u32` stream id, `u32` length and that many bytes, up to the
//! data table at the header's `file_data_position` (−1 when the recorder never wrote one).
//!
//! Here the header length is bounded and the header verified with the checked
//! `size_prefixed_root_as_ioheader` (the length is the flatbuffer's size prefix); then the
//! packet framing is walked (lengths only, nothing decoded) to find where the complete
//! packets end. A file that ends before the data table, or in the
//! middle of a packet, is *truncated*: the complete packets are still read and the truncation
//! is reported. A packet that runs into the data table is corruption and an error.

use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;

use aedat::base::ioheader_generated::{Compression, size_prefixed_root_as_ioheader};
use serde::Serialize;

/// The first bytes of every AEDAT4 file.
pub const SIGNATURE: &[u8; 14] = b"#!AER-DAT4.0\r\n";
/// Largest header accepted, bytes. DV writes a few kB (mostly the stream description).
pub const MAX_HEADER_BYTES: u32 = 4 << 20;
/// Smallest packet payload the decoder can inspect: a size prefix, a root offset and a file
/// identifier (4 bytes each). Shorter uncompressed payloads would panic it.
const MIN_PAYLOAD_BYTES: u32 = 12;

/// Why the file's layout is unusable.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    #[error("{stage}: {kind:?}: {error}")]
    Io { stage: &'static str, kind: io::ErrorKind, error: io::Error },
    #[error("not an AEDAT4 file: it starts with {found:?}, not \"#!AER-DAT4.0\\r\\n\"")]
    Signature { found: String },
    #[error("header: {0}")]
    Header(String),
    #[error("packet {index} at byte {offset}: {detail}")]
    Framing { index: u64, offset: u64, detail: String },
}

fn io_error(stage: &'static str) -> impl FnOnce(io::Error) -> LayoutError {
    move |error| LayoutError::Io { stage, kind: error.kind(), error }
}

/// Where a truncated file stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Truncation {
    /// Size of the file, bytes.
    pub file_bytes: u64,
    /// Where the packet data should end: the header's data-table position, or the end of
    /// the packet that the file cuts off.
    pub expected_end_byte: u64,
    /// Where the last complete packet ends; everything before is read.
    pub complete_end_byte: u64,
}

/// What the layout check found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    pub file_bytes: u64,
    /// Compression of the packets, as the header names it (`LZ4`, `ZSTD`, `NONE`, …).
    pub compression: &'static str,
    /// The header's data-table position, if it has one.
    pub data_table_byte: Option<u64>,
    /// Byte offset of every complete packet, in file order.
    pub packet_offsets: Vec<u64>,
    /// Set when the file ends early.
    pub truncation: Option<Truncation>,
}

/// Checks `path`'s signature, header and packet framing.
pub fn check(path: &Path) -> Result<Layout, LayoutError> {
    let mut file = File::open(path).map_err(io_error("opening the file"))?;
    let file_bytes = file.metadata().map_err(io_error("reading the file's size"))?.len();
    let mut head = Vec::with_capacity(SIGNATURE.len());
    (&mut file)
        .take(SIGNATURE.len() as u64)
        .read_to_end(&mut head)
        .map_err(io_error("reading the signature"))?;
    if head != SIGNATURE {
        return Err(LayoutError::Signature { found: String::from_utf8_lossy(&head).into_owned() });
    }
    let mut word = [0u8; 4];
    file.read_exact(&mut word).map_err(io_error("reading the header length"))?;
    let header_bytes = u32::from_le_bytes(word);
    let header_start = SIGNATURE.len() as u64 + 4;
    if header_bytes > MAX_HEADER_BYTES {
        return Err(LayoutError::Header(format!(
            "announces {header_bytes} bytes, more than the {MAX_HEADER_BYTES} accepted"
        )));
    }
    if header_start + u64::from(header_bytes) > file_bytes {
        return Err(LayoutError::Header(format!(
            "announces {header_bytes} bytes, but the file has only {} after the header length",
            file_bytes - header_start
        )));
    }
    // The length is the flatbuffer's size prefix: DV aligns the header's fields from it, so
    // the header is verified with it in front.
    let mut header = vec![0u8; 4 + header_bytes as usize];
    header[..4].copy_from_slice(&word);
    file.read_exact(&mut header[4..]).map_err(io_error("reading the header"))?;
    let io_header = size_prefixed_root_as_ioheader(&header)
        .map_err(|e| LayoutError::Header(format!("not a valid IOHeader flatbuffer: {e}")))?;
    let compression = compression_name(io_header.compression())
        .ok_or_else(|| LayoutError::Header(format!("unknown compression {}", io_header.compression().0)))?;
    if io_header.description().is_none() {
        return Err(LayoutError::Header("no stream description".into()));
    }
    let data_start = header_start + u64::from(header_bytes);
    let data_table_byte = match io_header.file_data_position() {
        -1 => None,
        p if p >= 0 && p as u64 >= data_start => Some(p as u64),
        p => {
            return Err(LayoutError::Header(format!(
                "data-table position {p} is before the first packet at byte {data_start}"
            )));
        }
    };
    let uncompressed = compression == "NONE";
    let (packet_offsets, truncation) =
        walk_packets(&mut file, file_bytes, data_start, data_table_byte, uncompressed)?;
    Ok(Layout { file_bytes, compression, data_table_byte, packet_offsets, truncation })
}

fn compression_name(c: Compression) -> Option<&'static str> {
    [
        (Compression::None, "NONE"),
        (Compression::Lz4, "LZ4"),
        (Compression::Lz4High, "LZ4_HIGH"),
        (Compression::Zstd, "ZSTD"),
        (Compression::ZstdHigh, "ZSTD_HIGH"),
    ]
    .into_iter()
    .find(|(k, _)| *k == c)
    .map(|(_, name)| name)
}

/// Follows the packet lengths from `data_start` to the data table (or the end of the file).
fn walk_packets(
    file: &mut File,
    file_bytes: u64,
    data_start: u64,
    data_table_byte: Option<u64>,
    uncompressed: bool,
) -> Result<(Vec<u64>, Option<Truncation>), LayoutError> {
    let end = data_table_byte.unwrap_or(file_bytes);
    let mut offsets = Vec::new();
    let mut pos = data_start;
    let truncated = |expected_end_byte, complete_end_byte| {
        Some(Truncation { file_bytes, expected_end_byte, complete_end_byte })
    };
    file.seek(SeekFrom::Start(pos)).map_err(io_error("seeking to the first packet"))?;
    while pos < end {
        let index = offsets.len() as u64;
        if file_bytes - pos < 8 {
            return Ok((offsets, truncated(end.max(pos + 8), pos)));
        }
        let mut head = [0u8; 8];
        file.read_exact(&mut head).map_err(io_error("reading a packet header"))?;
        let length = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        let next = pos + 8 + u64::from(length);
        if let Some(table) = data_table_byte.filter(|&t| t <= file_bytes && next > t) {
            return Err(LayoutError::Framing {
                index,
                offset: pos,
                detail: format!("its {length} bytes run past the data table at byte {table}"),
            });
        }
        if next > file_bytes {
            return Ok((offsets, truncated(end.max(next), pos)));
        }
        if uncompressed && length < MIN_PAYLOAD_BYTES {
            return Err(LayoutError::Framing {
                index,
                offset: pos,
                detail: format!("{length} bytes is too short for a packet"),
            });
        }
        offsets.push(pos);
        pos = next;
        file.seek(SeekFrom::Start(pos)).map_err(io_error("seeking to the next packet"))?;
    }
    Ok((offsets, None))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dvs_stats::aedat_testfiles::{NONE, TestFile, event_packet, write};

    fn checked(bytes: &[u8]) -> Result<Layout, LayoutError> {
        let dir = tempfile::tempdir().unwrap();
        check(&write(dir.path(), bytes))
    }

    #[test]
    fn a_garbage_header_is_an_error_not_a_panic() {
        let mut bytes = SIGNATURE.to_vec();
        bytes.extend_from_slice(&64u32.to_le_bytes());
        bytes.extend_from_slice(&[0xff; 64]);
        let e = checked(&bytes).unwrap_err();
        assert!(matches!(e, LayoutError::Header(_)), "{e}");
        assert!(e.to_string().contains("not a valid IOHeader"), "{e}");
        // The same with the length prefix itself garbage.
        let mut bytes = SIGNATURE.to_vec();
        bytes.extend_from_slice(&[0xff; 64]);
        assert!(checked(&bytes).unwrap_err().to_string().contains("more than the"));
    }

    #[test]
    fn a_huge_or_overlong_header_length_is_refused_before_reading() {
        let mut bytes = SIGNATURE.to_vec();
        bytes.extend_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
        bytes.extend_from_slice(&[0; 16]);
        let e = checked(&bytes).unwrap_err();
        assert!(e.to_string().contains("4294967280 bytes, more than the"), "{e}");
        let mut bytes = SIGNATURE.to_vec();
        bytes.extend_from_slice(&1000u32.to_le_bytes());
        bytes.extend_from_slice(&[0; 16]);
        let e = checked(&bytes).unwrap_err();
        assert!(e.to_string().contains("only 16 after the header length"), "{e}");
    }

    #[test]
    fn short_files_name_the_stage_and_the_io_error() {
        let e = checked(&SIGNATURE[..5]).unwrap_err();
        assert!(matches!(e, LayoutError::Signature { .. }), "{e}");
        let e = checked(&SIGNATURE[..]).unwrap_err();
        assert!(e.to_string().starts_with("reading the header length: UnexpectedEof"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = check(&dir.path().join("absent.aedat4")).unwrap_err();
        assert!(e.to_string().starts_with("opening the file: NotFound"), "{e}");
    }

    #[test]
    fn a_complete_file_has_every_packet_and_no_truncation() {
        let f = TestFile::events(NONE, 3);
        let layout = checked(&f.bytes()).unwrap();
        assert_eq!(layout.packet_offsets, f.packet_offsets());
        assert_eq!((layout.truncation, layout.compression), (None, "NONE"));
        assert_eq!(layout.data_table_byte, Some(f.data_table_byte()));
    }

    #[test]
    fn a_file_cut_short_reports_where_its_complete_packets_end() {
        let f = TestFile::events(NONE, 3);
        let bytes = f.bytes();
        let offsets = f.packet_offsets();
        // Cut in the middle of the third packet, then exactly after the second one.
        for cut in [offsets[2] as usize + 11, offsets[2] as usize] {
            let layout = checked(&bytes[..cut]).unwrap();
            assert_eq!(layout.packet_offsets, offsets[..2]);
            let t = layout.truncation.expect("truncated");
            assert_eq!(
                t,
                Truncation {
                    file_bytes: cut as u64,
                    expected_end_byte: f.data_table_byte(),
                    complete_end_byte: offsets[2],
                }
            );
        }
        // Without a data table, a partial last packet is the truncation.
        let f = TestFile { data_table: false, ..TestFile::events(NONE, 3) };
        let cut = f.packet_offsets()[2] as usize + 11;
        let t = checked(&f.bytes()[..cut]).unwrap().truncation.expect("truncated");
        assert_eq!(t.expected_end_byte, f.packet_offsets()[2] + 8 + f.packets[2].1.len() as u64);
        assert!(checked(&f.bytes()).unwrap().truncation.is_none());
    }

    #[test]
    fn a_packet_running_into_the_data_table_or_too_short_is_an_error() {
        let f = TestFile::events(NONE, 2);
        let mut bytes = f.bytes();
        let at = f.packet_offsets()[1] as usize + 4;
        let grown = f.packets[1].1.len() as u32 + 64;
        bytes[at..at + 4].copy_from_slice(&grown.to_le_bytes());
        let e = checked(&bytes).unwrap_err();
        assert!(e.to_string().contains("packet 1 at byte"), "{e}");
        assert!(e.to_string().contains("run past the data table"), "{e}");
        let f = TestFile { packets: vec![(0, event_packet(&[(1, 0, 0, true)])), (0, vec![0; 5])], ..f };
        assert!(checked(&f.bytes()).unwrap_err().to_string().contains("too short"));
    }
}
