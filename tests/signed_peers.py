"""Test-only helpers for signing on the wire: a vehicle behind the companion's own GCS link
and a pymavlink ground station with a clock of its choosing, both on real UDP (127.0.0.1).

:class:`LinkVehicle` serves a :class:`hexlink.vehicle.Vehicle` through
:class:`hexlink.link.UdpEndpoint` (the class the companion's GCS link is) in a thread, and
routes as the companion does: a reply addressed to the sender goes back to the address it
wrote from, everything else to every peer; every 20 ms the vehicle observes a landed state
and ticks. What is tested is the link's signing; the companion's loop is tested elsewhere.

:class:`SignedGcs` is pymavlink's own ``mavutil`` ``udpout`` connection (255/190 unless
told otherwise) with signing set up, its clock ``clock_ahead_s`` off the real one.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable

from pymavlink import mavutil
from udp_vehicle_server import LANDED

from hexlink.link import UdpEndpoint
from hexlink.signing import signing_timestamp
from hexlink.vehicle import Vehicle

__all__ = ["LinkVehicle", "SignedGcs", "m"]

# MAVLink 2 (signing needs it): mavutil picks the protocol from the environment.
os.environ["MAVLINK20"] = "1"
mavutil.set_dialect("common")
m = mavutil.mavlink


class LinkVehicle:
    """A vehicle behind a signed :class:`UdpEndpoint` on ``port``, in a thread.

    Use as a context manager; leaving it stops the thread and closes the socket (a
    companion that ends). ``events`` collects what the link reports about signatures.
    """

    def __init__(self, key: bytes, port: int = 0, vehicle: Vehicle | None = None) -> None:
        self.vehicle = vehicle or Vehicle("planar-hex", require_signing=True)
        self.link = UdpEndpoint(("127.0.0.1", port), signing_key=key)
        self.port = self.link.address[1]
        self.lock = threading.Lock()
        self.events: list = []
        self.handled = 0  # messages handed to the vehicle
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._t0 = time.monotonic()
        self.vehicle.observe(LANDED, [0.0] * 6, None, 0.0)

    def __enter__(self) -> LinkVehicle:  # noqa: PYI034 - typing.Self is 3.11+
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.link.close()

    def _now(self) -> float:
        return time.monotonic() - self._t0

    def _pop_events(self) -> None:
        pop = getattr(self.link, "pop_signing_events", None)
        if pop is not None:
            self.events += pop()

    def _run(self) -> None:
        next_tick = 0.0
        while not self._stop.is_set():
            got = self.link.receive(0.005)
            if got is not None:
                packets, address = got
                for packet in packets:
                    if packet.msg is None:
                        continue
                    with self.lock:
                        self.handled += 1
                        replies = self.vehicle.handle(packet.msg, self._now())
                        for msg in replies:
                            if getattr(msg, "target_system", 0) == packet.sysid != 0:
                                self.link.send(msg, address)
                            else:
                                self.link.broadcast(msg)
                with self.lock:
                    self._pop_events()
            now = self._now()
            if now >= next_tick:
                next_tick = now + 0.02
                with self.lock:
                    out = self.vehicle.observe(LANDED, [0.0] * 6, None, now)
                    out += self.vehicle.tick(now)
                    for msg in out:
                        self.link.broadcast(msg)


class SignedGcs:
    """A pymavlink ground station whose signing clock is ``clock_ahead_s`` off the real one."""

    def __init__(self, port: int, key: bytes, *, clock_ahead_s: float = 0.0,
                 system: int = 255, component: int = 190, link_id: int = 0) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=system,
                                               source_component=component, dialect="common")
        self.conn.setup_signing(key, sign_outgoing=True, link_id=link_id,
                                initial_timestamp=signing_timestamp(time.time() + clock_ahead_s))
        self.mav = self.conn.mav
        self.system, self.component = system, component

    @property
    def seen_from_vehicle(self) -> int | None:
        """The last timestamp this station accepted from the vehicle (1/1, link 0)."""
        return self.mav.signing.stream_timestamps.get((0, 1, 1))

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def arm_message(self, arm: bool = True):
        return self.mav.command_long_encode(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                            1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)

    def wait(self, match: Callable[[object], bool], timeout_s: float, what: str,
             heartbeats: bool = False):
        """The first accepted message for which ``match`` holds; AssertionError after
        ``timeout_s``. Messages whose signature this station refused never match."""
        deadline = time.monotonic() + timeout_s
        next_beat = 0.0
        while True:
            now = time.monotonic()
            if now > deadline:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            if heartbeats and now >= next_beat:
                self.heartbeat()
                next_beat = now + 0.5
            msg = self.conn.recv_match(blocking=True, timeout=min(0.1, deadline - now))
            if msg is not None and msg.get_type() != "BAD_DATA" and match(msg):
                return msg

    def read_until(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Read (and drop) messages until ``condition()`` holds; AssertionError after
        ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            self.conn.recv_match(blocking=True, timeout=min(0.1, left))

    def ack_of(self, command: int, timeout_s: float = 3.0):
        return self.wait(lambda x: x.get_type() == "COMMAND_ACK" and x.command == command
                         and x.target_system == self.system, timeout_s,
                         f"the COMMAND_ACK of command {command}")

    def vehicle_heartbeat(self, timeout_s: float = 5.0, heartbeats: bool = True):
        return self.wait(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1,
                         timeout_s, "a HEARTBEAT from the vehicle", heartbeats=heartbeats)

    def close(self) -> None:
        self.conn.close()
