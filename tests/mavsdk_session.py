"""One MAVSDK session against one SITL pair, for the plugin-call catalogue
(tests/mavsdk_plugins.py): the pair, the connected System with every plugin a multicopter
script uses, and the few helpers each probe is written with.

The session owns an event loop that outlives each ``run`` (pytest calls one probe per test,
in order, on the same loop), so MAVSDK's subscriptions and the STATUSTEXT collector carry
over from one probe to the next. Every wait is a condition with a deadline on the wall
clock; nothing sleeps and then asserts.
"""

from __future__ import annotations

import asyncio
import math
import os
import time
from collections import deque
from collections.abc import AsyncIterator, Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

from sitl_helpers import Process, free_udp_port, hexlink_command

from hexlink.geometry import ned_to_geodetic
from hexlink.vehicle import DEFAULT_HOME

__all__ = [
    "OLD_LOG_BYTES",
    "PACING",
    "TAKEOFF_M",
    "Session",
    "answer",
    "first",
    "open_session",
    "until",
]

T = TypeVar("T")

PACING = ("--lockstep", "--speed", "10")
"""How the pair runs: lockstep (a loaded machine slows it down, never breaks the flight),
paced at most 10x real time; the ground-station timers follow the wall clock (README,
"Time"), so MAVSDK's own timeouts and its 20 Hz offboard stream keep their meaning."""

TAKEOFF_M = 3.0
"""The takeoff altitude the ground probes set (MIS_TAKEOFF_ALT) and the missions fly at (m)."""

OLD_LOG_BYTES = 20_000
"""The size of the earlier log the session leaves in the log folder for LogFiles to list
and download (bytes; the log being written grows too fast to download at a probe's pace)."""


async def answer(call: Awaitable[Any]) -> str:
    """What a MAVSDK call answers, as a script sees it: ``SUCCESS`` if it returns, else the
    name of the result enum its error carries (``COMMAND_DENIED``, ``UNSUPPORTED``, ...)."""
    try:
        await call
    except Exception as exc:
        result = getattr(exc, "result", None)
        if result is None:
            raise
        return getattr(result, "name", str(result))
    return "SUCCESS"


async def first(stream: AsyncIterator[T], timeout_s: float, what: str,
                accept: Callable[[T], bool] = lambda _v: True) -> T:
    """The first update of a MAVSDK subscription that ``accept`` takes, within ``timeout_s``
    of wall time; the subscription is closed either way."""
    async def take() -> T:
        async for value in stream:
            if accept(value):
                return value
        raise AssertionError(f"the {what} subscription ended")

    try:
        return await asyncio.wait_for(take(), timeout_s)
    except asyncio.TimeoutError:
        raise AssertionError(f"no {what} within {timeout_s:g} s") from None
    finally:
        await stream.aclose()  # type: ignore[attr-defined]


async def until(what: str, timeout_s: float, condition: Callable[[], Awaitable[bool]]) -> None:
    """Poll an async ``condition()`` (MAVSDK getters) until it holds; fail after the deadline."""
    deadline = time.monotonic() + timeout_s
    while not await condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        await asyncio.sleep(0.05)  # a poll interval of the getter, not a wait for an event


class Session:
    """The pair, the System and its plugins (module docstring)."""

    def __init__(self, sitl: Process, port: int, log_dir: Path, listen: tuple[str, ...] = ()):
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

        self.sitl, self.port, self.log_dir = sitl, port, log_dir
        self.loop = asyncio.new_event_loop()
        # MAVSDK's blocking calls run in the loop's executor; a call a probe gave up on keeps
        # its thread until MAVSDK's own timeout, so leave room for a few of those.
        self.loop.set_default_executor(ThreadPoolExecutor(max_workers=32))
        self.sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.texts: list[str] = []
        self.notes: dict[str, Any] = {}  # what a probe leaves for a later one
        self.drone: Any = self.run(self._connect(), 20.0)
        self._plugins()
        # The streams of ``listen`` ("plugin.subscribe_x"), subscribed from the start: a probe
        # then reads what came (the last few updates) instead of waiting for the next one.
        self.heard: dict[str, deque[Any]] = {}
        self._listening_since = time.monotonic()
        self._tasks = [self.loop.create_task(self._collect(self.telemetry.subscribe_status_text(), self.texts,
                                                           lambda t: t.text))]
        for name in listen:
            plugin, _, stream = name.partition(".")
            self.heard[name] = deque(maxlen=20)
            self._tasks.append(self.loop.create_task(self._collect(getattr(getattr(self, plugin), stream)(),
                                                                   self.heard[name])))

    async def _connect(self):
        await self.sdk.add_any_connection(f"udpout://127.0.0.1:{self.port}")
        drone = await self.sdk.first_autopilot(timeout_s=15.0)
        assert drone is not None, "MAVSDK found no autopilot"
        return drone

    def _plugins(self) -> None:
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.calibration import CalibrationAsync
        from mavsdk.asyncio.plugins.failure import FailureAsync
        from mavsdk.asyncio.plugins.geofence import GeofenceAsync
        from mavsdk.asyncio.plugins.info import InfoAsync
        from mavsdk.asyncio.plugins.log_files import LogFilesAsync
        from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
        from mavsdk.asyncio.plugins.mission import MissionAsync
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.shell import ShellAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        d = self.drone
        self.action, self.calibration, self.failure = ActionAsync(d), CalibrationAsync(d), FailureAsync(d)
        self.geofence, self.info = GeofenceAsync(d), InfoAsync(d)
        self.log_files, self.manual_control = LogFilesAsync(d), ManualControlAsync(d)
        self.mission, self.mission_raw, self.offboard = MissionAsync(d), MissionRawAsync(d), OffboardAsync(d)
        self.param, self.shell, self.telemetry = ParamAsync(d), ShellAsync(d), TelemetryAsync(d)

    @staticmethod
    async def _collect(stream: AsyncIterator[Any], into: Any, keep=lambda v: v) -> None:
        async for value in stream:
            into.append(keep(value))

    async def listened(self, at_least_s: float) -> None:
        """Wait until the streams listened to have been for ``at_least_s`` of wall time (at
        once, mostly: they are from the session's start)."""
        async def long_enough() -> bool:
            return time.monotonic() - self._listening_since >= at_least_s

        await until(f"{at_least_s:g} s of listening", at_least_s + 1.0, long_enough)

    async def heard_one(self, name: str, timeout_s: float, accept: Callable[[Any], bool] = lambda _v: True):
        """The latest update of the stream ``name`` (one listened to) that ``accept`` takes,
        waiting up to ``timeout_s`` from the session's start for one."""
        def found():
            return next((v for v in reversed(self.heard[name]) if accept(v)), None)

        async def arrived() -> bool:
            return found() is not None

        try:
            await until(name, max(0.0, self._listening_since + timeout_s - time.monotonic()), arrived)
        except AssertionError:
            last = self.heard[name][-1] if self.heard[name] else "nothing"
            raise AssertionError(f"no {name} update as expected within {timeout_s:g} s; the last: {last}") from None
        return found()

    def run(self, coro: Awaitable[T], timeout_s: float) -> T:
        """Run ``coro`` on the session's loop, failing after ``timeout_s`` of wall time."""
        return self.loop.run_until_complete(asyncio.wait_for(coro, timeout_s))

    # -- what probes ask about the vehicle ------------------------------------------------

    async def ned(self):
        """Position and velocity, NED about home (m, m/s): MAVSDK's position_velocity_ned."""
        pv = await self.telemetry.position_velocity_ned()
        return pv.position, pv.velocity

    async def near(self, north_m: float, east_m: float, down_m: float, tol_m: float,
                   still_m_s: float | None = None) -> bool:
        """At the point within ``tol_m`` (and slower than ``still_m_s``, if given)."""
        p, v = await self.ned()
        if math.dist((p.north_m, p.east_m, p.down_m), (north_m, east_m, down_m)) > tol_m:
            return False
        return still_m_s is None or math.hypot(v.north_m_s, v.east_m_s, v.down_m_s) < still_m_s

    async def speed(self) -> float:
        """Horizontal speed (m/s)."""
        _, v = await self.ned()
        return math.hypot(v.north_m_s, v.east_m_s)

    async def horizontally_near(self, north_m: float, east_m: float, tol_m: float) -> bool:
        p, _ = await self.ned()
        return math.hypot(p.north_m - north_m, p.east_m - east_m) < tol_m

    async def mode_is(self, name: str) -> bool:
        """MAVSDK's flight mode is ``name`` (a FlightMode member: HOLD, OFFBOARD, ...)."""
        from mavsdk.plugins.telemetry.telemetry import FlightMode

        return await self.telemetry.flight_mode() == FlightMode[name]

    async def text_since(self, start: int, fragment: str, timeout_s: float) -> str:
        """The first STATUSTEXT from index ``start`` on that contains ``fragment``."""
        async def seen() -> bool:
            return any(fragment in t for t in self.texts[start:])

        await until(f"a STATUSTEXT with {fragment!r}", timeout_s, seen)
        return next(t for t in self.texts[start:] if fragment in t)

    @staticmethod
    def global_point(north_m: float, east_m: float, up_m: float) -> tuple[float, float, float]:
        """Latitude, longitude (deg) and AMSL altitude (m) of a point about home."""
        lat, lon, alt = ned_to_geodetic(north_m, east_m, -up_m, DEFAULT_HOME)
        return lat, lon, alt

    def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        try:
            self.loop.run_until_complete(asyncio.gather(*self._tasks, return_exceptions=True))
        finally:
            self.sdk.destroy()
            self.loop.close()
            self.sitl.stop()


def open_session(log_dir: Path, listen: tuple[str, ...] = ()) -> Session:
    """Start ``hexlink sitl`` (PACING, serving ground stations, logging into ``log_dir``
    beside an earlier log of OLD_LOG_BYTES) and connect MAVSDK to it, listening to the
    streams of ``listen`` from the start."""
    old = log_dir / "earlier.tlog"
    old.write_bytes(bytes(range(256)) * (OLD_LOG_BYTES // 256) + bytes(OLD_LOG_BYTES % 256))
    os.utime(old, (1_600_000_000, 1_600_000_000))  # older than the log being written
    port = free_udp_port()
    sitl = Process(hexlink_command("sitl", *PACING, "--gcs-port", str(port), "--no-gcs-push",
                                   "--log", str(log_dir / "now.tlog")))
    try:
        sitl.wait_line(r"ground stations on", 30.0)
        return Session(sitl, port, log_dir, listen)
    except BaseException:
        sitl.stop()
        raise
