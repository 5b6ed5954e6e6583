"""pymavlink 2.4.50 against the real neuronav-sim process, as a PX4 user would script it."""

from __future__ import annotations

import struct
import time

import pytest
from pymavlink import mavutil

from conftest import DEFAULT_SCENARIO
from mavhelp import (
    HOLD,
    LAND,
    OFFBOARD,
    SetpointStreamer,
    armed,
    command,
    connect,
    mavlink,
    request_attitude,
    requested_attitude_ms,
    stamp_ms,
    wait_mode,
    wait_msg,
)

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


def read_param(m, name: str, timeout: float = 3.0):
    m.mav.param_request_read_send(1, 1, name.encode(), -1)
    return wait_msg(m, "PARAM_VALUE", lambda p: p.param_id == name, timeout=timeout)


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
    home = wait_msg(m, "HOME_POSITION", timeout=10)
    glob = wait_msg(m, "GLOBAL_POSITION_INT")
    assert abs(glob.lat - home.latitude) < 100 and abs(glob.lon - home.longitude) < 100
    ext = wait_msg(m, "EXTENDED_SYS_STATE")
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_offboard_flight_failsafe_hold_and_land(sim):
    m = connect(sim.gcs_port)
    # Heartbeat at 50 Hz so the failsafe's mode switch is seen within 20 ms.
    assert command(m, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 20_000) == ACCEPTED
    takeoff_alt = read_param(m, "MIS_TAKEOFF_ALT").param_value
    loss_t = read_param(m, "COM_OF_LOSS_T").param_value
    assert loss_t == pytest.approx(1.0)
    assert int_param(read_param(m, "COM_OBL_RC_ACT")) == 0, "offboard loss: Hold (no RC to fall back on)"

    assert command(m, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    wait_msg(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1 and armed(h), timeout=5)
    # pymavlink sends unused params as 0: param 7 = 0 AMSL means "use MIS_TAKEOFF_ALT".
    assert command(m, mavlink.MAV_CMD_NAV_TAKEOFF) == ACCEPTED
    pos = wait_msg(m, "LOCAL_POSITION_NED", lambda p: abs(-p.z - takeoff_alt) < 0.15, timeout=60)
    wait_mode(m, HOLD, timeout=20)
    wait_msg(m, "EXTENDED_SYS_STATE", lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR, timeout=10)
    x0, z0 = pos.x, pos.z

    # PX4 refuses OFFBOARD before setpoints have streamed for 1 s; stream 1.5 s first (all
    # durations here are the autopilot's, read from its time stamps, however slow it runs).
    streamer = SetpointStreamer(m)
    streamer.vel = (1.0, 0.0, 0.0)
    streamer.run_sim_for(m, 1.5)
    m.set_mode("OFFBOARD")
    ack = wait_msg(m, "COMMAND_ACK", lambda a: a.command == mavlink.MAV_CMD_DO_SET_MODE, pump=streamer.pump)
    assert ack.result == ACCEPTED
    wait_mode(m, OFFBOARD, timeout=5, pump=streamer.pump)

    samples = []
    streamer.run_sim_for(m, 4.0, on_msg=lambda msg: msg.get_type() == "LOCAL_POSITION_NED" and samples.append(msg))
    assert len(samples) > 60, "LOCAL_POSITION_NED should stream at 30 Hz"
    last = samples[-1]
    assert last.x - x0 > 2.5, f"moved {last.x - x0:.2f} m north in 4 s at 1 m/s"
    assert last.vx == pytest.approx(1.0, abs=0.15)
    assert abs(last.y) < 0.3 and abs(last.vy) < 0.15
    assert last.z == pytest.approx(z0, abs=0.3), "altitude held while flying north"

    # Stop streaming: after COM_OF_LOSS_T without a setpoint the autopilot leaves OFFBOARD
    # for Hold. The last setpoint goes between two ATTITUDE requests, so the autopilot's
    # time on receiving it lies between their stamps (usually all three are handled at once).
    z_at_loss = last.z
    request_attitude(m)
    streamer.send()
    request_attitude(m)
    sp_before_ms = requested_attitude_ms(m)
    sp_after_ms = requested_attitude_ms(m)
    # The mode switch lies between the last OFFBOARD heartbeat and the first Hold one; those
    # carry no time, so take the stamp of the message before the one and after the other.
    last_stamp = sp_after_ms  # everything sent after that answer is stamped no earlier
    before_last_offboard_ms = None
    hold_hb = None
    deadline = time.monotonic() + 15.0
    while True:
        assert time.monotonic() < deadline, "no failsafe within 15 s of the last setpoint"
        msg = m.recv_match(blocking=True, timeout=0.1)
        if msg is None:
            continue
        t = stamp_ms(msg)
        if t is not None:
            if hold_hb is not None:
                after_first_hold_ms = t
                break
            last_stamp = t
        elif msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 1:
            if msg.custom_mode == OFFBOARD:
                before_last_offboard_ms = last_stamp
            elif msg.custom_mode == HOLD:
                hold_hb = msg
            else:
                pytest.fail(f"left OFFBOARD for {mavutil.mode_string_v10(msg)}, not Hold")
    assert before_last_offboard_ms is not None, "OFFBOARD ended at once when the setpoints stopped"
    loss_ms = loss_t * 1000
    earliest, latest = before_last_offboard_ms - sp_after_ms, after_first_hold_ms - sp_before_ms
    print(f"failsafe between {earliest} and {latest} ms of simulated time after the last setpoint")
    # The failsafe fires one 1 ms physics step after COM_OF_LOSS_T; allow a step either side.
    assert latest >= loss_ms - 1, f"Hold by {latest} ms after the last setpoint: earlier than COM_OF_LOSS_T"
    assert earliest <= loss_ms + 2, f"still OFFBOARD {earliest} ms after the last setpoint: later than COM_OF_LOSS_T"
    assert armed(hold_hb)

    # Hold keeps the altitude and brakes to a stop within 3 s.
    end_ms = after_first_hold_ms + 3000
    while True:
        p = wait_msg(m, "LOCAL_POSITION_NED")
        assert p.z == pytest.approx(z_at_loss, abs=0.35)
        if p.time_boot_ms >= end_ms:
            break
    assert abs(p.vx) < 0.25 and abs(p.vy) < 0.25

    assert command(m, mavlink.MAV_CMD_NAV_LAND) == ACCEPTED
    wait_mode(m, LAND, timeout=10)
    wait_msg(m, "EXTENDED_SYS_STATE", lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND, timeout=60)
    wait_msg(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1 and not armed(h), timeout=30)
    p = wait_msg(m, "LOCAL_POSITION_NED")
    assert abs(p.z) < 0.1
    bat = wait_msg(m, "BATTERY_STATUS", timeout=10)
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


def wait_counters(sim, expected: dict[str, int], timeout: float = 15.0) -> dict:
    """The newest "mavlink counters" log line once it shows at least `expected` (one is
    logged every second of wall time)."""
    deadline = time.monotonic() + timeout
    while True:
        lines = sim.log_fields("mavlink counters")
        if lines and all(lines[-1][k] >= v for k, v in expected.items()):
            return lines[-1]
        assert time.monotonic() < deadline, f"counters short of {expected} after {timeout} s: {lines[-1:]}"
        time.sleep(0.1)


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
    hb = wait_msg(m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1, timeout=10)
    assert not armed(hb)
    wait_counters(
        sim,
        dict(bad_crc=1, garbage_bytes=900, truncated=1, unknown_messages=1, foreign_target=1, commands_unsupported=2),
    )
    assert sim.alive()


def test_ctrl_c_stops_cleanly_with_a_summary(sim):
    m = connect(sim.gcs_port)
    assert m is not None
    assert "listening" in sim.log_text()
    assert sim.stop() == 0
    assert "stopped" in sim.log_text()


PRFLT_S = 3.0  # COM_DISARM_PRFLT for the clock test: disarm when armed this long on the ground
STEP_S = 0.001  # the default scenario's physics step
MAX_LAG_S = 0.25  # the simulator's default [clock] max_lag_s: behind by more is a counted slip


@pytest.mark.parametrize("clock, factor", [("realtime", 1.0), ("accelerated:4", 4.0), ("afap", None)])
def test_clock_modes_pace_simulated_time_and_the_autopilot_runs_on_it(sim_factory, tmp_path, clock, factor):
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(DEFAULT_SCENARIO.read_text() + f"\n[autopilot]\nCOM_DISARM_PRFLT = {PRFLT_S}\n")
    s = sim_factory(clock=clock, scenario=scenario)
    m = connect(s.gcs_port)
    # Arm and never take off. No waiting for the ACK: as fast as possible, the simulator
    # streams faster than the client reads and the socket drops what does not fit; the
    # simulator's log says what happened when, in its own time.
    m.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)

    # ATTITUDE stamps with the wall time of their receipt, until the preflight disarm and
    # three counters lines (one per wall second) are in the log.
    stamps = []
    deadline = time.monotonic() + 60.0
    next_look = 0.0
    while True:
        now = time.monotonic()
        assert now < deadline, f"{clock}: no preflight disarm and 3 counters lines within 60 s:\n{s.log_text()}"
        if now >= next_look:
            next_look = now + 0.2
            if len(s.log_fields("mavlink counters")) >= 3 and s.log_fields("auto-disarm"):
                break
        msg = m.recv_match(type="ATTITUDE", blocking=True, timeout=0.05)
        if msg is not None:
            stamps.append((msg.time_boot_ms, time.monotonic()))
    assert s.stop() == 0
    counters = s.log_fields("mavlink counters")
    (summary,) = s.log_fields("stopped")
    print(
        f"{clock}: {summary['realtime_factor']:.2f} simulated s per wall s, "
        f"{summary['clock_slips']:.0f} clock slips, {len(stamps)} ATTITUDE received"
    )

    # The autopilot's timers run on simulated time whatever the clock: the preflight disarm
    # comes COM_DISARM_PRFLT after arming (give or take a physics step).
    (armed_at,) = s.log_fields("armed")
    (disarm,) = s.log_fields("auto-disarm")
    assert disarm["why"] == "Preflight"
    assert disarm["t_s"] - armed_at["t_s"] == pytest.approx(PRFLT_S, abs=2 * STEP_S)

    # Streams are scheduled in simulated time: ATTITUDE (50 Hz) is stamped on the 20 ms grid
    # (after the very first, sent at the first step), in order, whatever the loss.
    times = [t for t, _ in stamps]
    assert len(times) >= 2 and times == sorted(set(times))
    assert all(t % 20 == 0 for t in times if t >= 20), times[:10]

    tol = 2 * STEP_S
    if factor is None:
        # Not paced, so never behind: nothing to give up on; time only moves forward.
        assert summary["clock_slips"] == 0 and all(c["clock_slips"] == 0 for c in counters)
        assert all(b["sim_s"] > a["sim_s"] for a, b in zip(counters, counters[1:]))
        return
    # Paced: simulated time never runs ahead of `factor` x wall time, in the stamps as received
    # (the simulator started after launched_at) and in the simulator's own accounting...
    for t, received in stamps:
        assert t / 1000 <= factor * (received - s.launched_at) + tol, f"stamp {t} ms ahead of the clock"
    for c in counters:
        assert c["sim_s"] <= factor * c["wall_s"] + tol, c
    assert summary["sim_time_s"] <= factor * summary["wall_time_s"] + tol, summary
    # ... and falls behind only as far as it says: until its first slip it is never more than
    # max_lag_s of wall time behind the clock (further, and the loop gives up catching up and
    # counts a slip), and between lines with the same slip count it keeps the pace within
    # that lag. How close it keeps to the clock below the lag depends on the machine: not
    # asserted.
    lag = MAX_LAG_S * factor + tol
    for c in counters:
        if c["clock_slips"] == 0:
            assert factor * c["wall_s"] - c["sim_s"] <= lag, c
    for a, b in zip(counters, counters[1:]):
        assert b["clock_slips"] >= a["clock_slips"]
        if b["clock_slips"] == a["clock_slips"]:
            gained, paced = b["sim_s"] - a["sim_s"], factor * (b["wall_s"] - a["wall_s"])
            assert abs(gained - paced) <= lag, (a, b)
