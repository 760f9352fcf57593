"""The companion's socket loop: two :class:`~hexlink.link.UdpEndpoint` links around a
:class:`~hexlink.companion.core.CompanionCore`.

All the companion's rules are the core's; this loop only waits on both sockets at once
(one :class:`hexlink.link.Poller`), hands what arrived to the core, sends what the core returns on the
link it names, and runs the core's timers after every wake-up. A flood of datagrams must
not starve the timers (heartbeats, silence): at most ``_MAX_DATAGRAMS_PER_PASS`` per link
are read in one pass, the rest waits for the next.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable

from hexlink.companion.core import CompanionCore, Link, Send
from hexlink.link import DEFAULT_HOST, QGC_PORT, Poller, UdpEndpoint, mavlink

__all__ = ["CompanionLoop", "freeze_startup_objects", "open_gcs_link", "open_plant_link"]

_MAX_DATAGRAMS_PER_PASS = 256


def freeze_startup_objects() -> None:
    """Keep what exists now (modules, pymavlink's tables) out of every full garbage
    collection: a full pass over them takes about 17 ms, four control periods at 4x real
    time, and it comes at random. Objects made later are collected as usual."""
    gc.collect()
    gc.freeze()


def open_gcs_link(port: int, signing_key: bytes | None = None, host: str = DEFAULT_HOST) -> UdpEndpoint:
    """The GCS endpoint on ``host``:``port`` (127.0.0.1 unless asked: a ground station on
    another machine is an explicit choice), pushing to QGroundControl's 127.0.0.1:14550.

    With ``signing_key`` everything sent is signed and received messages are marked
    signed or not; the vehicle (``require_signing``) decides what to refuse.
    """
    push = () if port == QGC_PORT else ((DEFAULT_HOST, QGC_PORT),)
    return UdpEndpoint((host, port), push_to=push, signing_key=signing_key)


def open_plant_link() -> UdpEndpoint:
    """An ephemeral plant-side endpoint that decodes only what the companion reads."""
    return UdpEndpoint((DEFAULT_HOST, 0), decode_ids=(mavlink.MAVLINK_MSG_ID_STATUSTEXT,))


class CompanionLoop:
    """Serve ``core`` over ``plant_link`` and ``gcs_link`` (None: no ground stations).

    Build the core with ``plant_mav=plant_link.mav``, ``gcs_mav=gcs_link.mav`` and
    ``gcs_push_to=gcs_link.push_to`` (:meth:`build` does), so that what it packs carries the
    endpoints' identity, sequence numbers and signing.
    """

    def __init__(self, core: CompanionCore, plant_link: UdpEndpoint, gcs_link: UdpEndpoint | None = None,
                 wall_clock: Callable[[], float] = time.monotonic):
        self.core = core
        self.plant_link = plant_link
        self.gcs_link = gcs_link
        self._wall = wall_clock
        self._poller = Poller([plant_link] if gcs_link is None else [plant_link, gcs_link])

    @classmethod
    def build(cls, vehicle, airframe, controller_name: str | None = None, *, plant_link: UdpEndpoint,
              plant_address, gcs_link: UdpEndpoint | None = None,
              wall_clock: Callable[[], float] = time.monotonic, **core_options) -> CompanionLoop:
        """The core (``core_options`` are :class:`CompanionCore`'s) wired to these links."""
        core = CompanionCore(vehicle, airframe, controller_name, plant_address=plant_address,
                             plant_mav=plant_link.mav,
                             gcs_mav=None if gcs_link is None else gcs_link.mav,
                             gcs_push_to=() if gcs_link is None else gcs_link.push_to,
                             start_wall_s=wall_clock(), **core_options)
        return cls(core, plant_link, gcs_link, wall_clock)

    def run(self, should_stop: Callable[[], bool], max_wait_s: float = 0.05) -> None:
        """Serve both links until ``should_stop()`` (checked at least every ``max_wait_s``)."""
        freeze_startup_objects()
        while not should_stop():
            self.run_once(max_wait_s)

    def run_once(self, max_wait_s: float = 0.05) -> None:
        """Wait (at most ``max_wait_s``) for traffic, act on it, then on the timers."""
        core = self.core
        wall = self._wall()
        timeout = min(max_wait_s, max(0.0, core.next_timer_wall_s - wall))
        ready = self._poller.wait(timeout)
        plant_ready = self.plant_link in ready
        gcs_ready = self.gcs_link is not None and self.gcs_link in ready
        if plant_ready:
            self._drain_plant()
        if gcs_ready:
            self._drain_gcs()
        self._send(core.tick(self._wall()))

    def _drain_plant(self) -> None:
        """Everything waiting on the plant link, to the core at once (its backlog rule needs
        the whole batch)."""
        datagrams = []
        for _ in range(_MAX_DATAGRAMS_PER_PASS):
            got = self.plant_link.receive_nowait()
            if got is None:
                break
            datagrams.append(got[0])
        if datagrams:
            self._send(self.core.on_plant(datagrams, self._wall()))

    def _drain_gcs(self) -> None:
        link = self.gcs_link
        assert link is not None  # polled only when there is one
        for _ in range(_MAX_DATAGRAMS_PER_PASS):
            got = link.receive_nowait()
            if got is None:
                return
            packets, address = got
            self._send(self.core.on_gcs(packets, address, self._wall()))

    def _send(self, sends: list[Send]) -> None:
        for data, address, link in sends:
            if link is Link.PLANT:
                self.plant_link.send_bytes(data, address)
            elif self.gcs_link is not None:  # the core sends to ground stations only with one
                self.gcs_link.send_bytes(data, address)
