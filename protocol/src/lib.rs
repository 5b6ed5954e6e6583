//! # neuronav-protocol
//!
//! The wire contract shared by the neuronav companion and whatever feeds it: the bundled
//! simulator or a real drone's PX4 and camera drivers. Everything two neuronav processes
//! exchange is defined here and nowhere else. It does no I/O: no sockets, no Zenoh session,
//! no MAVLink crate; it turns values into bytes and back, and checks them.
//!
//! | module | what |
//! |---|---|
//! | [`keys`] | Zenoh key expressions `neuronav/<vehicle>/...`, validated vehicle ids |
//! | [`events`] | event batch v1 (`NVEV`): DVS events, binary, zero-copy decoding |
//! | [`depth`] | depth image v1 (`NVDP`): depth frame with intrinsics and pose, binary |
//! | [`monitor`] | JSON monitoring messages: truth, gate estimate, plan, setpoint, health, status |
//! | [`px4`] | PX4 `custom_mode` encoding, setpoint `type_mask`s, default ports and ids |
//!
//! Every rejection is a [`ProtocolError`] that names the field, the value found and the
//! limit it broke. Decoders never panic on any input (property-tested with arbitrary and
//! corrupted bytes and with valid header prefixes carrying arbitrary sizes, fields and
//! bodies, and fuzzed: `protocol/fuzz/`), and the accessors of a message they accept agree
//! with its header.
//!
//! # Binary formats at a glance
//!
//! Both formats are little-endian, start with a 4-byte magic, a `u16` version (1) and a
//! `u16` header length, and have a fixed-size header followed by fixed-size values; a
//! message is exactly as long as its header says, with no padding and no trailer. The full
//! byte tables, meanings and constraints are in the [`events`] and [`depth`] module docs;
//! the golden files `protocol/tests/golden/*.bin` are examples of each.
//!
//! **Event batch v1** (topic `sensors/dvs`): 32-byte header
//! `struct.unpack_from("<4sHHHHIQII", buf, 0)` = `magic b"NVEV", version 1, header_len 32,
//! width, height, count, t_start_us, span_us, seq`, then `count` records of 8 bytes,
//! numpy dtype
//!
//! ```text
//! np.dtype([("x", "<u2"), ("y", "<u2"), ("tp", "<u4")])      # itemsize 8, at offset 32
//! polarity = tp >> 31 (1 = ON); t_offset_us = tp & 0x7FFFFFFF; t_us = t_start_us + t_offset_us
//! ```
//!
//! Valid when `len == 32 + 8 * count`, `width, height >= 1`, `span_us <= 2^31 - 1`,
//! `t_start_us + span_us < 2^64`, and for every record `x < width`, `y < height`,
//! `t_offset_us <= span_us`, offsets non-decreasing.
//!
//! **Depth image v1** (topic `sensors/depth`): 96-byte header
//! `struct.unpack_from("<4sHHHHIQ4f3d4d", buf, 0)` = `magic b"NVDP", version 1,
//! header_len 96, width, height, seq, t_us, fx, fy, cx, cy, pos_ned_m[3],
//! q_cam_to_ned_wxyz[4]`, then `width * height` `<u2` depth values, row-major, millimetres
//! along the optical axis, 0 = invalid:
//! `np.frombuffer(buf, "<u2", width * height, 96).reshape(height, width)`.
//!
//! Valid when `len == 96 + 2 * width * height`, `width, height >= 1`, `fx, fy` finite and
//! `> 0`, `cx, cy` and the pose finite, quaternion norm within `1e-6` of 1.
//!
//! A complete Python reader for an event batch, from this page alone:
//!
//! ```python
//! import struct, numpy as np
//! magic, ver, hlen, w, h, n, t0, span, seq = struct.unpack_from("<4sHHHHIQII", buf, 0)
//! assert magic == b"NVEV" and ver == 1 and hlen == 32 and len(buf) == 32 + 8 * n
//! rec = np.frombuffer(buf, np.dtype([("x", "<u2"), ("y", "<u2"), ("tp", "<u4")]), n, 32)
//! t_us = t0 + (rec["tp"] & 0x7FFFFFFF).astype(np.uint64)
//! on = (rec["tp"] >> 31).astype(bool)
//! ```
//!
//! # Performance
//!
//! Decoding is one validating pass over the record bytes followed by reads in place: no
//! copy, no allocation. Encoding writes into the caller's buffer and reuses its capacity.
//! Measured with `cargo bench -p neuronav-protocol --bench events` (criterion; decode =
//! `EventBatchView::parse` plus one pass summing every event's fields; records of a
//! 346x260 sensor) on a 2-core AMD EPYC virtual machine, x86-64 baseline target (SSE2 only),
//! while other builds ran beside it (load average 1.2–1.8):
//!
//! | batch | encode | decode (parse + iterate) | parse only |
//! |---:|---:|---:|---:|
//! | 1 000 | 577 | 704 | 1 472 |
//! | 10 000 | 838 | 846 | 1 464 |
//! | 100 000 | 715 | 772 | 1 318 |
//!
//! (million events per second, criterion's median estimate.) With both cores busy with
//! other compilations (load average 4) the same benchmark gave 420–730 M events/s for
//! decode: rerun it on a quiet machine for clean numbers.

pub mod depth;
mod error;
pub mod events;
pub mod keys;
pub mod monitor;
pub mod px4;

pub use error::{ProtocolError, WireFormat};
