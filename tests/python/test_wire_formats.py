"""Decode the golden wire-format vectors with Python alone, following the layout documented
in the protocol crate (`protocol/src/lib.rs`, `events.rs`, `depth.rs`).

The point: a Python user can read neuronav's binary sensor messages from the docs without
any Rust. The golden files are written by `protocol/tests/golden.rs`; the expected values
below are the ones that generator uses. The `struct` tests need nothing but the standard
library; the numpy tests are skipped when numpy is missing.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parents[2] / "protocol" / "tests" / "golden"

EVENT_HEADER = "<4sHHHHIQII"  # magic, version, header_len, width, height, count, t_start_us, span_us, seq
EVENT_RECORD = "<HHI"  # x, y, tp (bit 31 polarity, bits 0..30 t_offset_us)
DEPTH_HEADER = "<4sHHHHIQ4f3d4d"  # magic, version, header_len, width, height, seq, t_us, fx fy cx cy, pos_ned_m, q wxyz

# (x, y, t_offset_us, on) as written by golden_event_batch() in protocol/tests/golden.rs.
EXPECTED_EVENTS = [
    (0, 0, 0, False),
    (7, 5, 0, True),
    (3, 2, 250, True),
    (3, 2, 250, False),
    (6, 1, 999, False),
    (1, 4, 1000, True),
]
EXPECTED_DEPTH_MM = [0, 1000, 1500, 2000, 2500, 65535, 0, 1234, 4321, 500, 750, 9999]


def read(name: str) -> bytes:
    return (GOLDEN / name).read_bytes()


def decode_event_batch(buf: bytes):
    """A complete, validating event-batch v1 decoder written from the crate docs."""
    magic, version, header_len, width, height, count, t_start_us, span_us, seq = struct.unpack_from(
        EVENT_HEADER, buf, 0
    )
    assert struct.calcsize(EVENT_HEADER) == 32
    assert magic == b"NVEV" and version == 1 and header_len == 32
    assert width >= 1 and height >= 1 and span_us <= 2**31 - 1
    assert len(buf) == header_len + 8 * count
    events = []
    prev = 0
    for i in range(count):
        x, y, tp = struct.unpack_from(EVENT_RECORD, buf, header_len + 8 * i)
        t_offset_us, on = tp & 0x7FFFFFFF, bool(tp >> 31)
        assert x < width and y < height and prev <= t_offset_us <= span_us
        prev = t_offset_us
        events.append((x, y, t_offset_us, on))
    header = dict(width=width, height=height, seq=seq, t_start_us=t_start_us, span_us=span_us)
    return header, events


def decode_depth_image(buf: bytes):
    """A complete, validating depth-image v1 decoder written from the crate docs."""
    assert struct.calcsize(DEPTH_HEADER) == 96
    fields = struct.unpack_from(DEPTH_HEADER, buf, 0)
    magic, version, header_len, width, height, seq, t_us = fields[:7]
    fx, fy, cx, cy = fields[7:11]
    pos_ned_m, q_wxyz = fields[11:14], fields[14:18]
    assert magic == b"NVDP" and version == 1 and header_len == 96
    assert width >= 1 and height >= 1
    assert len(buf) == header_len + 2 * width * height
    assert all(math.isfinite(v) for v in fields[7:]) and fx > 0 and fy > 0
    assert abs(math.sqrt(sum(c * c for c in q_wxyz)) - 1.0) <= 1e-6
    values = list(struct.unpack_from(f"<{width * height}H", buf, header_len))
    header = dict(
        width=width, height=height, seq=seq, t_us=t_us, fx=fx, fy=fy, cx=cx, cy=cy, pos_ned_m=pos_ned_m, q_wxyz=q_wxyz
    )
    return header, values


def test_event_batch_with_struct():
    header, events = decode_event_batch(read("event_batch_v1.bin"))
    assert header == dict(width=8, height=6, seq=42, t_start_us=1_700_000_000_123_456, span_us=1000)
    assert events == EXPECTED_EVENTS
    # Absolute time of the last event.
    assert header["t_start_us"] + events[-1][2] == 1_700_000_000_124_456


def test_depth_image_with_struct():
    header, values = decode_depth_image(read("depth_image_v1.bin"))
    assert (header["width"], header["height"], header["seq"], header["t_us"]) == (4, 3, 7, 1_700_000_000_200_000)
    assert (header["fx"], header["fy"], header["cx"], header["cy"]) == (3.5, 3.25, 1.5, 1.0)
    assert header["pos_ned_m"] == (1.25, -2.5, -1.5)
    assert header["q_wxyz"] == (0.5, 0.5, 0.5, 0.5)
    assert values == EXPECTED_DEPTH_MM
    # Row-major, row 0 on top: pixel (col 1, row 1) is index 1 * width + 1.
    assert values[1 * header["width"] + 1] == 65535
    depth_m = [None if v == 0 else v / 1000.0 for v in values]
    assert depth_m[0] is None and depth_m[-1] == 9.999


def test_a_corrupted_batch_is_caught_by_the_documented_rules():
    buf = bytearray(read("event_batch_v1.bin"))
    struct.pack_into("<H", buf, 32 + 8 * 2, 8)  # x = width: outside the sensor
    with pytest.raises(AssertionError):
        decode_event_batch(bytes(buf))


def test_event_batch_with_numpy():
    np = pytest.importorskip("numpy")
    buf = read("event_batch_v1.bin")
    _, _, _, width, height, count, t_start_us, span_us, _ = struct.unpack_from(EVENT_HEADER, buf, 0)
    dtype = np.dtype([("x", "<u2"), ("y", "<u2"), ("tp", "<u4")])
    assert dtype.itemsize == 8
    rec = np.frombuffer(buf, dtype=dtype, count=count, offset=32)
    t_offset_us = rec["tp"] & 0x7FFFFFFF
    on = (rec["tp"] >> 31).astype(bool)
    t_us = np.uint64(t_start_us) + t_offset_us.astype(np.uint64)
    assert rec["x"].tolist() == [e[0] for e in EXPECTED_EVENTS]
    assert rec["y"].tolist() == [e[1] for e in EXPECTED_EVENTS]
    assert t_offset_us.tolist() == [e[2] for e in EXPECTED_EVENTS]
    assert on.tolist() == [e[3] for e in EXPECTED_EVENTS]
    assert int(t_us[-1]) == 1_700_000_000_124_456
    assert (rec["x"] < width).all() and (rec["y"] < height).all()
    assert (np.diff(t_offset_us.astype(np.int64)) >= 0).all() and (t_offset_us <= span_us).all()


def test_depth_image_with_numpy():
    np = pytest.importorskip("numpy")
    buf = read("depth_image_v1.bin")
    header = struct.unpack_from(DEPTH_HEADER, buf, 0)
    width, height = header[3], header[4]
    img = np.frombuffer(buf, dtype="<u2", count=width * height, offset=96).reshape(height, width)
    assert img.shape == (3, 4)
    assert img.ravel().tolist() == EXPECTED_DEPTH_MM
    assert img[1, 1] == 65535  # row 1, column 1
    depth_m = np.where(img == 0, np.nan, img / 1000.0)
    assert np.isnan(depth_m[0, 0]) and depth_m[2, 3] == pytest.approx(9.999)
