"""Pacing of what the companion sends to ground stations, sans-IO (time passed in).

PX4's mavlink module gives each link a data rate (``MAV_x_RATE``, bytes/s): streams are
scheduled at their rates and scaled down only if they alone would exceed it, and bulk
answers (the parameter list, ``MavlinkParametersManager::send``) go out a few at a time,
only while the link's transmit buffer has room; a PARAM_REQUEST_LIST that comes while a
list is being sent does not queue a second list, it restarts the one in progress (one list
per link). hexlink does the same with two pieces:

* :class:`Pacer`: per destination address a token bucket of bytes (``rate_bytes_per_s``,
  refilled with the wall time passed in, at most ``burst_bytes`` saved up) and a bounded
  FIFO of datagrams waiting for it. Urgent traffic (telemetry streams, event messages,
  STATUSTEXT) goes out at once and is only *charged* to the bucket
  (:meth:`Pacer.charge`), so streams keep their rates and bulk answers get what is left.
  Answers to ground-station requests are queued (:meth:`Pacer.enqueue`) and leave in
  order as the bucket allows (:meth:`Pacer.release`). A full queue drops the new datagram
  (tail drop: what was promised first goes first) and says so through its counters;
  a reply identical to one still waiting for the same destination is not queued twice.
* :class:`ListCursor`: the one parameter list in progress on the link, sent in index order;
  a request while it runs *joins* it: the list goes on from where it is and wraps round,
  so the new requester (and everyone else) gets every index once more, and a flood of
  requests costs one list, not one list per request. (PX4 restarts from index 0 instead; a
  join gives the same guarantee and cannot be starved by a stream of requests.)

Default rate: :data:`DEFAULT_GCS_RATE_BYTES_PER_S`, 100 kB/s, PX4's ``MAV_2_RATE`` default
on its Ethernet boards (FMU-v6X); PX4 SITL's GCS link runs at 4 MB/s, but here every byte
costs interpreter time in the loop that flies the vehicle, and 100 kB/s is about 2,700
PARAM_VALUE a second per station, a 50-parameter list in under 20 ms.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import NamedTuple

__all__ = [
    "DEFAULT_GCS_BURST_BYTES",
    "DEFAULT_GCS_QUEUE_DATAGRAMS",
    "DEFAULT_GCS_RATE_BYTES_PER_S",
    "ListCursor",
    "Pacer",
    "PacerCounters",
    "Released",
]

Address = tuple[str, int]

DEFAULT_GCS_RATE_BYTES_PER_S = 100_000.0
"""Bytes per second per ground-station address (PX4's MAV_2_RATE on Ethernet boards)."""
DEFAULT_GCS_BURST_BYTES = 2_000.0
"""Bytes a quiet destination saves up: a 50-parameter list (1.9 kB) still goes at once."""
DEFAULT_GCS_QUEUE_DATAGRAMS = 256
"""Datagrams that may wait per destination; more are dropped (and counted)."""


class Released(NamedTuple):
    """One datagram the pacer lets go: its bytes, where to, and the call that queued it."""

    data: bytes
    address: Address
    call: int


@dataclass
class PacerCounters:
    """What the pacer did (the core adds them to its own figures)."""

    queued: int = 0  # datagrams queued for a destination
    released: int = 0
    dropped: int = 0  # a full queue: not queued
    coalesced: int = 0  # the same reply was already waiting for that destination
    dropped_by_type: Counter = field(default_factory=Counter)  # message name -> dropped


class _Peer:
    """One destination: its bucket (bytes, may go negative after urgent traffic) and queue."""

    __slots__ = ("keys", "last_s", "queue", "tokens")

    def __init__(self, tokens: float, now_s: float):
        self.tokens = tokens
        self.last_s = now_s
        self.queue: deque[tuple[bytes, int, Hashable]] = deque()
        self.keys: Counter = Counter()


class Pacer:
    """Per-destination token buckets and bounded queues (see the module docstring).

    Parameters
    ----------
    rate_bytes_per_s : bytes per second each destination may receive (> 0).
    burst_bytes : bytes a destination's bucket holds at most (what a quiet link may send at
        once); also how far urgent traffic may overdraw it.
    queue_datagrams : datagrams that may wait per destination.
    """

    def __init__(self, rate_bytes_per_s: float = DEFAULT_GCS_RATE_BYTES_PER_S,
                 burst_bytes: float = DEFAULT_GCS_BURST_BYTES,
                 queue_datagrams: int = DEFAULT_GCS_QUEUE_DATAGRAMS):
        if not rate_bytes_per_s > 0.0:
            raise ValueError("the ground-station rate must be a positive number of bytes per second")
        if not burst_bytes > 0.0 or queue_datagrams < 1:
            raise ValueError("the burst must be positive and the queue hold at least one datagram")
        self.rate_bytes_per_s = float(rate_bytes_per_s)
        self.burst_bytes = float(burst_bytes)
        self.queue_datagrams = int(queue_datagrams)
        self.counters = PacerCounters()
        self._peers: dict[Address, _Peer] = {}
        self._turn = 0  # round-robin start, so that no destination always goes first

    # --- state ------------------------------------------------------------------------

    def pending(self, address: Address) -> int:
        """Datagrams waiting for ``address``."""
        peer = self._peers.get(address)
        return 0 if peer is None else len(peer.queue)

    @property
    def total_pending(self) -> int:
        return sum(len(p.queue) for p in self._peers.values())

    def full(self, address: Address) -> bool:
        return self.pending(address) >= self.queue_datagrams

    def waiting(self, address: Address, key: Hashable) -> bool:
        """True if a datagram with ``key`` is waiting for ``address``."""
        peer = self._peers.get(address)
        return peer is not None and peer.keys[key] > 0

    def next_release_s(self, now_s: float) -> float | None:
        """Wall time (s) by which :meth:`release` can send something (None: nothing waits)."""
        best: float | None = None
        for peer in self._peers.values():
            if not peer.queue:
                continue
            tokens = self._tokens(peer, now_s)
            at = now_s if tokens > 0.0 else now_s + (1e-9 - tokens) / self.rate_bytes_per_s
            best = at if best is None else min(best, at)
        return best

    # --- traffic ----------------------------------------------------------------------

    def charge(self, address: Address, size_bytes: int, now_s: float) -> None:
        """``size_bytes`` went to ``address`` outside the queue (urgent): take them from its
        bucket, which may go as far as ``-burst_bytes`` (bulk then waits for them)."""
        peer = self._peer(address, now_s)
        peer.tokens = max(-self.burst_bytes, self._tokens(peer, now_s) - size_bytes)
        peer.last_s = now_s

    def enqueue(self, address: Address, data: bytes, now_s: float, *, key: Hashable = None,
                name: str = "?", call: int = 0) -> bool:
        """Queue ``data`` for ``address``; False (counted under ``name``) if its queue is
        full. ``key`` identifies the reply for :meth:`waiting`; ``call`` is the caller's
        mark, handed back with the datagram by :meth:`release`."""
        peer = self._peer(address, now_s)
        if len(peer.queue) >= self.queue_datagrams:
            self.counters.dropped += 1
            self.counters.dropped_by_type[name] += 1
            return False
        peer.queue.append((data, call, key))
        if key is not None:
            peer.keys[key] += 1
        self.counters.queued += 1
        return True

    def release(self, now_s: float, limit: int | None = None) -> list[Released]:
        """What the buckets allow at ``now_s``, oldest first per destination, the
        destinations in turn; at most ``limit`` datagrams (None: no limit)."""
        out: list[Released] = []
        peers = [(a, p) for a, p in self._peers.items() if p.queue]
        if peers:
            for _, peer in peers:
                peer.tokens = self._tokens(peer, now_s)
                peer.last_s = now_s
            n = len(peers)
            start = self._turn % n
            self._turn += 1
            order = [(a, p) for a, p in peers[start:] + peers[:start] if p.tokens > 0.0]
            while order and (limit is None or len(out) < limit):
                still = []
                for address, peer in order:
                    if limit is not None and len(out) >= limit:
                        break
                    # A datagram goes while the bucket is positive (it may overdraw it by
                    # one datagram), so that one larger than the burst still goes.
                    data, call, key = peer.queue.popleft()
                    peer.tokens -= len(data)
                    if key is not None:
                        peer.keys[key] -= 1
                        if peer.keys[key] <= 0:
                            del peer.keys[key]
                    out.append(Released(data, address, call))
                    if peer.queue and peer.tokens > 0.0:
                        still.append((address, peer))
                order = still
            self.counters.released += len(out)
        self._forget_idle(now_s)
        return out

    def coalesced(self) -> None:
        """Count a reply not queued because the same one was waiting."""
        self.counters.coalesced += 1

    # --- inside -----------------------------------------------------------------------

    def _peer(self, address: Address, now_s: float) -> _Peer:
        peer = self._peers.get(address)
        if peer is None:
            peer = self._peers[address] = _Peer(self.burst_bytes, now_s)
        return peer

    def _tokens(self, peer: _Peer, now_s: float) -> float:
        elapsed = max(0.0, now_s - peer.last_s)
        return min(self.burst_bytes, peer.tokens + elapsed * self.rate_bytes_per_s)

    def _forget_idle(self, now_s: float) -> None:
        """Drop destinations with nothing waiting and a full bucket: a fresh one is the
        same, so addresses that came and went take no memory."""
        if len(self._peers) < 8:
            return
        for address in [a for a, p in self._peers.items()
                        if not p.queue and self._tokens(p, now_s) >= self.burst_bytes]:
            del self._peers[address]


class ListCursor:
    """The one parameter list in progress: which index goes next and how many are left.

    A request while the list runs joins it (see the module docstring): ``remaining`` is set
    back to a whole list, counted from where the list is, so every index goes out once more
    after the latest request.

    Attributes
    ----------
    requests, joined : requests taken, and those that joined a list already running.
    lists : lists begun from idle.
    """

    def __init__(self) -> None:
        self.count = 0
        self.next_index = 0
        self.remaining = 0
        self.requests = 0
        self.joined = 0
        self.lists = 0

    @property
    def active(self) -> bool:
        return self.remaining > 0

    def request(self, count: int) -> bool:
        """A PARAM_REQUEST_LIST for ``count`` parameters; True if it joined a running list."""
        self.requests += 1
        if count <= 0:
            return False
        joined = self.active and count == self.count
        if joined:
            self.joined += 1
        else:
            self.lists += 1
            self.next_index = 0
        self.count = count
        self.remaining = count
        return joined

    def take(self, n: int) -> list[int]:
        """The next (at most ``n``) indices to send, in order, wrapping round."""
        out: list[int] = []
        while self.remaining > 0 and len(out) < n:
            out.append(self.next_index)
            self.next_index = (self.next_index + 1) % self.count
            self.remaining -= 1
        return out
