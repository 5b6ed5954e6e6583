"""MAVSDK 4.1.0 (the native binding, asyncio API) flying the real neuronav-sim process.

This is the path a MAVSDK user takes against a PX4 SITL: connect on the API link, wait for
the autopilot, check health, arm, take off, fly offboard velocity setpoints (local NED,
then body frame) and an attitude, stop, go to a location, land.
Real time only: MAVSDK's timeouts and retries assume it.
"""

from __future__ import annotations

import asyncio

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import (
    Attitude,
    OffboardAsync,
    OffboardError,
    VelocityBodyYawspeed,
    VelocityNedYaw,
)
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

STEP_S = 0.1


async def until(what: str, check, timeout_s: float):
    """Polls the async predicate `check` until it holds; fails after `timeout_s`."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    last = None
    while asyncio.get_running_loop().time() < deadline:
        last = await check()
        if last:
            return last
        await asyncio.sleep(STEP_S)
    raise AssertionError(f"{what} not reached within {timeout_s} s (last: {last!r})")


async def position(telemetry):
    return (await telemetry.position_velocity_ned()).position


async def flight(api_port: int):
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://0.0.0.0:{api_port}")
        system = await mavsdk.first_autopilot(timeout_s=10)
        assert system is not None, "MAVSDK found no autopilot"
        telemetry = TelemetryAsync(system)
        action = ActionAsync(system)
        offboard = OffboardAsync(system)

        await until("health_all_ok", telemetry.health_all_ok, 15)
        health = await telemetry.health()
        assert health.is_armable
        assert health.is_home_position_ok
        assert not await telemetry.armed()
        takeoff_alt = await action.get_takeoff_altitude()
        assert takeoff_alt > 0.5

        await action.arm()
        await until("armed", telemetry.armed, 5)
        await action.takeoff()
        await until("in_air", telemetry.in_air, 20)

        async def at_takeoff_alt():
            return abs(-(await position(telemetry)).down_m - takeoff_alt) < 0.2

        await until("takeoff altitude", at_takeoff_alt, 25)
        start = await position(telemetry)

        # PX4 refuses offboard.start() until setpoints have streamed for 1 s of its time;
        # MAVSDK repeats the last one at 20 Hz, so ask until the autopilot accepts.
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 0.0))

        async def offboard_started():
            try:
                await offboard.start()
            except OffboardError:
                return False
            return True

        await until("offboard.start() accepted", offboard_started, 15)
        assert await offboard.is_active()

        async def moved_east():
            p = await position(telemetry)
            return p.east_m - start.east_m > 2.0

        await until("2 m east at 1 m/s", moved_east, 20)
        vel = (await telemetry.position_velocity_ned()).velocity
        assert vel.east_m_s == pytest.approx(1.0, abs=0.2)
        assert abs(vel.north_m_s) < 0.2
        p = await position(telemetry)
        assert p.down_m == pytest.approx(start.down_m, abs=0.3), "altitude held"
        mode = await telemetry.flight_mode()
        assert mode.name == "OFFBOARD"

        # Body-frame velocity (MAV_FRAME_BODY_NED), as MAVSDK's own offboard examples fly:
        # facing North (yaw 0 above), 1 m/s forward is 1 m/s North.
        await offboard.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))
        north0 = (await position(telemetry)).north_m

        async def moved_north():
            return (await position(telemetry)).north_m - north0 > 2.0

        await until("2 m north at 1 m/s forward", moved_north, 20)
        vel = (await telemetry.position_velocity_ned()).velocity
        assert vel.north_m_s == pytest.approx(1.0, abs=0.2)
        assert abs(vel.east_m_s) < 0.2
        assert (await telemetry.flight_mode()).name == "OFFBOARD", "the body-frame stream keeps offboard"

        # An attitude target (SET_ATTITUDE_TARGET): 10° of right roll, facing North, at about
        # hover thrust (0.205 of the maximum for the simulated Bebop 2).
        await offboard.set_attitude(Attitude(10.0, 0.0, 0.0, 0.21))

        async def rolled():
            e = await telemetry.attitude_euler()
            return abs(e.roll_deg - 10.0) < 2.0 and abs(e.pitch_deg) < 2.0

        await until("rolled 10° right", rolled, 5)
        assert (await telemetry.flight_mode()).name == "OFFBOARD", "the attitude stream keeps offboard"

        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))

        async def stopped():
            v = (await telemetry.position_velocity_ned()).velocity
            return abs(v.north_m_s) < 0.2 and abs(v.east_m_s) < 0.2

        await until("stopped on a zero velocity setpoint", stopped, 20)
        await offboard.stop()

        async def in_hold():
            return (await telemetry.flight_mode()).name == "HOLD"

        await until("Hold after offboard.stop()", in_hold, 5)

        # Go to a point 4 m North, 1 m higher (MAV_CMD_DO_REPOSITION), turning to face East.
        here = await telemetry.position()
        ned0 = await position(telemetry)
        await action.goto_location(
            here.latitude_deg + 4.0 / 111_319.49, here.longitude_deg, here.absolute_altitude_m + 1.0, 90.0
        )

        async def arrived():
            p = await position(telemetry)
            v = (await telemetry.position_velocity_ned()).velocity
            return (
                abs(p.north_m - ned0.north_m - 4.0) < 0.3
                and abs(p.east_m - ned0.east_m) < 0.3
                and abs(p.down_m - ned0.down_m + 1.0) < 0.3
                and abs(v.north_m_s) < 0.1
            )

        await until("at the goto_location point", arrived, 20)
        assert (await telemetry.flight_mode()).name == "HOLD"
        yaw_deg = (await telemetry.attitude_euler()).yaw_deg
        assert yaw_deg == pytest.approx(90.0, abs=5.0), "faces East"

        await action.land()

        async def landed_and_disarmed():
            return not await telemetry.in_air() and not await telemetry.armed()

        await until("landed and disarmed", landed_and_disarmed, 25)
        battery = await telemetry.battery()
        assert battery.voltage_v > 5.0


def test_mavsdk_offboard_flight(sim):
    asyncio.run(asyncio.wait_for(flight(sim.api_port), timeout=120))
