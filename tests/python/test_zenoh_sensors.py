"""The real `neuronav-sim` publishes event batches, depth images, ground truth and health over
Zenoh; the Python eclipse-zenoh client subscribes and decodes every message with struct and
numpy from the layout documented in the protocol crate (`protocol/src/events.rs`,
`depth.rs`, `monitor.rs`), without any Rust.

Every wait has a timeout; the simulator is stopped at teardown by the conftest fixture.
"""

from __future__ import annotations

import json
import socket
import struct
import time

import numpy as np
import pytest
import zenoh

VEHICLE = "py-zenoh"
EVENT_HEADER = "<4sHHHHIQII"  # magic, version, header_len, width, height, count, t_start_us, span_us, seq
DEPTH_HEADER = "<4sHHHHIQ4f3d4d"  # magic, version, header_len, width, height, seq, t_us, fx fy cx cy, pos, q
EVENT_DTYPE = np.dtype([("x", "<u2"), ("y", "<u2"), ("tp", "<u4")])

SCENARIO = """
name = "py-zenoh-sensors"
seed = 11
[physics]
dt_s = 0.001
[[gates]]
depth_m = 4.0
speed_m_s = 2.0
half_range_m = 1.0
center_height_m = 1.0
[room]
[sensors.depth]
rate_hz = 30.0
"""


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def decode_events(buf: bytes):
    magic, version, header_len, width, height, count, t_start_us, span_us, seq = struct.unpack_from(EVENT_HEADER, buf)
    assert (magic, version, header_len) == (b"NVEV", 1, 32)
    assert len(buf) == header_len + 8 * count
    rec = np.frombuffer(buf, dtype=EVENT_DTYPE, count=count, offset=header_len)
    t_off = rec["tp"] & 0x7FFFFFFF
    on = (rec["tp"] >> 31).astype(bool)
    assert np.all(rec["x"] < width) and np.all(rec["y"] < height)
    assert np.all(np.diff(t_off.astype(np.int64)) >= 0) and np.all(t_off <= span_us)
    return dict(width=width, height=height, seq=seq, t_start_us=t_start_us, span_us=span_us), rec, t_off, on


def decode_depth(buf: bytes):
    f = struct.unpack_from(DEPTH_HEADER, buf)
    magic, version, header_len, width, height, seq, t_us = f[:7]
    fx, fy, cx, cy = f[7:11]
    q = np.array(f[14:18])
    assert (magic, version, header_len) == (b"NVDP", 1, 96)
    assert len(buf) == 96 + 2 * width * height
    assert fx > 0 and fy > 0 and abs(np.linalg.norm(q) - 1.0) < 1e-6
    depth_mm = np.frombuffer(buf, dtype="<u2", count=width * height, offset=96).reshape(height, width)
    return dict(width=width, height=height, seq=seq, t_us=t_us, fx=fx), depth_mm


@pytest.mark.timeout(120)
def test_events_depth_truth_and_health_decode_in_python(sim_factory, tmp_path):
    port = free_tcp_port()
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(SCENARIO)
    extra = f"""
[zenoh]
vehicle_id = "{VEHICLE}"
listen = ["tcp/127.0.0.1:{port}"]
multicast_scouting = false
health_period_s = 0.5
"""
    sim = sim_factory(extra=extra, scenario=scenario)

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{port}"]')
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(f"neuronav/{VEHICLE}/**")
        batches, depth, truths, health = [], [], [], []
        events_total = 0
        deadline = time.monotonic() + 60.0
        while not (sum(1 for b in batches if b[1] > 0) >= 20 and len(depth) >= 3 and len(truths) >= 20 and len(health) >= 2):
            assert time.monotonic() < deadline, (
                f"timed out: {len(batches)} batches, {len(depth)} depth, {len(truths)} truth, "
                f"{len(health)} health\n{sim.log_text()}"
            )
            assert sim.alive(), sim.log_text()
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.002)
                continue
            key = str(sample.key_expr)
            buf = sample.payload.to_bytes()
            if key.endswith("/sensors/dvs"):
                h, rec, t_off, on = decode_events(buf)
                assert (h["width"], h["height"], h["span_us"]) == (346, 260, 1000)
                batches.append((h, len(rec), int(on.sum())))
                events_total += len(rec)
            elif key.endswith("/sensors/depth"):
                h, d = decode_depth(buf)
                assert np.count_nonzero(d) > d.size // 4, "most of the room should be in range"
                depth.append(h)
            elif key.endswith("/sim/truth"):
                truths.append(json.loads(buf))
            elif key.endswith("/health"):
                health.append(json.loads(buf))
            else:
                pytest.fail(f"unexpected key {key}")

        # Timestamps and sequence numbers increase on every stream.
        seqs = [h["seq"] for h, _, _ in batches]
        starts = [h["t_start_us"] for h, _, _ in batches]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        assert all(b - a >= 1000 for a, b in zip(starts, starts[1:]))
        assert all(b["t_us"] - a["t_us"] >= 33_000 for a, b in zip(depth, depth[1:]))
        t_truth = [t["t_us"] for t in truths]
        assert all(b > a for a, b in zip(t_truth, t_truth[1:]))

        # Both polarities appear once the gate moves.
        ons = sum(n_on for _, _, n_on in batches)
        assert events_total > 0 and 0 < ons < events_total

        # Ground truth: the gate's box lies inside the DVS image.
        boxes = [t["gates"][0]["bbox_px"] for t in truths if t["gates"][0].get("bbox_px")]
        assert boxes, "the gate is in view, its box must be reported"
        for b in boxes:
            assert 0 <= b["x_min"] < b["x_max"] <= 346 and 0 <= b["y_min"] < b["y_max"] <= 260
        assert abs(abs(truths[-1]["gates"][0]["vel_ned_m_s"][1]) - 2.0) < 1e-9

        # Health carries the per-stream drop counters.
        c = health[-1]["counters"]
        assert health[-1]["node"] == "sim"
        for name in ("dvs_queue_full", "depth_queue_full", "truth_queue_full", "health_queue_full"):
            assert name in c
        assert c["dvs_sent"] > 0 and c["dvs_encode_errors"] == 0

        # The status queryable answers with JSON.
        replies = list(session.get(f"neuronav/{VEHICLE}/status", timeout=5.0))
        assert replies, "no status reply"
        status = json.loads(replies[0].ok.payload.to_bytes())
        assert status["node"] == "sim" and status["vehicle"] == VEHICLE
        assert status["info"]["scenario"] == "py-zenoh-sensors"
        sub.undeclare()
    assert sim.stop() == 0
