"""pymavlink 2.4.50 against the real neuronav-sim process, as a PX4 user would script it."""

from __future__ import annotations

import re
import struct
import time

import pytest
from pymavlink import mavutil

from mavhelp import (
    HOLD,
    LAND,
    OFFBOARD,
    SetpointStreamer,
    armed,
    command,
    connect,
    mavlink,
    wait_mode,
    wait_msg,
)

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


def read_param(m, name: str, timeout: float = 3.0):
    m.mav.param_request_read_send(1, 1, name.encode(), -1)
    return wait_msg(m, "PARAM_VALUE", lambda p: p.param_id == name, timeout=timeout)


def latest(m, mtype: str, timeout: float = 3.0):
    """The newest `mtype` message: drains what is queued, then waits for a fresh one."""
    while m.recv_match(blocking=False) is not None:
        pass
    return wait_msg(m, mtype, timeout=timeout)


def int_param(p) -> int:
    """PX4 sends INT32 parameters bytewise in the float field."""
    assert p.param_type == mavlink.MAV_PARAM_TYPE_INT32
    return struct.unpack("<i", struct.pack("<f", p.param_value))[0]


def test_heartbeat_identity_mode_and_health(sim):
    m = connect(sim.gcs_port)
    hb = wait_msg(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1)
    assert hb.get_srcComponent() == 1
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not armed(hb)
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    # pymavlink decodes PX4's packed custom_mode.
    assert mavutil.mode_string_v10(hb) == "LOITER"
    assert m.WIRE_PROTOCOL_VERSION == "2.0"
    st = wait_msg(m, "SYS_STATUS")
    prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    for bit in (1, 2, 4, 0x20, prearm):
        assert st.onboard_control_sensors_present & bit
        assert st.onboard_control_sensors_health & bit
    assert st.voltage_battery > 5000
    gps = wait_msg(m, "GPS_RAW_INT")
    assert gps.fix_type == 3
    home = wait_msg(m, "HOME_POSITION", timeout=5)
    glob = wait_msg(m, "GLOBAL_POSITION_INT")
    assert abs(glob.lat - home.latitude) < 100 and abs(glob.lon - home.longitude) < 100
    ext = wait_msg(m, "EXTENDED_SYS_STATE")
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_offboard_flight_failsafe_hold_and_land(sim):
    m = connect(sim.gcs_port)
    # Heartbeat at 10 Hz so the failsafe's mode switch is seen with 0.1 s resolution.
    assert command(m, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 100_000) == ACCEPTED
    takeoff_alt = read_param(m, "MIS_TAKEOFF_ALT").param_value
    loss_t = read_param(m, "COM_OF_LOSS_T").param_value
    assert loss_t == pytest.approx(1.0)

    assert command(m, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    wait_msg(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1 and armed(h), timeout=3)
    # pymavlink sends unused params as 0: param 7 = 0 AMSL means "use MIS_TAKEOFF_ALT".
    assert command(m, mavlink.MAV_CMD_NAV_TAKEOFF) == ACCEPTED
    pos = wait_msg(m, "LOCAL_POSITION_NED", lambda p: abs(-p.z - takeoff_alt) < 0.15, timeout=25)
    wait_mode(m, HOLD, timeout=10)
    wait_msg(m, "EXTENDED_SYS_STATE", lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR, timeout=5)
    x0, z0 = pos.x, pos.z

    # PX4 refuses OFFBOARD before setpoints have been streaming; stream 1.5 s first.
    streamer = SetpointStreamer(m)
    streamer.vel = (1.0, 0.0, 0.0)
    streamer.run_for(m, 1.5)
    m.set_mode("OFFBOARD")
    ack = wait_msg(m, "COMMAND_ACK", lambda a: a.command == mavlink.MAV_CMD_DO_SET_MODE, pump=streamer.pump)
    assert ack.result == ACCEPTED
    wait_mode(m, OFFBOARD, timeout=2, pump=streamer.pump)

    samples = []
    streamer.run_for(m, 4.0, on_msg=lambda msg: msg.get_type() == "LOCAL_POSITION_NED" and samples.append(msg))
    assert len(samples) > 60, "LOCAL_POSITION_NED should stream at about 30 Hz"
    last = samples[-1]
    assert last.x - x0 > 2.5, f"moved {last.x - x0:.2f} m north in 4 s at 1 m/s"
    assert last.vx == pytest.approx(1.0, abs=0.15)
    assert abs(last.y) < 0.3 and abs(last.vy) < 0.15
    assert last.z == pytest.approx(z0, abs=0.3), "altitude held while flying north"

    # Stop streaming: after COM_OF_LOSS_T the autopilot leaves OFFBOARD for Hold.
    t_stop = time.monotonic()
    z_at_loss = last.z
    hb = wait_mode(m, HOLD, timeout=3)
    delay = time.monotonic() - t_stop
    assert 0.7 < delay < loss_t + 0.6, f"failsafe after {delay:.2f} s"
    assert armed(hb)
    # Hold keeps the altitude and brakes to a stop.
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        p = wait_msg(m, "LOCAL_POSITION_NED")
        assert p.z == pytest.approx(z_at_loss, abs=0.35)
    assert abs(p.vx) < 0.25 and abs(p.vy) < 0.25

    assert command(m, mavlink.MAV_CMD_NAV_LAND) == ACCEPTED
    wait_mode(m, LAND, timeout=3)
    wait_msg(m, "EXTENDED_SYS_STATE", lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND, timeout=20)
    wait_msg(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1 and not armed(h), timeout=10)
    p = wait_msg(m, "LOCAL_POSITION_NED")
    assert abs(p.z) < 0.1
    bat = wait_msg(m, "BATTERY_STATUS", timeout=3)
    assert bat.energy_consumed > 0, "the flight drew energy (hJ)"
    assert bat.current_consumed > 0


def test_parameters_list_read_and_set(sim):
    m = connect(sim.gcs_port)
    m.mav.param_request_list_send(1, 1)
    first = wait_msg(m, "PARAM_VALUE")
    count = first.param_count
    seen = {first.param_index: first.param_id}
    while len(seen) < count:
        p = wait_msg(m, "PARAM_VALUE", timeout=3)
        assert p.param_count == count
        seen[p.param_index] = p.param_id
    assert sorted(seen) == list(range(count))
    names = set(seen.values())
    for name in ("MIS_TAKEOFF_ALT", "RTL_RETURN_ALT", "COM_OF_LOSS_T", "COM_OBL_RC_ACT"):
        assert name in names

    alt = read_param(m, "MIS_TAKEOFF_ALT")
    assert alt.param_type == mavlink.MAV_PARAM_TYPE_REAL32
    # Read by index gives the same parameter.
    m.mav.param_request_read_send(1, 1, b"", alt.param_index)
    by_index = wait_msg(m, "PARAM_VALUE", lambda p: p.param_index == alt.param_index)
    assert by_index.param_id == "MIS_TAKEOFF_ALT"

    m.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 3.25, mavlink.MAV_PARAM_TYPE_REAL32)
    echoed = wait_msg(m, "PARAM_VALUE", lambda p: p.param_id == "MIS_TAKEOFF_ALT")
    assert echoed.param_value == pytest.approx(3.25)
    assert read_param(m, "MIS_TAKEOFF_ALT").param_value == pytest.approx(3.25)

    # Out of range: refused, the value in force is echoed.
    m.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 5000.0, mavlink.MAV_PARAM_TYPE_REAL32)
    echoed = wait_msg(m, "PARAM_VALUE", lambda p: p.param_id == "MIS_TAKEOFF_ALT")
    assert echoed.param_value == pytest.approx(3.25)

    # Integer parameter, bytewise as PX4 and MAVSDK do it.
    act = read_param(m, "COM_OBL_RC_ACT")
    assert int_param(act) == 0
    bytewise_4 = struct.unpack("<f", struct.pack("<i", 4))[0]
    m.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", bytewise_4, mavlink.MAV_PARAM_TYPE_INT32)
    assert int_param(wait_msg(m, "PARAM_VALUE", lambda p: p.param_id == "COM_OBL_RC_ACT")) == 4
    # ... and as a plain number, as scripts often send it.
    m.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", 5.0, mavlink.MAV_PARAM_TYPE_INT32)
    assert int_param(wait_msg(m, "PARAM_VALUE", lambda p: p.param_id == "COM_OBL_RC_ACT")) == 5


def last_counters(sim) -> dict[str, int]:
    lines = [ln for ln in sim.log_text().splitlines() if "mavlink counters" in ln]
    assert lines, "no counters line in the simulator log"
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)\b", lines[-1])}


def test_garbage_bad_crc_foreign_and_unsupported_are_ignored_and_counted(sim):
    m = connect(sim.gcs_port)
    # Raw datagrams go to the address the simulator's heartbeats come from.
    (addr,) = tuple(m.clients)
    sock_send = m.port.sendto

    # An arm command with a broken checksum must not arm the vehicle.
    good = m.mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    frame = bytearray(good.pack(m.mav))
    frame[-1] ^= 0xFF
    sock_send(bytes(frame), addr)
    # Pure noise, a lone marker byte and a truncated frame.
    sock_send(bytes(range(256)) * 4, addr)
    sock_send(b"\xfd", addr)
    sock_send(bytes(frame[:8]), addr)
    # A valid frame with a message id outside the dialect (id 0xABCDE).
    unknown = bytearray(b"\xfd\x04\x00\x00\x07\xff\xbe\xde\xbc\x0a\x01\x02\x03\x04\x00\x00")
    sock_send(bytes(unknown), addr)
    # An arm command for another system is not for us.
    m.mav.command_long_send(42, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)

    # Commands the autopilot does not implement: one in the dialect, one outside it.
    assert command(m, mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500) == UNSUPPORTED
    assert command(m, 31999) == UNSUPPORTED

    # Still alive, still answering, still disarmed.
    assert read_param(m, "MIS_TAKEOFF_ALT") is not None
    hb = wait_msg(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1, timeout=3)
    assert not armed(hb)
    time.sleep(1.5)  # one more counters line
    c = last_counters(sim)
    assert c["bad_crc"] >= 1
    assert c["garbage_bytes"] >= 900
    assert c["truncated"] >= 1
    assert c["unknown_messages"] >= 1
    assert c["foreign_target"] >= 1
    assert c["commands_unsupported"] >= 2
    assert sim.alive()


def test_ctrl_c_stops_cleanly_with_a_summary(sim):
    m = connect(sim.gcs_port)
    assert m is not None
    assert "listening" in sim.log_text()
    assert sim.stop() == 0
    assert "stopped" in sim.log_text()


@pytest.mark.parametrize("clock, low, high", [("accelerated:4", 2.5, 5.5), ("afap", 5.0, float("inf"))])
def test_clock_modes_stamp_messages_with_sim_time(sim_factory, clock, low, high):
    s = sim_factory(clock=clock)
    m = connect(s.gcs_port)
    a, t0 = latest(m, "ATTITUDE"), time.monotonic()
    time.sleep(1.0)
    b, t1 = latest(m, "ATTITUDE"), time.monotonic()
    ratio = (b.time_boot_ms - a.time_boot_ms) / 1000.0 / (t1 - t0)
    assert low < ratio < high, f"{clock}: {ratio:.2f} simulated s per wall s"
