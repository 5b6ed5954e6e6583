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
            vx, vy, vz = self.vel
            self.m.mav.set_position_target_local_ned_send(
                0, self.target[0], self.target[1], mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY_MASK,
                0, 0, 0, vx, vy, vz, 0, 0, 0, 0, 0,
            )
            self.sent += 1

    def run_for(self, m, seconds: float, on_msg: Callable | None = None):
        """Streams for `seconds`, handing every received message to `on_msg`."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.pump()
            msg = m.recv_match(blocking=True, timeout=0.02)
            if msg is not None and on_msg is not None:
                on_msg(msg)
