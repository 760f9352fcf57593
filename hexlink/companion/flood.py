"""Flood detection on the ground-station link, sans-IO (wall time passed in).

A ground station that sends faster than any of them needs is *flooding*: the companion
still answers what it reads within its budget (:mod:`hexlink.companion.loop`), but says so
once, with the source and the rate, and counts what came meanwhile, instead of one line
per message. :class:`FloodMeter` flags a source in either of two ways:

* **Rate read.** A leaky bucket per source address: each datagram adds one, the bucket
  drains at ``rate_hz``; more than ``burst`` in it is a flood.
* **Backlog.** The meter sees datagrams when the companion *reads* them, and it reads the
  ground stations only within its budget: beyond it, datagrams wait in the socket buffer
  (and overflow it), so a loaded companion may read a flood more slowly than any rate
  threshold. The loop therefore says after each ground-station pass whether datagrams were
  left waiting (:meth:`FloodMeter.backlog`); input left waiting for ``backlog_s`` on end
  is a flood of the sources that made at least a quarter of what was read meanwhile.

While a source floods, what it sends is answered at ``rate_hz`` at most (a token bucket
of its own, :meth:`FloodMeter.admit`); the rest is shed: read and counted, never parsed.
Shedding costs a read and a look-up, so the socket buffer drains at once and the other
ground stations' datagrams do not wait behind thousands of the flood's.

A flood ends once its source has been quiet for ``quiet_s`` (its bucket back under the
burst for that long, no backlog it took part in), so a new flood after that is reported
anew.

Defaults: 200 datagrams/s with a burst of 100, a backlog of 50 ms, 1 s of quiet. A ground
station's own traffic is a heartbeat a second, a few commands and stream requests,
parameter reads and writes one by one, and the items of mission transfers, which go one
for one with the other side's requests (the caller does not count MISSION_ITEM_INT,
MISSION_ITEM, MISSION_REQUEST_INT and MISSION_REQUEST: a 1000-item upload over loopback
comes at 10,000 items/s and is no flood); 300 requests in 50 ms are one.

The rate said is the rate *read* (datagrams over the time since the bucket began to fill,
or since the backlog began): a lower bound of the sender's when the budget held it back.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEFAULT_FLOOD_BURST", "DEFAULT_FLOOD_RATE_HZ", "FloodMeter", "FloodStarted"]

Address = tuple[str, int]

DEFAULT_FLOOD_RATE_HZ = 200.0
DEFAULT_FLOOD_BURST = 100.0
DEFAULT_BACKLOG_S = 0.05
DEFAULT_QUIET_S = 1.0
_BACKLOG_SHARE = 0.25  # of the datagrams read during a backlog, to be one of its sources
_BACKLOG_MIN_READS = 10
_MAX_SOURCES = 64  # sources tracked at once; quiet ones are forgotten first
_ADMIT_BURST = 20.0  # datagrams a flooding source may have answered at once


@dataclass(frozen=True)
class FloodStarted:
    """``address`` began flooding; ``rate_hz`` datagrams/s read from it; ``backlogged``:
    found by the backlog it kept up (the sender's rate was higher than that)."""

    address: Address
    rate_hz: float
    backlogged: bool = False


class _Source:
    __slots__ = ("allowance", "busy_s", "count", "flooding", "last_s", "level", "since_s")

    def __init__(self, now_s: float):
        self.level = 0.0
        self.last_s = now_s
        self.since_s = now_s  # when the bucket last began to fill from empty
        self.count = 0  # datagrams since then
        self.flooding = False
        self.busy_s = -1e300  # last time it was over its burst or read during a backlog
        self.allowance = _ADMIT_BURST  # datagrams it may still have answered while flooding


class FloodMeter:
    """Per-source leaky buckets and the backlog watch (see the module docstring).

    Parameters
    ----------
    rate_hz : datagrams per second a source may send indefinitely.
    burst : datagrams beyond that rate a source may send at once.
    backlog_s : s of input left waiting, pass after pass, that make a flood.
    quiet_s : s a flooding source must be quiet for its flood to end.
    """

    def __init__(self, rate_hz: float = DEFAULT_FLOOD_RATE_HZ, burst: float = DEFAULT_FLOOD_BURST,
                 backlog_s: float = DEFAULT_BACKLOG_S, quiet_s: float = DEFAULT_QUIET_S):
        if not (rate_hz > 0.0 and burst > 0.0 and backlog_s > 0.0 and quiet_s > 0.0):
            raise ValueError("the flood rate, burst, backlog and quiet times must be positive")
        self.rate_hz = float(rate_hz)
        self.burst = float(burst)
        self.backlog_s = float(backlog_s)
        self.quiet_s = float(quiet_s)
        self.floods = 0  # floods begun
        self._sources: dict[Address, _Source] = {}
        self._backlog_since: float | None = None
        self._tally: dict[Address, int] = {}  # datagrams read per source during the backlog

    def flooding(self, address: Address) -> bool:
        source = self._sources.get(address)
        return source is not None and source.flooding

    def heard(self, address: Address, now_s: float) -> FloodStarted | None:
        """One datagram from ``address`` at ``now_s``; a :class:`FloodStarted` if its rate
        begins a flood (once per flood)."""
        source = self._source(address, now_s)
        level = source.level - max(0.0, now_s - source.last_s) * self.rate_hz
        if level <= 0.0:  # drained: what came before is over
            level = 0.0
            source.since_s = now_s
            source.count = 0
        source.level = level + 1.0
        source.last_s = now_s
        source.count += 1
        if self._backlog_since is not None:
            self._tally[address] = self._tally.get(address, 0) + 1
            if source.flooding:
                source.busy_s = now_s
        if source.level > self.burst:
            source.busy_s = now_s
            if not source.flooding:
                elapsed = now_s - source.since_s
                return self._start(source, address, source.count / elapsed if elapsed > 0.0 else source.count)
        return None

    def admit(self, address: Address, now_s: float) -> bool:
        """Whether to answer a datagram from ``address`` (before parsing it): always for a
        source that does not flood; for one that does, at ``rate_hz`` at most, and a shed
        one is counted (:meth:`heard`) all the same."""
        source = self._sources.get(address)
        if source is None or not source.flooding:
            return True
        allowance = min(_ADMIT_BURST, source.allowance + max(0.0, now_s - source.last_s) * self.rate_hz)
        admitted = allowance >= 1.0
        source.allowance = allowance - 1.0 if admitted else allowance
        if not admitted:
            self.heard(address, now_s)
        return admitted

    def backlog(self, waiting: bool, now_s: float) -> list[FloodStarted]:
        """After a ground-station pass: ``waiting`` if it left datagrams unread. Returns the
        floods a backlog kept up for ``backlog_s`` begins."""
        if not waiting:
            self._backlog_since = None
            self._tally = {}
            return []
        since = self._backlog_since
        if since is None:
            self._backlog_since = now_s
            return []
        elapsed = now_s - since
        if elapsed < self.backlog_s:
            return []
        total = sum(self._tally.values())
        out = []
        for address, n in self._tally.items():
            if n < _BACKLOG_MIN_READS or n < _BACKLOG_SHARE * total:
                continue
            source = self._source(address, now_s)
            source.busy_s = now_s
            if not source.flooding:
                out.append(self._start(source, address, n / elapsed, backlogged=True))
        return out

    def _start(self, source: _Source, address: Address, rate_hz: float, backlogged: bool = False) -> FloodStarted:
        source.flooding = True
        self.floods += 1
        return FloodStarted(address, rate_hz, backlogged)

    def _source(self, address: Address, now_s: float) -> _Source:
        source = self._sources.get(address)
        if source is None:
            self._make_room(now_s)
            source = self._sources[address] = _Source(now_s)
        elif (source.flooding and now_s - source.busy_s > self.quiet_s
              and source.level - (now_s - source.last_s) * self.rate_hz <= self.burst):
            source.flooding = False  # quiet long enough, and drained: that flood is over
        return source

    def _make_room(self, now_s: float) -> None:
        if len(self._sources) < _MAX_SOURCES:
            return
        # The longest idle go first (the flooding ones last).
        def idle(item: tuple[Address, _Source]) -> tuple[bool, float]:
            return (item[1].flooding, item[1].last_s)

        for address, _ in sorted(self._sources.items(), key=idle)[:_MAX_SOURCES // 4]:
            del self._sources[address]
            self._tally.pop(address, None)
