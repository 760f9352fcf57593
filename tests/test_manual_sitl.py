"""POSCTL from MANUAL_CONTROL and Follow Me from FOLLOW_TARGET, flown by a pymavlink ground
station over UDP against the SITL pair (``hexlink sitl --speed 4``: the real plant, the real
companion), sharing one pair.

The station streams its sticks at 20 Hz of its own wall clock and the target at 1 Hz
(MAVSDK's rate) of the vehicle's, while it waits; every check waits on a condition with a
deadline. POSCTL: a hold
with centred sticks, a stick to the right moves the vehicle east (it heads north), centring
it stops the vehicle and holds there. Follow Me: a target walking north at 1 m/s of the
vehicle's time (``time_boot_ms``, sim time: a loaded machine runs the pair at 1.5-4x, and a
target walking on the wall clock would change speed with it) is followed from behind at
FLW_TGT_DST and FLW_TGT_HT.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import development
from sitl_helpers import Process, free_udp_port, hexlink_command, wait_until
from test_px4_telemetry import Peer

from hexlink.geometry import ned_to_geodetic
from hexlink.vehicle import DEFAULT_HOME, Mode, custom_mode_of

NAN = math.nan
SPEED = 4.0
ACCEPTED = development.MAV_RESULT_ACCEPTED
SET_MODE = development.MAV_CMD_DO_SET_MODE


class Pilot(Peer):
    """A ground station that streams its sticks (20 Hz) and, once set, a target (1 Hz)."""

    def __init__(self, address) -> None:
        super().__init__(address)
        self.sticks = (0, 0, 500, 0)
        self.target_ne: tuple[float, float] | None = None
        self.target_velocity = (0.0, 0.0)
        self._target_since = 0.0
        self.sim_s = 0.0  # the vehicle's clock: the latest time_boot_ms seen
        self._scanned = 0
        self._next_stick = 0.0
        self._next_target = 0.0
        self._next_target_wall = 0.0

    def start_target(self, north: float, east: float, velocity=(0.0, 0.0)) -> None:
        """A target at (north, east) moving at ``velocity`` (NED m/s of the vehicle's time)."""
        self.target_ne, self.target_velocity, self._target_since = (north, east), velocity, self.sim_s
        self._next_target = self.sim_s

    def target_now(self) -> tuple[float, float]:
        return self.target_at(self.sim_s)

    def target_at(self, sim_s: float) -> tuple[float, float]:
        """Where the target is at the vehicle's time ``sim_s``."""
        assert self.target_ne is not None
        t = sim_s - self._target_since
        return (self.target_ne[0] + self.target_velocity[0] * t, self.target_ne[1] + self.target_velocity[1] * t)

    def _read(self) -> bool:
        now = time.monotonic()
        if now >= self._next_stick:
            self._next_stick = now + 0.05
            self.send(development.MAVLink_manual_control_message(1, *self.sticks, 0))
        if self.target_ne is not None and (self.sim_s >= self._next_target or now >= self._next_target_wall):
            # 1 Hz of the vehicle's time (the walk's own), and at least every 1 s of wall time:
            # a loaded machine may run the pair slower than real time, and 3 s of the station's
            # silence is a lost target.
            self._next_target, self._next_target_wall = self.sim_s + 1.0, now + 1.0
            lat, lon, alt = ned_to_geodetic(*self.target_now(), 0.0, DEFAULT_HOME)
            self.send(development.MAVLink_follow_target_message(
                round(now * 1000), 1, round(lat * 1e7), round(lon * 1e7), alt, [NAN] * 3, [NAN] * 3,
                [1.0, NAN, NAN, NAN], [NAN] * 3, [NAN] * 3, 0))
        super()._read()
        for m in self.seen[self._scanned:]:
            if m.get_type() == "LOCAL_POSITION_NED":
                self.sim_s = max(self.sim_s, m.time_boot_ms / 1000.0)
        self._scanned = len(self.seen)
        return True

    def local(self, timeout_s: float = 2.0):
        """The next LOCAL_POSITION_NED."""
        start = len(self.seen)
        return self.wait_for(lambda m: m.get_type() == "LOCAL_POSITION_NED", "LOCAL_POSITION_NED",
                             timeout_s, start=start)

    def mode_is(self, mode: str, what: str, timeout_s: float = 5.0) -> None:
        start = len(self.seen)
        self.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1
                      and m.custom_mode == custom_mode_of(mode), what, timeout_s, start=start)

    def still(self, speed_mps: float) -> bool:
        """Slower than ``speed_mps`` for the next 0.4 s of wall time."""
        return max(math.dist((0.0, 0.0, 0.0), (m.vx, m.vy, m.vz)) for m in self.watch(0.4)) < speed_mps

    def watch(self, seconds: float):
        """Every LOCAL_POSITION_NED for ``seconds`` of wall time (streaming meanwhile)."""
        end = time.monotonic() + seconds
        out = []
        while time.monotonic() < end:
            out.append(self.local())
        return out


@pytest.fixture(scope="module")
def pilot():
    """The pair, a pilot connected, the vehicle hovering 5 m up in AUTO.LOITER."""
    port = free_udp_port()
    with Process(hexlink_command("sitl", "--speed", str(SPEED), "--gcs-port", str(port))) as sitl:
        sitl.wait_line(r"ground stations on", 30.0)
        peer = Pilot(("127.0.0.1", port))
        try:
            wait_until(lambda: peer.ask(development.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == ACCEPTED, 15.0,
                       "arming (once the state is in)")
            assert peer.ask(development.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)[0] == ACCEPTED
            peer.mode_is(Mode.LOITER, "AUTO.LOITER after the takeoff to MIS_TAKEOFF_ALT", 15.0)
            yield peer
        finally:
            peer.close()


def test_posctl_holds_moves_with_the_stick_and_stops_when_it_is_centred(pilot):
    pilot.sticks = (0, 0, 500, 0)
    result, _ = pilot.ask(SET_MODE, 1, 3, 0)
    assert result == ACCEPTED
    pilot.mode_is(Mode.POSCTL, "POSCTL in HEARTBEAT")
    wait_until(lambda: pilot.still(0.02), 15.0, "the takeoff settled: still for 0.4 s")
    start = pilot.local()
    held = pilot.watch(1.0)  # 2-4 s of sim time with the sticks centred
    assert max(math.dist((m.x, m.y, m.z), (start.x, start.y, start.z)) for m in held) < 0.2
    pilot.sticks = (0, 700, 500, 0)  # right: east, the vehicle heading north
    def moving_east(m) -> bool:
        return m.y - start.y > 3.0 and m.vy > 1.0

    wait_until(lambda: moving_east(pilot.local()), 10.0, "moving east")
    moving = pilot.local()
    assert abs(moving.x - start.x) < 0.5 and abs(moving.z - start.z) < 0.3
    pilot.sticks = (0, 0, 500, 0)
    released = pilot.local()

    wait_until(lambda: pilot.still(0.05), 15.0, "stopped, and still for 0.4 s")
    stop = pilot.local()
    assert 0.0 < stop.y - released.y < 12.0 and abs(stop.x - start.x) < 0.5  # braked, east
    after = pilot.watch(0.5)  # held (the path loop settles on the point within half a metre)
    assert max(math.dist((m.x, m.y, m.z), (stop.x, stop.y, stop.z)) for m in after) < 0.5
    assert pilot.ask(SET_MODE, 1, 4, 3)[0] == ACCEPTED  # back to AUTO.LOITER for the next test


def test_follow_me_keeps_the_distance_and_height_behind_a_walking_target(pilot):
    here = pilot.local()
    assert pilot.ask(SET_MODE, 1, 4, 8)[0] == ACCEPTED  # no target yet: it holds
    pilot.mode_is(Mode.FOLLOW_TARGET, "AUTO.FOLLOW_TARGET in HEARTBEAT")
    pilot.start_target(here.x + 10.0, here.y, velocity=(1.0, 0.0))  # north

    def behind_at_distance(m) -> bool:
        tn, te = pilot.target_at(m.time_boot_ms / 1000.0)
        return abs(math.hypot(m.x - tn, m.y - te) - 8.0) < 0.5 and abs(m.z + 8.0) < 0.3 and m.x < tn

    # The first reports say where, not how fast: the vehicle settles once the target's speed is known.
    wait_until(lambda: pilot.local() and pilot.target_now()[0] > here.x + 20.0, 30.0, "the target 10 m on")
    wait_until(lambda: behind_at_distance(pilot.local()), 20.0, "8 m behind the target, 8 m up")
    samples = []
    for m in pilot.watch(2.0):
        tn, te = pilot.target_at(m.time_boot_ms / 1000.0)
        samples.append((math.hypot(m.x - tn, m.y - te), -m.z, tn - m.x))
    assert all(abs(d - 8.0) < 1.0 for d, _, _ in samples), samples
    assert all(abs(h - 8.0) < 0.3 for _, h, _ in samples), samples
    assert all(ahead > 7.0 for _, _, ahead in samples), samples  # behind it (FLW_TGT_FA 180)
    pilot.target_ne = None
    assert pilot.ask(SET_MODE, 1, 4, 3)[0] == ACCEPTED
