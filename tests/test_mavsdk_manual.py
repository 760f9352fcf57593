"""MAVSDK's ManualControl and FollowMe plugins against the SITL pair, in one session (the
native ``mavsdk`` 4.x binding, as tests/test_mavsdk_guided.py connects it).

``hexlink sitl --speed 4`` serves ground stations on a free port. MAVSDK arms and takes
off; ``start_position_control`` is DENIED while the last ``set_manual_control_input`` is
older than COM_RC_LOSS_T, and accepted (POSCTL) while the inputs stream at 20 Hz; a stick to
the right moves the vehicle east; ``start_altitude_control`` gives ALTCTL; then
``FollowMe.set_config`` writes the FLW_TGT_* parameters, ``start`` gives FOLLOW_ME,
``set_target_location`` of a still target brings the vehicle to the configured distance and
height, and ``stop`` holds. Every await is bounded; every check waits on a condition with a
deadline.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from sitl_helpers import Process, arm_when_ready, free_udp_port, hexlink_command

from hexlink.geometry import ned_to_geodetic
from hexlink.vehicle import DEFAULT_HOME

mavsdk = pytest.importorskip("mavsdk", reason="MAVSDK (pip install mavsdk>=4) is not installed")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.follow_me import Config, FollowMeAsync, TargetLocation
from mavsdk.asyncio.plugins.manual_control import (
    ManualControlAsync,
    ManualControlError,
    ManualControlResult,
)
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

SPEED = "4"


async def _until(what: str, timeout_s: float, condition) -> None:
    """Poll an async ``condition()`` until it holds; fail after the deadline."""
    deadline = time.monotonic() + timeout_s
    while not await condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        await asyncio.sleep(0.05)  # a poll interval of the getter, not a wait for an event


async def session(port: int) -> dict:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    seen: dict = {}
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpout://127.0.0.1:{port}")
        drone = await sdk.first_autopilot(timeout_s=10.0)
        assert drone is not None, "MAVSDK found no autopilot"
        action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
        manual, follow, param = ManualControlAsync(drone), FollowMeAsync(drone), ParamAsync(drone)

        async def ned():
            pv = await telemetry.position_velocity_ned()
            return pv.position, pv.velocity

        async def mode_is(mode) -> bool:
            return await telemetry.flight_mode() == mode

        await arm_when_ready(action)
        await asyncio.wait_for(action.takeoff(), 5.0)

        async def up() -> bool:
            return await mode_is(FlightMode.HOLD) and (await ned())[0].down_m < -4.5

        await _until("hovering after the takeoff", 30.0, up)

        # An input, then silence beyond COM_RC_LOSS_T (0.5 s): the switch is denied.
        await asyncio.wait_for(manual.set_manual_control_input(0.0, 0.0, 0.5, 0.0), 5.0)
        await asyncio.sleep(1.0)  # the silence itself is what is tested
        try:
            await asyncio.wait_for(manual.start_position_control(), 5.0)
            seen["stale_switch"] = "accepted"
        except ManualControlError as exc:
            seen["stale_switch"] = exc.result

        sticks = [0.0, 0.0, 0.5, 0.0]  # x pitch, y roll, z throttle 0..1 (0.5 holds), r yaw
        streaming = True

        async def stream() -> None:
            while streaming:
                await manual.set_manual_control_input(*sticks)
                await asyncio.sleep(0.05)  # 20 Hz, as a joystick loop sends

        streamer = asyncio.ensure_future(stream())
        try:
            await asyncio.sleep(0.2)
            await asyncio.wait_for(manual.start_position_control(), 5.0)
            await _until("flight mode POSCTL", 5.0, lambda: mode_is(FlightMode.POSCTL))
            start, _ = await ned()
            sticks[1] = 0.7  # right: east (the vehicle heads north)

            async def east() -> bool:
                p, v = await ned()
                return p.east_m - start.east_m > 2.0 and v.east_m_s > 0.8

            await _until("east on the roll stick", 20.0, east)
            sticks[1] = 0.0
            await asyncio.wait_for(manual.start_altitude_control(), 5.0)
            await _until("flight mode ALTCTL", 5.0, lambda: mode_is(FlightMode.ALTCTL))
            await asyncio.wait_for(action.hold(), 5.0)
            await _until("HOLD", 5.0, lambda: mode_is(FlightMode.HOLD))
        finally:
            streaming = False
            await asyncio.wait_for(streamer, 5.0)

        # Follow Me: the parameters, the mode, a still target 20 m north of home.
        await asyncio.wait_for(follow.set_config(Config(
            follow_height_m=10.0, follow_distance_m=6.0, responsiveness=0.2,
            altitude_mode=Config.FollowAltitudeMode.CONSTANT, max_tangential_vel_m_s=4.0,
            follow_angle_deg=180.0)), 10.0)
        seen["FLW_TGT_DST"] = await asyncio.wait_for(param.get_param_float("FLW_TGT_DST"), 5.0)
        seen["FLW_TGT_HT"] = await asyncio.wait_for(param.get_param_float("FLW_TGT_HT"), 5.0)
        await asyncio.wait_for(follow.start(), 5.0)
        await _until("flight mode FOLLOW_ME", 5.0, lambda: mode_is(FlightMode.FOLLOW_ME))
        lat, lon, alt = ned_to_geodetic(20.0, 0.0, 0.0, DEFAULT_HOME)
        await asyncio.wait_for(follow.set_target_location(TargetLocation(lat, lon, alt, 0.0, 0.0, 0.0)), 5.0)

        async def at_distance() -> bool:
            p, v = await ned()
            return (abs(math.hypot(p.north_m - 20.0, p.east_m) - 6.0) < 0.3 and abs(p.down_m + 10.0) < 0.3
                    and math.hypot(v.north_m_s, v.east_m_s) < 0.1)

        await _until("6 m from the target, 10 m up", 40.0, at_distance)
        seen["follow_active"] = await follow.is_active()
        await asyncio.wait_for(follow.stop(), 5.0)
        await _until("HOLD after FollowMe.stop()", 5.0, lambda: mode_is(FlightMode.HOLD))
    return seen


def test_mavsdk_manual_control_and_follow_me_on_the_pair():
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--speed", SPEED, "--gcs-port", str(port))) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        seen = asyncio.run(asyncio.wait_for(session(port), 180.0))
    assert seen["stale_switch"] == ManualControlResult.COMMAND_DENIED
    assert (seen["FLW_TGT_DST"], seen["FLW_TGT_HT"]) == (6.0, 10.0)
    assert seen["follow_active"]
