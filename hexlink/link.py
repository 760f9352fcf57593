"""MAVLink over UDP: the only module in ``hexlink`` that owns sockets (docs/architecture.md).

A :class:`UdpEndpoint` is one bound UDP socket speaking MAVLink 2 as system 1, component 1
(docs/mavlink.md#identity-and-transport). Both links use it:

* the **plant link**: the companion binds an ephemeral port and talks to the plant's
  address (the plant, ``sim/plant.py``, binds its well-known port with the same class);
* the **GCS link**: the companion binds ``127.0.0.1:14580``, remembers every peer (the
  address each system/component last wrote from), answers all of them and also pushes to
  ``127.0.0.1:14550`` so QGroundControl finds the vehicle.

Each datagram is framed and decoded on its own (:func:`split_packets`, then one reused
pymavlink ``MAVLink`` object's ``decode``), so garbage, a truncated frame or a bad CRC costs
that packet only and never leaves a parser out of step for the next datagram. Packets whose
id the caller does not ask for are CRC-checked but not decoded (decoding builds a Python
object per field: it is the costly half at 250 Hz).

Signing (docs/mavlink.md#signing): with ``signing_key`` every packet sent is signed, the
precompiled :meth:`UdpEndpoint.pack_fast` too (the plant link); received packets are still
delivered when unsigned or wrongly signed, with ``msg._signed`` and :attr:`Packet.signed`
False, so that the vehicle (which knows which messages change anything) or the plant
decides what to refuse. Pass ``accept_unsigned`` to refuse at the link instead. Timestamps
follow :mod:`hexlink.signing`'s rules (our stamps from the wall clock, a received timestamp
more than a minute ahead of it refused and reported through
:meth:`UdpEndpoint.pop_signing_events`).
"""

from __future__ import annotations

import errno
import select
import socket
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import TYPE_CHECKING

from fastcrc import crc16

from hexlink.errors import HexlinkError
from hexlink.signing import SigningState, SuspectTimestamp, setup_signing
from hexlink.wire import (
    LinkMAVLink,
    MessageLayout,
    Packet,
    crc_extra_bytes,
    crc_ok,
    frame_size,
    mavlink,
    packet_header,
    resigned,
)

if TYPE_CHECKING:  # annotations only (typing.Self is 3.11+)
    from typing_extensions import Self

__all__ = [
    "DEFAULT_HOST",
    "GCS_PORT",
    "PLANT_PORT",
    "QGC_PORT",
    "EndpointCounters",
    "LinkError",
    "MessageLayout",
    "Packet",
    "Poller",
    "UdpEndpoint",
    "frame_size",
    "free_udp_port",
    "mavlink",
    "parse_address",
    "resigned",
    "resolve_ipv4",
    "wait_readable",
]

DEFAULT_HOST = "127.0.0.1"
PLANT_PORT = 4560  # PX4's simulator port
GCS_PORT = 14580
QGC_PORT = 14550  # QGroundControl listens here by default

Address = tuple[str, int]

_MAX_DATAGRAM = 65535
_KNOWN_IDS = frozenset(mavlink.mavlink_map)  # the dialect's message ids
# MAVLink framing, as hexlink.wire reads it (UdpEndpoint.parse writes it out).
_V1, _V2 = 0xFE, 0xFD
_V1_OVERHEAD, _V2_OVERHEAD = 8, 12
_SIGNATURE_LEN = 13
_IFLAG_SIGNED = 0x01
_EXTRA_BYTES = crc_extra_bytes()
_mcrf4xx = crc16.mcrf4xx


@dataclass
class EndpointCounters:
    """What an endpoint saw and sent; tests and stats lines read these."""

    datagrams_in: int = 0
    packets_in: int = 0
    bad_packets: int = 0  # garbage bytes, truncated frames, bad CRC, refused signatures
    unknown_packets: int = 0  # message ids the dialect does not know
    datagrams_out: int = 0
    send_errors: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class LinkError(HexlinkError):
    """An address that does not parse, or a port that cannot be bound (one sentence)."""


def parse_address(text: str, default_host: str = DEFAULT_HOST) -> Address:
    """``HOST:PORT`` or ``PORT`` as an address; raises :class:`LinkError` in one sentence."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = default_host, text
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not 0 <= number <= 65535:
        raise LinkError(f"{text!r} is not an address: expected HOST:PORT with a port 0-65535")
    return (host or default_host, number)


def resolve_ipv4(host: str, port: int) -> Address:
    """``(numeric IPv4 address, port)`` of ``host`` (a name or an address), as datagrams'
    source addresses carry it; :class:`LinkError` in one sentence if it does not resolve."""
    try:
        found = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError):
        raise LinkError(f"{host!r} is not an IPv4 address or a known host name") from None
    return str(found[0][4][0]), port


def free_udp_port(host: str = DEFAULT_HOST) -> int:
    """A UDP port on ``host`` that was free a moment ago (for tools that must name a port
    before the program that binds it starts; a race is possible, as with any such port)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def wait_readable(fileno: int, timeout_s: float) -> bool:
    """True once ``fileno`` (a socket or a pipe) has data to read, False after ``timeout_s``."""
    ready, _, _ = select.select([fileno], [], [], max(0.0, timeout_s))
    return bool(ready)


class Poller:
    """Waits on several endpoints at once (one poll object, built once): the companion's loop
    over its plant and ground-station links."""

    def __init__(self, endpoints: Collection[UdpEndpoint]):
        self._poll = select.poll()
        self._by_fd = {endpoint.fileno(): endpoint for endpoint in endpoints}
        for fd in self._by_fd:
            self._poll.register(fd, select.POLLIN)

    def wait(self, timeout_s: float) -> list[UdpEndpoint]:
        """The endpoints with datagrams waiting, after at most ``timeout_s``."""
        return [self._by_fd[fd] for fd, _ in self._poll.poll(max(0.0, timeout_s) * 1000.0)]


class UdpEndpoint:
    """A bound UDP socket that sends and receives MAVLink 2 packets.

    Parameters
    ----------
    bind : (host, port) to listen on; port 0 takes a free one (see :attr:`address`).
    src_system, src_component : the identity of what this endpoint sends.
    signing_key : 32-byte MAVLink 2 signing key, or None for no signing.
    accept_unsigned : with a key, ``accept_unsigned(msgid) -> bool`` for packets without a
        good signature; None delivers them marked ``msg._signed = False``.
    push_to : addresses :meth:`broadcast` always sends to besides the known peers.
    decode_ids : message ids to decode (None: all); others arrive with ``msg`` None.

    Raises
    ------
    LinkError
        The port is in use or the address cannot be bound (one sentence naming it).
    """

    def __init__(
        self,
        bind: Address = (DEFAULT_HOST, 0),
        *,
        src_system: int = 1,
        src_component: int = 1,
        signing_key: bytes | None = None,
        accept_unsigned: Callable[[int], bool] | None = None,
        push_to: Collection[Address] = (),
        decode_ids: Collection[int] | None = None,
    ):
        self.counters = EndpointCounters()
        self.peers: dict[tuple[int, int], Address] = {}
        self.push_to = tuple(push_to)
        self.decode_ids = None if decode_ids is None else frozenset(decode_ids)
        self.mav = LinkMAVLink(None, srcSystem=src_system, srcComponent=src_component)
        if signing_key is not None:
            self._setup_signing(signing_key, accept_unsigned)
        self._sock = _bound_socket(bind)
        self.address: Address = self._sock.getsockname()[:2]
        self._poller = select.poll()
        self._poller.register(self._sock.fileno(), select.POLLIN)

    def _setup_signing(self, key: bytes, accept_unsigned: Callable[[int], bool] | None) -> None:
        # hexlink.signing's rules: the signature before the stream timestamp, a timestamp
        # more than a minute ahead of our wall clock refused and reported, and what we send
        # stamped from the wall clock and newer than anything we accepted.
        setup_signing(self.mav, key, unix_time_s=time.time(), clock=time.time)
        if accept_unsigned is not None:
            self.mav.signing.allow_unsigned_callback = lambda mav, msgid: bool(accept_unsigned(msgid))

    def pop_signing_events(self) -> list[SuspectTimestamp]:
        """What signing refused that someone should hear of, since the last call: one
        :class:`~hexlink.signing.SuspectTimestamp` for the first correctly signed packet of
        a stream dated more than a minute ahead of our clock (a ground station with a wrong
        clock). The runner says each one (STATUSTEXT and its log); empty without signing."""
        signing = self.mav.signing
        return signing.pop_events() if isinstance(signing, SigningState) else []

    # --- life cycle ---------------------------------------------------------------------

    def fileno(self) -> int:
        return self._sock.fileno()

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- sending ------------------------------------------------------------------------

    def pack(self, msg) -> bytes:
        """The wire bytes of ``msg`` with this endpoint's identity and next sequence number."""
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return data

    def pack_fast(self, layout: MessageLayout, *values) -> bytes:
        """:meth:`pack` through a precompiled :class:`MessageLayout` (signed with a key)."""
        mav = self.mav
        signing = mav.signing if mav.signing.sign_outgoing else None
        data = layout.pack(mav.seq, mav.srcSystem, mav.srcComponent, *values, signing=signing)
        mav.seq = (mav.seq + 1) & 0xFF
        return data

    def send_bytes(self, data: bytes, address: Address) -> bool:
        """Send one datagram; False (counted) if the OS refused it (no peer is not an error)."""
        try:
            self._sock.sendto(data, address)
        except OSError:
            self.counters.send_errors += 1
            return False
        self.counters.datagrams_out += 1
        return True

    def send(self, msg, address: Address) -> bytes:
        """Pack and send ``msg`` to ``address``; returns the bytes sent (for logs)."""
        data = self.pack(msg)
        self.send_bytes(data, address)
        return data

    def broadcast_addresses(self) -> list[Address]:
        """Every known peer's address once, then the push addresses."""
        seen: list[Address] = []
        for address in (*self.peers.values(), *self.push_to):
            if address not in seen:
                seen.append(address)
        return seen

    def broadcast(self, msg) -> bytes:
        """Pack ``msg`` once and send it to every peer and push address."""
        data = self.pack(msg)
        for address in self.broadcast_addresses():
            self.send_bytes(data, address)
        return data

    # --- receiving ----------------------------------------------------------------------

    def wait(self, timeout_s: float) -> bool:
        """True once a datagram is waiting; False after ``timeout_s`` (>= 0) without one."""
        return bool(self._poller.poll(max(0.0, timeout_s) * 1000.0))

    def receive_nowait(self) -> tuple[list[Packet], Address] | None:
        """The packets of the next waiting datagram and its source, or None if none waits."""
        try:
            data, address = self._sock.recvfrom(_MAX_DATAGRAM)
        except (BlockingIOError, InterruptedError):
            return None
        except ConnectionRefusedError:
            return [], ("", 0)  # an ICMP error for an earlier send: nothing to read
        return self.parse(data, address[:2]), address[:2]

    def receive_bytes_nowait(self) -> tuple[bytes, Address] | None:
        """The next waiting datagram, unparsed, and its source, or None if none waits.

        For loops that look at the source before spending anything on the bytes (the
        plant drops strangers' datagrams unparsed); hand the bytes to :meth:`parse`, which
        counts them. An ICMP error for an earlier send is skipped, not returned.
        """
        for _ in range(2):
            try:
                data, address = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return None
            except ConnectionRefusedError:
                continue
            return data, address[:2]
        return None

    def receive_datagram(self, timeout_s: float) -> tuple[bytes, Address] | None:
        """The next datagram, unparsed, and its source within ``timeout_s``, or None.

        For clients that keep their own parser state (hexlink.gcs_client's signing streams).
        """
        for _ in range(2):
            try:
                data, address = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                # Nothing waiting (or only an ICMP error for an earlier send): wait once.
                if not self.wait(timeout_s):
                    return None
                timeout_s = 0.0
                continue
            self.counters.datagrams_in += 1
            return data, address[:2]
        return None

    def receive(self, timeout_s: float) -> tuple[list[Packet], Address] | None:
        """Wait up to ``timeout_s`` for a datagram; its packets and source, or None."""
        got = self.receive_nowait()
        if got is None and self.wait(timeout_s):
            got = self.receive_nowait()
        return got

    def parse(self, data: bytes, address: Address) -> list[Packet]:
        """The valid packets of one datagram (counted; peers remembered).

        A frame that fails its CRC may be garbage that happens to hold a magic byte, so the
        search goes on from the byte after its start: a real packet behind it is still found.
        Each stretch of bytes that yields nothing counts as one bad packet.

        The framing (:func:`hexlink.wire.frame_size`, :func:`~hexlink.wire.packet_header`)
        and, for packets that are only CRC-checked, the check (:func:`~hexlink.wire.crc_ok`)
        are written out here: this runs for every datagram of both links, 250 times a
        second on the plant link, where the calls cost more than the work.
        """
        counters = self.counters
        counters.datagrams_in += 1
        packets: list[Packet] = []
        peers = self.peers
        decode_ids = self.decode_ids
        # Only CRC-checked (not decoded) when not asked for and the link is unsigned.
        check_only = decode_ids is not None and self.mav.signing.secret_key is None
        i, n = 0, len(data)
        in_garbage = False
        while i < n:
            magic = data[i]
            if magic == _V2 and i + 3 <= n and not data[i + 2] & ~_IFLAG_SIGNED:
                size = _V2_OVERHEAD + data[i + 1] + (_SIGNATURE_LEN if data[i + 2] & _IFLAG_SIGNED else 0)
            elif magic == _V1 and i + 2 <= n:
                size = _V1_OVERHEAD + data[i + 1]
            else:
                size = 0
            if size and i + size <= n:
                raw = data[i:i + size]
                if magic == _V2:
                    msgid, sysid, compid = raw[7] | raw[8] << 8 | raw[9] << 16, raw[5], raw[6]
                    end = size - 2 - (_SIGNATURE_LEN if raw[2] & _IFLAG_SIGNED else 0)
                else:
                    msgid, sysid, compid, end = raw[5], raw[3], raw[4], size - 2
                packet: Packet | None
                if msgid not in _KNOWN_IDS:
                    counters.unknown_packets += 1
                    packet = None
                elif check_only and msgid not in decode_ids:  # type: ignore[operator]
                    extra = _EXTRA_BYTES.get(msgid)
                    packet = (Packet(msgid, sysid, compid, raw, None)
                              if extra is not None and _mcrf4xx(extra, _mcrf4xx(raw[1:end])) == raw[end] | raw[end + 1] << 8
                              else None)
                else:
                    packet = self._decoded(raw, msgid, sysid, compid)
                if packet is not None:
                    packets.append(packet)
                    peers[(sysid, compid)] = address
                    i += size
                    in_garbage = False
                    continue
            if not in_garbage:
                counters.bad_packets += 1
                in_garbage = True
            i += 1
        counters.packets_in += len(packets)
        return packets

    def _packet(self, raw: bytes) -> Packet | None:
        """The packet, or None if it fails its CRC or signature or has an id the dialect does
        not know (its CRC cannot be checked, so it may as well be garbage: the search goes on
        inside it). :meth:`parse` does the same inline."""
        msgid, sysid, compid, trailer = packet_header(raw)
        if msgid not in _KNOWN_IDS:
            self.counters.unknown_packets += 1
            return None
        wanted = self.decode_ids is None or msgid in self.decode_ids
        signed_link = self.mav.signing.secret_key is not None
        if not wanted and not signed_link:
            if not crc_ok(raw, msgid, trailer):
                return None
            return Packet(msgid, sysid, compid, raw, None)
        return self._decoded(raw, msgid, sysid, compid)

    def _decoded(self, raw: bytes, msgid: int, sysid: int, compid: int) -> Packet | None:
        """The packet decoded by pymavlink (its CRC and, on a signed link, its signature
        checked there), ``msg`` None unless its id was asked for; None if it fails."""
        try:
            msg = self.mav.decode(bytearray(raw))
        except Exception:  # noqa: BLE001 - pymavlink raises MAVError and, on odd payloads, more
            return None
        wanted = self.decode_ids is None or msgid in self.decode_ids
        return Packet(msgid, sysid, compid, raw, msg if wanted else None, bool(getattr(msg, "_signed", False)))


def _bound_socket(bind: Address) -> socket.socket:
    host, port = bind
    if not 0 <= port <= 65535:  # socket.bind would raise OverflowError, not OSError
        raise LinkError(f"cannot listen on UDP {host}:{port}: a port is 0-65535")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        # No SO_REUSEADDR: on UDP it would let two programs share the port silently.
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise LinkError(f"UDP port {port} on {host} is already in use by another program") from None
        reason = exc.strerror or str(exc)
        raise LinkError(f"cannot listen on UDP {host}:{port}: {reason}") from None
    sock.setblocking(False)
    return sock
