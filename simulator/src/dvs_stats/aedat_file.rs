//! Reads the events of an AEDAT4 recording (iniVation DV format) with the `aedat` crate:
//! LZ4/ZSTD-compressed flatbuffer packets of `{t µs, x, y, on}`. Only the event stream is
//! read; frames, IMU samples and triggers are counted and skipped.

use std::path::{Path, PathBuf};

use aedat::base::{Decoder, StreamContent};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum AedatError {
    #[error("{path}: {detail}")]
    Open { path: PathBuf, detail: String },
    #[error("{path}: no event stream in the file's description")]
    NoEventStream { path: PathBuf },
    #[error("{path}: packet {packet}: {detail}")]
    Packet { path: PathBuf, packet: u64, detail: String },
}

/// What was in the file besides the events handed to the callback.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AedatSummary {
    pub width: u16,
    pub height: u16,
    pub event_packets: u64,
    /// Frame, IMU and trigger packets, and packets of other event streams.
    pub other_packets: u64,
    /// Event packets whose flatbuffer failed verification (skipped).
    pub bad_packets: u64,
    pub events: u64,
}

/// An open AEDAT4 file.
pub struct AedatEvents {
    path: PathBuf,
    decoder: Decoder,
    stream_id: u32,
    width: u16,
    height: u16,
}

impl std::fmt::Debug for AedatEvents {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AedatEvents")
            .field("path", &self.path)
            .field("stream_id", &self.stream_id)
            .field("width", &self.width)
            .field("height", &self.height)
            .finish()
    }
}

impl AedatEvents {
    /// Opens `path` and finds its (first) event stream.
    pub fn open(path: &Path) -> Result<Self, AedatError> {
        let decoder = Decoder::new_from_file(path)
            .map_err(|e| AedatError::Open { path: path.to_owned(), detail: e.to_string() })?;
        let (stream_id, width, height) = decoder
            .id_to_stream
            .iter()
            .filter(|(_, s)| matches!(s.content, StreamContent::Events))
            .map(|(&id, s)| (id, s.width, s.height))
            .min_by_key(|&(id, ..)| id)
            .ok_or_else(|| AedatError::NoEventStream { path: path.to_owned() })?;
        Ok(Self { path: path.to_owned(), decoder, stream_id, width, height })
    }

    /// Sensor size of the event stream (width, height).
    pub fn resolution(&self) -> (u16, u16) {
        (self.width, self.height)
    }

    /// Calls `f(t_us, x, y, on)` for every event, in file order.
    pub fn for_each_event(self, mut f: impl FnMut(i64, i16, i16, bool)) -> Result<AedatSummary, AedatError> {
        let mut s = AedatSummary { width: self.width, height: self.height, ..AedatSummary::default() };
        for (n, packet) in self.decoder.enumerate() {
            let packet = packet.map_err(|e| AedatError::Packet {
                path: self.path.clone(),
                packet: n as u64,
                detail: e.to_string(),
            })?;
            if packet.stream_id != self.stream_id {
                s.other_packets += 1;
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
                Err(e) => {
                    s.bad_packets += 1;
                    tracing::warn!(packet = n, error = %e, "skipping an event packet that fails verification");
                }
            }
        }
        Ok(s)
    }
}

/// Where `cargo` unpacked the `aedat` crate, which ships the DAVIS346 recording
/// `test_data.aedat4`: asks `cargo metadata` (run from `workspace_dir`).
pub fn shipped_recording(workspace_dir: &Path) -> Result<PathBuf, String> {
    let out = std::process::Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
        .args(["metadata", "--format-version", "1", "--offline"])
        .current_dir(workspace_dir)
        .output()
        .map_err(|e| format!("running cargo metadata: {e}"))?;
    if !out.status.success() {
        return Err(format!("cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr).trim()));
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("cargo metadata output: {e}"))?;
    let manifest = meta["packages"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|p| p["name"] == "aedat")
        .and_then(|p| p["manifest_path"].as_str())
        .ok_or("the aedat package is not in cargo metadata (run cargo fetch)")?;
    let file = Path::new(manifest).with_file_name("test_data.aedat4");
    if file.is_file() { Ok(file) } else { Err(format!("{} does not exist", file.display())) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_or_foreign_file_is_a_clear_error() {
        let e = AedatEvents::open(Path::new("/nonexistent/x.aedat4")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/x.aedat4"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("not.aedat4");
        std::fs::write(&p, b"#!AER-DAT2.0\r\nnot an aedat4 file").unwrap();
        assert!(matches!(AedatEvents::open(&p), Err(AedatError::Open { .. })));
    }

    #[test]
    fn the_shipped_davis346_recording_decodes() {
        let ws = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let path = shipped_recording(ws).unwrap();
        let file = AedatEvents::open(&path).unwrap();
        assert_eq!(file.resolution(), (346, 260));
        let (mut last, mut out_of_range, mut on) = (i64::MIN, 0u64, 0u64);
        let mut backwards = 0u64;
        let s = file
            .for_each_event(|t, x, y, p| {
                backwards += u64::from(t < last);
                last = t;
                out_of_range += u64::from(!(0..346).contains(&x) || !(0..260).contains(&y));
                on += u64::from(p);
            })
            .unwrap();
        assert!(s.events > 50_000, "{s:?}");
        assert_eq!((s.bad_packets, out_of_range, backwards), (0, 0, 0), "{s:?}");
        assert!(on > 0 && on < s.events);
    }
}
