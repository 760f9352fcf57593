"""The companion's ground-station side: who the stations are, what goes to them and when.

:class:`GroundStations` is the part of :class:`hexlink.companion.core.CompanionCore` that
faces the GCS link (sans-IO like the core, which owns one and hands it the wall time of each
call): the stations' addresses, replies to the sender and broadcasts to all, the per
destination pacing of answers (:mod:`hexlink.companion.pacing`), the parameter list in
progress, flood detection (:mod:`hexlink.companion.flood`) and the reports that go both to
stderr and to the stations. What it sends is appended to the core's list of
:class:`Send`; what it packs goes to the core's log. The core module's docstring
(Priorities) says how the plant comes first; here, what each ground-station message costs
and how what goes back is paced:

* Urgent traffic (telemetry streams, the vehicle's event messages, the core's reports) goes
  out at once, as it always did, and is charged to each destination's bandwidth.
* Answers to ground-station requests (everything
  :meth:`~hexlink.companion.core.CompanionCore.on_gcs` makes) go through a per-destination
  queue limited by ``gcs_rate_bytes_per_s`` (:class:`hexlink.companion.pacing.Pacer`; 100
  kB/s by default, PX4's Ethernet ``MAV_2_RATE``);
  :meth:`~hexlink.companion.core.CompanionCore.on_gcs` releases as many as it queued (its
  own answers, at once when the bandwidth allows),
  :meth:`~hexlink.companion.core.CompanionCore.tick` a few, and
  :meth:`~hexlink.companion.core.CompanionCore.paced` as many as the loop has time for. A
  full queue drops new answers (``gcs_dropped``, said once per episode), an answer identical
  to one still waiting is not queued twice, and answers that waited are counted
  (``gcs_deferred``).
* PARAM_REQUEST_LIST does not make 50 PARAM_VALUEs at once: it starts the link's one list
  (:class:`hexlink.companion.pacing.ListCursor`), or joins the one in progress, and the list
  is fed into the queues as they empty. 300 requests cost one list.
* A flood (:class:`hexlink.companion.flood.FloodMeter`: a source above 200 datagrams/s with
  a burst of 100, or one that keeps the loop's input backlogged for 50 ms) is said once per
  flood, a stderr line and a STATUSTEXT naming the source and the rate read, and what it
  sends meanwhile is counted (``gcs_flood_messages``); it is answered at 200 datagrams/s at
  most, the rest shed unparsed (``gcs_shed``,
  :meth:`~hexlink.companion.core.CompanionCore.gcs_admit`), so that the other stations do
  not wait behind it.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Iterable, Sequence
from typing import NamedTuple

from hexlink.companion.flood import FloodMeter, FloodStarted
from hexlink.companion.pacing import ListCursor, Pacer
from hexlink.flight_plan import VehicleProtocol
from hexlink.params import Params
from hexlink.wire import Packet, mavlink

__all__ = ["GroundStationFigures", "GroundStations", "Link", "Send"]

Address = tuple[str, int]

RELEASE_PER_CALL = 16  # paced datagrams one datagram's answers or a tick send at most
_LIST_LOW_WATER = 8  # a parameter list is fed while every destination has fewer waiting
_DROP_QUIET_S = 2.0  # wall s without drops to a destination before its next drop is said again
# Mission transfer items: a station answering our requests is not flooding.
_SOLICITED = frozenset({mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT, mavlink.MAVLINK_MSG_ID_MISSION_ITEM,
                        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT, mavlink.MAVLINK_MSG_ID_MISSION_REQUEST})


class Link(enum.Enum):
    """Which link a :class:`Send` goes out on."""

    PLANT = "plant"
    GCS = "gcs"


class Send(NamedTuple):
    """One datagram to send: its bytes, where to, and on which link."""

    data: bytes
    address: Address
    link: Link


class GroundStations:
    """The GCS link's state and rules (see the module docstring).

    Parameters
    ----------
    mav : pymavlink ``MAVLink`` whose identity, sequence numbers and signing what is sent
        takes (the loop's endpoint's).
    push_to : addresses every broadcast also goes to (QGroundControl's 14550).
    out : the core's list of sends, appended to.
    log : ``log(data)``: what is packed goes to the core's log at its clock.
    say : where the one-line reports go (stderr).
    params : ``params()``: the vehicle's parameters (None for a test double without them).
    rate_bytes_per_s, burst_bytes, queue_datagrams : the pacer's (:class:`Pacer`).
    flood_rate_hz, flood_burst : the flood meter's (:class:`FloodMeter`).

    Attributes (figures)
    --------------------
    flood_messages, shed, deferred, dropped : as the core's ``gcs_*`` figures.
    """

    def __init__(self, mav, push_to: Iterable[Address], *, out: list[Send], log: Callable[[bytes], None],
                 say: Callable[[str], None], params: Callable[[], Params | None],
                 rate_bytes_per_s: float, burst_bytes: float, queue_datagrams: int,
                 flood_rate_hz: float, flood_burst: float, wall_s: float = 0.0):
        self.mav = mav
        self.push_to: tuple[Address, ...] = tuple((a[0], a[1]) for a in push_to)
        self.peers: dict[tuple[int, int], Address] = {}  # (sysid, compid) -> last address
        self._out = out
        self._log = log
        self.say = say
        self._params = params
        self.pacer = Pacer(rate_bytes_per_s, burst_bytes, queue_datagrams)
        self.list = ListCursor()
        self._flood = FloodMeter(flood_rate_hz, flood_burst)
        self.flood_messages = 0
        self.shed = 0
        self.deferred = 0
        self.dropped = 0
        self._drops_said: dict[Address, float] = {}  # destination -> wall s of its last drop
        self.wall = wall_s  # the core's last call's wall time
        self.call = 0  # which core call this is (what waited is what a later one sent)

    def begin(self, wall_s: float) -> None:
        """A new call of the core's at wall time ``wall_s``."""
        self.wall = wall_s
        self.call += 1

    def receive(self, packets: Sequence[Packet], address: Address, vehicle: VehicleProtocol,
                now_s: float, gcs_s: float | None = None) -> None:
        """One datagram's packets from the ground station at ``address`` (none for garbage),
        at companion clock ``now_s`` and ground-station clock ``gcs_s`` (``now_s`` if None);
        what may go out now joins the sends (answers are paced: the rest waits for
        :meth:`release`). Every packet is logged; decoded ones (``msg`` not None) go to the
        vehicle, except PARAM_REQUEST_LIST, which starts or joins the link's list."""
        address = (address[0], address[1])
        self._meter(packets, address, self.wall)
        queued_before = self.pacer.counters.queued
        for packet in packets:  # as the link remembers them: every packet of the datagram first
            self.peers[(packet.sysid, packet.compid)] = address
        params = self._params()
        for packet in packets:
            self._log(packet.raw)
            msg = packet.msg
            if msg is None:
                continue
            if params is not None and self._lists_paced(packet) and params.wants_list(msg):
                self.list.request(params.count)
                continue
            self.reply(vehicle.handle(msg, now_s, gcs_s=gcs_s), packet.sysid, address)
        # What this datagram's answers cost, no more: the backlog (a list, older answers)
        # is the paced stage's, so that reading stays cheap while a list goes out.
        queued = self.pacer.counters.queued - queued_before
        if queued:
            self.release(self.wall, min(queued, RELEASE_PER_CALL), feed_list=False)

    def admit(self, address: Address) -> bool:
        """Before parsing a datagram from ``address``: False to shed it (its source floods
        and had its share, :meth:`FloodMeter.admit`); counted (``flood_messages``, ``shed``)."""
        if self._flood.admit((address[0], address[1]), self.wall):
            return True
        self.shed += 1
        self.flood_messages += 1
        return False

    def backlog(self, waiting: bool) -> None:
        """After a ground-station pass that left datagrams unread (``waiting``): input left
        waiting for long is a flood (:meth:`FloodMeter.backlog`), said once."""
        for started in self._flood.backlog(waiting, self.wall):
            self._say_flood(started)

    def signing_events(self, events: Sequence) -> None:
        """Each refused far-future signed packet (:class:`hexlink.signing.SuspectTimestamp`):
        one stderr line and a WARNING STATUSTEXT to the stations."""
        for event in events:
            self.say(f"hexlink companion: {event.sentence()}")
            if self.mav is not None:
                self.broadcast([self.mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING,
                                                           event.statustext().encode())])

    def next_release_s(self, now_wall_s: float) -> float | None:
        """Wall time (s) by which :meth:`release` has something to send (None: nothing waits)."""
        if self.list.active and self.mav is not None:
            return now_wall_s
        return self.pacer.next_release_s(now_wall_s)

    def _pack_gcs(self, msg) -> bytes:
        mav = self.mav
        data = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        self._log(data)
        return data

    def _gcs_addresses(self) -> list[Address]:
        """Every known station's address once, then the push addresses."""
        seen: list[Address] = []
        for address in (*self.peers.values(), *self.push_to):
            if address not in seen:
                seen.append(address)
        return seen

    def reply(self, messages: list, sysid: int, address: Address) -> None:
        """Replies addressed to the sender go to the address it wrote from only (another
        station has no use for them, and a 1000-item upload would double the traffic);
        the rest (STATUSTEXT, MISSION_CURRENT, ...) go to every station. Both through the
        pacer's queues (the module docstring, Priorities)."""
        if self.mav is None:
            return
        for msg in messages:
            if getattr(msg, "target_system", 0) == sysid and sysid != 0:
                self._queue(msg, [address])
            else:
                self._queue(msg, self._gcs_addresses())

    def broadcast(self, messages: list) -> None:
        """Urgent: out now to every station, charged to each one's bandwidth."""
        if not messages or self.mav is None:
            return
        pacer, wall = self.pacer, self.wall
        for msg in messages:
            data = self._pack_gcs(msg)
            for address in self._gcs_addresses():
                self._out.append(Send(data, address, Link.GCS))
                pacer.charge(address, len(data), wall)

    def _queue(self, msg, addresses: list[Address]) -> None:
        """``msg`` into the queue of each of ``addresses`` that has room and is not already
        waiting for the same answer; packed (and logged) once, and only if it goes anywhere."""
        pacer, wall = self.pacer, self.wall
        key = _answer_key(msg)
        targets = []
        for address in addresses:
            if pacer.waiting(address, key):
                pacer.coalesced()
            elif pacer.full(address):
                self._drop(address, msg)
            else:
                targets.append(address)
        if not targets:
            return
        data = self._pack_gcs(msg)
        for address in targets:
            pacer.enqueue(address, data, wall, key=key, name=msg.get_type(), call=self.call)

    def _drop(self, address: Address, msg) -> None:
        self.dropped += 1
        self.pacer.counters.dropped_by_type[msg.get_type()] += 1
        wall = self.wall
        last = self._drops_said.get(address)
        self._drops_said[address] = wall
        if last is not None and wall - last < _DROP_QUIET_S:
            return
        if len(self._drops_said) > 64:  # spoofed sources must not grow it without end
            self._drops_said = {address: wall}
        host, port = address
        self.report(f"GCS queue to {host}:{port} full: dropping",
                     mavlink.MAV_SEVERITY_WARNING,
                     detail=f" answers ({self.pacer.queue_datagrams} datagrams wait at most; "
                            f"first dropped: {msg.get_type()}; counted, said again after "
                            f"{_DROP_QUIET_S:g} s without drops)")

    def release(self, wall: float, limit: int | None, feed_list: bool = True) -> None:
        """Feed the parameter list in progress into the queues (``feed_list``), and send
        what the bandwidth allows (at most ``limit`` datagrams)."""
        if self.mav is None:
            return
        pacer, cursor, params = self.pacer, self.list, self._params()
        sent = 0
        while limit is None or sent < limit:
            if feed_list and cursor.active and params is not None:
                addresses = self._gcs_addresses()
                if not addresses:
                    cursor.remaining = 0  # nobody to send it to
                else:
                    room = _LIST_LOW_WATER - max(pacer.pending(a) for a in addresses)
                    if limit is not None:
                        room = min(room, limit - sent)  # packed only what may go now
                    for index in cursor.take(room):
                        self._queue(params.value_at(index), addresses)
            released = pacer.release(wall, None if limit is None else limit - sent)
            if not released:
                return
            for data, address, call in released:
                if call != self.call:
                    self.deferred += 1
                self._out.append(Send(data, address, Link.GCS))
            sent += len(released)
            if not (feed_list and cursor.active):
                return

    def _lists_paced(self, packet: Packet) -> bool:
        """PARAM_REQUEST_LIST goes to the paced list when there is a GCS link and the
        request is not our own looped back (the vehicle ignores those)."""
        mav = self.mav
        return mav is not None and (packet.sysid, packet.compid) != (mav.srcSystem, mav.srcComponent)

    def _meter(self, packets: Sequence[Packet], address: Address, wall: float) -> None:
        """Count the datagram for flood detection (garbage too; not mission transfer items)."""
        if packets and all(p.msgid in _SOLICITED for p in packets):
            return
        started = self._flood.heard(address, wall)
        if started is not None:
            self._say_flood(started)
        if self._flood.flooding(address):
            self.flood_messages += 1

    def _say_flood(self, started: FloodStarted) -> None:
        host, port = started.address
        more = "; more was sent than read, and waits or is dropped by the OS" if started.backlogged else ""
        self.report(f"GCS flood from {host}:{port}, {started.rate_hz:.0f} msg/s read",
                     mavlink.MAV_SEVERITY_WARNING,
                     detail=f" (answered within the ground-station budget{more}; counted, said once "
                            "per flood)")

    def report(self, text: str, severity: int, detail: str = "") -> None:
        """One line to ``say`` (``text`` then ``detail``) and a STATUSTEXT (``text``) to
        the ground stations."""
        self.say(f"hexlink companion: {text}{detail}")
        if self.mav is not None:
            self.broadcast([self.mav.statustext_encode(severity, text.encode()[:50])])


def _answer_key(msg) -> tuple:
    """What makes two answers the same (type and every field), hashable."""
    values = []
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        values.append(tuple(value) if isinstance(value, list) else value)
    return (msg.get_type(), *values)


class GroundStationFigures:
    """The ground-station side's figures, read from ``self.gcs`` (a :class:`GroundStations`):
    what the companion core reports of its floods, pacing and parameter lists (the launcher's
    summary, the flood figures, tests)."""

    gcs: GroundStations

    @property
    def gcs_flood_messages(self) -> int:
        """Datagrams read from sources while they flooded."""
        return self.gcs.flood_messages

    @property
    def gcs_shed(self) -> int:
        """Of those, datagrams shed unparsed (the source had its share)."""
        return self.gcs.shed

    @property
    def gcs_deferred(self) -> int:
        """Answers that waited in the pacer's queue (went out in a later call)."""
        return self.gcs.deferred

    @property
    def gcs_dropped(self) -> int:
        """Answers dropped because their destination's queue was full."""
        return self.gcs.dropped

    @property
    def _pacer(self) -> Pacer:
        return self.gcs.pacer

    @property
    def gcs_pending(self) -> int:
        """Answers waiting for bandwidth, all destinations together."""
        return self.gcs.pacer.total_pending

    @property
    def gcs_coalesced(self) -> int:
        """Requests and answers folded into ones already under way (a list joined, an
        identical answer already waiting)."""
        return self.gcs.pacer.counters.coalesced + self.gcs.list.joined

    @property
    def gcs_dropped_by_type(self) -> dict[str, int]:
        """Dropped answers by message name."""
        return dict(self.gcs.pacer.counters.dropped_by_type)

    @property
    def param_lists(self) -> int:
        """Parameter lists begun (a request while one runs joins it instead)."""
        return self.gcs.list.lists
