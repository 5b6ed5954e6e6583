"""Small pymavlink helpers shared by the tests: waits with timeouts, commands with ACKs."""

from __future__ import annotations

import time
from typing import Callable

from pymavlink import mavutil

mavlink = mavutil.mavlink

# PX4 custom_mode values (main << 16 | sub << 24).
HOLD = 50593792
TAKEOFF = 33816576
LAND = 100925440
OFFBOARD = 393216

# SET_POSITION_TARGET_LOCAL_NED type_mask: velocity only (position, acceleration, yaw,
# yaw rate ignored), as in PX4's documentation.
VELOCITY_ONLY_MASK = 0xDC7


def connect(port: int, timeout: float = 10.0):
    """Listens on 127.0.0.1:`port` (where the simulator sends first) and waits for a heartbeat."""
    m = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
    )
    hb = m.wait_heartbeat(timeout=timeout)
    assert hb is not None, f"no HEARTBEAT on udp port {port} within {timeout} s"
    return m


def wait_msg(m, mtype, cond: Callable = lambda msg: True, timeout: float = 5.0, pump: Callable | None = None):
    """First `mtype` message satisfying `cond` within `timeout` s. `pump` runs between reads."""
    deadline = time.monotonic() + timeout
    last = None
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise AssertionError(f"no {mtype} matching the condition within {timeout} s (last: {last})")
        if pump is not None:
            pump()
        msg = m.recv_match(type=mtype, blocking=True, timeout=min(remaining, 0.05 if pump else remaining))
        if msg is None:
            continue
        last = msg
        if cond(msg):
            return msg


def command(m, cmd: int, *params: float, timeout: float = 3.0, target=(1, 1)) -> int:
    """Sends COMMAND_LONG and returns the MAV_RESULT of its COMMAND_ACK."""
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(target[0], target[1], cmd, 0, *p)
    ack = wait_msg(m, "COMMAND_ACK", lambda a: a.command == cmd, timeout=timeout)
    return ack.result


def armed(hb) -> bool:
    return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def wait_mode(m, custom_mode: int, timeout: float, pump: Callable | None = None):
    return wait_msg(
        m, "HEARTBEAT", lambda h: h.get_srcSystem() == 1 and h.custom_mode == custom_mode, timeout, pump
    )


def stamp_ms(msg) -> int | None:
    """The simulated time a message was sent at (`time_boot_ms`), if it carries one."""
    return getattr(msg, "time_boot_ms", None)


def request_attitude(m, target=(1, 1)):
    """Asks for one ATTITUDE now; the autopilot stamps it with its time on handling the request."""
    m.mav.command_long_send(target[0], target[1], mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 30, 0, 0, 0, 0, 0, 0)


def requested_attitude_ms(m, timeout: float = 5.0, pump: Callable | None = None) -> int:
    """`time_boot_ms` of the ATTITUDE answering the oldest unanswered `request_attitude`.

    The autopilot sends the ACK, then the message, so the first ATTITUDE after the ACK is the
    answer. Call once per request, in order.
    """
    wait_msg(m, "COMMAND_ACK", lambda a: a.command == mavlink.MAV_CMD_REQUEST_MESSAGE, timeout, pump)
    return wait_msg(m, "ATTITUDE", timeout=timeout, pump=pump).time_boot_ms


def sim_time_ms(m, timeout: float = 5.0, pump: Callable | None = None) -> int:
    """The autopilot's time, ms: no earlier than when this was called, no later than its return."""
    request_attitude(m)
    return requested_attitude_ms(m, timeout, pump)


class SetpointStreamer:
    """Sends a velocity setpoint at `rate_hz` whenever `pump()` is called often enough."""

    def __init__(self, m, rate_hz: float = 20.0, target=(1, 1)):
        self.m = m
        self.period = 1.0 / rate_hz
        self.next = 0.0
        self.vel = (0.0, 0.0, 0.0)
        self.sent = 0
        self.target = target

    def pump(self):
        now = time.monotonic()
        if now >= self.next:
            self.next = now + self.period
            self.send()

    def send(self):
        """Sends the setpoint now, whenever the last one went."""
        vx, vy, vz = self.vel
        self.m.mav.set_position_target_local_ned_send(
            0, self.target[0], self.target[1], mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY_MASK,
            0, 0, 0, vx, vy, vz, 0, 0, 0, 0, 0,
        )
        self.sent += 1

    def run_sim_for(self, m, seconds: float, on_msg: Callable | None = None, timeout: float | None = None):
        """Streams until the autopilot's clock has advanced `seconds` (however slow it runs),
        handing every received message to `on_msg`; fails after `timeout` s of wall time."""
        end_ms = sim_time_ms(m, pump=self.pump) + round(seconds * 1000)
        timeout = timeout if timeout is not None else 10.0 + 5.0 * seconds
        deadline = time.monotonic() + timeout
        while True:
            assert time.monotonic() < deadline, f"{seconds} s of simulated time did not pass within {timeout} s"
            self.pump()
            msg = m.recv_match(blocking=True, timeout=0.02)
            if msg is None:
                continue
            if on_msg is not None:
                on_msg(msg)
            t = stamp_ms(msg)
            if t is not None and t >= end_ms:
                return
