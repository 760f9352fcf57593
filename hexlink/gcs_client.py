"""A small MAVLink ground-station client for the ``hexlink`` command-line tools.

:class:`GcsClient` is one UDP endpoint (like pymavlink's ``udpout:``: it sends to the vehicle's
address from an ephemeral port and the vehicle answers that port) and a pymavlink packer and
parser, as system 255, component 190 (QGroundControl's ids). Each datagram is parsed on
its own, so a bad packet never leaves the parser out of step.

Retries follow MAVSDK's: a command is sent up to four times 0.5 s apart (``confirmation``
0..3) until its COMMAND_ACK comes; a mission upload resends MISSION_COUNT every 0.5 s
(five times) until the first request comes, then follows the vehicle's requests, which
the vehicle itself repeats; a download repeats each request every 0.5 s, five times.
When the vehicle stays silent the operation ends in :class:`GcsTimeout`, a
:class:`~hexlink.errors.UserError` whose message is one sentence.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.errors import UserError
from hexlink.link import DEFAULT_HOST, UdpEndpoint
from hexlink.mission.item_messages import item_from_message, item_to_message
from hexlink.mission.items import MissionItem
from hexlink.signing import SigningMAVLink, new_mavlink

__all__ = [
    "DEFAULT_VEHICLE",
    "GcsClient",
    "GcsError",
    "GcsTimeout",
    "parse_address",
    "result_name",
]

DEFAULT_VEHICLE = ("127.0.0.1", 14580)
_COMMAND_TIMEOUT_S = 0.5
_COMMAND_ATTEMPTS = 4  # the first send and three retries
_TRANSFER_TIMEOUT_S = 0.5
_TRANSFER_ATTEMPTS = 5
_UPLOAD_STEP_S = 3.0  # the vehicle re-requests an item every second
_REASON_WAIT_S = 0.3  # a refusal's STATUSTEXT follows its COMMAND_ACK

# INT frames back to their float twins, for files (which carry degrees as floats).
_FILE_FRAME = {5: 0, 6: 3, 11: 10}


class GcsError(UserError):
    """The vehicle answered, but not with what was asked for (one sentence)."""


class GcsTimeout(GcsError):
    """The vehicle did not answer in time (one sentence)."""


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` as ``(host, port)``; :class:`UserError` with one sentence if malformed."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UserError(f"{text!r} is not an address of the form HOST:PORT")
    return host, int(port)


def result_name(result: int, enum: str = "MAV_RESULT") -> str:
    """The name of a MAV_RESULT (or another enum's) value, for messages."""
    entry = mavlink2.enums.get(enum, {}).get(result)
    return entry.name if entry is not None else f"{enum} {result}"


class GcsClient:
    """A ground station talking to one vehicle over UDP.

    Parameters
    ----------
    address : (host, port)
        Where the vehicle's GCS link listens.
    system_id, component_id : int
        Ours.
    target : (system, component)
        The vehicle's.
    signing_key : bytes, optional
        32-byte MAVLink 2 signing key: everything sent is signed.
    clock : callable
        Seconds, monotonic (injectable for tests).

    Attributes
    ----------
    statustexts : list of str
        Every STATUSTEXT the vehicle sent, oldest first.
    """

    def __init__(
        self,
        address: tuple[str, int] = DEFAULT_VEHICLE,
        *,
        system_id: int = 255,
        component_id: int = 190,
        target: tuple[int, int] = (1, 1),
        signing_key: bytes | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.address = address
        self.target = target
        self.statustexts: list[str] = []
        self._clock = clock
        self._mav = new_mavlink(system_id, component_id, signing_key, unix_time_s=time.time())
        self._pending: deque = deque()
        self._heard = False  # a HEARTBEAT came: the vehicle is there
        # The socket is the link layer's (hexlink.link owns every socket of the companion
        # side); the client keeps its own packer and parser for its signing state. A vehicle
        # on this machine is reached from 127.0.0.1, any other from every interface.
        local = address[0] in ("127.0.0.1", "localhost") or address[0].startswith("127.")
        self._link = UdpEndpoint((DEFAULT_HOST if local else "0.0.0.0", 0))

    @property
    def where(self) -> str:
        return f"{self.address[0]}:{self.address[1]}"

    def close(self) -> None:
        self._link.close()

    def __enter__(self) -> GcsClient:  # noqa: PYI034 - typing.Self needs Python 3.11
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- wire ----------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        """Pack ``msg`` with our ids (signed if a key was given) and send it."""
        data = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        if not self._link.send_bytes(data, self.address):
            # Refused by the OS (no route, bad address): no answer will come.
            raise UserError(f"cannot send to {self.where}")

    def _decode(self, data: bytes) -> list:
        parser = SigningMAVLink(None)
        parser.signing = self._mav.signing  # one signing state: stream timestamps persist
        parser.robust_parsing = True  # bad bytes become BAD_DATA, not an exception
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink raises odd things on odd payloads
            return []
        return [m for m in msgs if m.get_type() != "BAD_DATA"]

    def _receive(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for one datagram and queue the vehicle's messages."""
        got = self._link.receive_datagram(max(timeout_s, 1e-3))
        if got is None:
            return
        for msg in self._decode(got[0]):
            if msg.get_srcSystem() != self.target[0]:
                continue
            if msg.get_type() == "STATUSTEXT":
                self.statustexts.append(str(msg.text))
            self._pending.append(msg)

    def receive(self, match: Callable[[Any], bool], timeout_s: float) -> Any:
        """The first queued or arriving message for which ``match`` is true, or None.

        Messages that do not match are dropped (telemetry streams past all the time).
        """
        deadline = self._clock() + timeout_s
        while True:
            while self._pending:
                msg = self._pending.popleft()
                if match(msg):
                    return msg
            left = deadline - self._clock()
            if left <= 0.0:
                return None
            self._receive(left)

    def _for_us(self, msg: Any) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self._mav.srcSystem) and component in (0, self._mav.srcComponent)

    def _timeout(self, what: str, seconds: float) -> GcsTimeout:
        if self._heard:
            # It talks but does not answer: most likely it drops our unsigned messages
            # (it says so in a STATUSTEXT, at most every few seconds).
            dropped = any(t.startswith("Unsigned ") and t.endswith(" dropped")
                          for t in self.statustexts)
            if dropped or self._mav.signing.secret_key is None:
                return GcsTimeout(
                    f"the vehicle at {self.where} did not answer {what} within {seconds:.1f} s"
                    + ("; it requires signed messages (give --signing-key FILE)" if dropped
                       else " (does it require signed messages? see --signing-key)"))
            return GcsTimeout(f"the vehicle at {self.where} did not answer {what} within "
                              f"{seconds:.1f} s (is the signing key the vehicle's?)")
        return GcsTimeout(f"no answer from the vehicle at {self.where} to {what} within "
                          f"{seconds:.1f} s (is the companion running, and is --to right?)")

    # -- connection ----------------------------------------------------------------------

    def heartbeat(self) -> None:
        """Send a GCS HEARTBEAT (the vehicle learns our address from it)."""
        self.send(mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
            mavlink2.MAV_STATE_ACTIVE, 3))

    def connect(self, timeout_s: float = 5.0) -> Any:
        """Say hello until the vehicle's HEARTBEAT comes; returns it."""
        deadline = self._clock() + timeout_s

        def vehicle_heartbeat(msg: Any) -> bool:
            return (msg.get_type() == "HEARTBEAT" and msg.type != mavlink2.MAV_TYPE_GCS
                    and msg.get_srcComponent() == self.target[1])

        while True:
            self.heartbeat()
            # Ask for a HEARTBEAT at once rather than waiting up to a second for the 1 Hz
            # one; a vehicle that does not serve REQUEST_MESSAGE still sends the usual one.
            self.send(mavlink2.MAVLink_command_long_message(
                *self.target, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                mavlink2.MAVLINK_MSG_ID_HEARTBEAT, 0, 0, 0, 0, 0, 0))
            left = deadline - self._clock()
            msg = self.receive(vehicle_heartbeat, min(1.0, max(left, 0.0)))
            if msg is not None:
                self._heard = True
                return msg
            if self._clock() >= deadline:
                raise self._timeout("a HEARTBEAT", timeout_s)

    # -- commands ------------------------------------------------------------------------

    def command(self, command: int, params: Sequence[float] = ()) -> tuple[int, str | None]:
        """Send COMMAND_LONG until its ACK comes; returns (MAV_RESULT, the vehicle's
        STATUSTEXT that came with a refusal, or None)."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        first_text = len(self.statustexts)

        def ack(msg: Any) -> bool:
            return msg.get_type() == "COMMAND_ACK" and msg.command == command and self._for_us(msg)

        for attempt in range(_COMMAND_ATTEMPTS):
            self.send(mavlink2.MAVLink_command_long_message(
                *self.target, command, attempt, *p))
            reply = self.receive(ack, _COMMAND_TIMEOUT_S)
            while reply is not None and reply.result == mavlink2.MAV_RESULT_IN_PROGRESS:
                reply = self.receive(ack, 5.0)
            if reply is not None:
                reason = None
                if reply.result != mavlink2.MAV_RESULT_ACCEPTED:
                    self.receive(lambda m: m.get_type() == "STATUSTEXT", _REASON_WAIT_S)
                    texts = self.statustexts[first_text:]
                    reason = texts[-1] if texts else None
                return reply.result, reason
        name = mavlink2.enums["MAV_CMD"][command].name if command in mavlink2.enums["MAV_CMD"] \
            else f"command {command}"
        raise self._timeout(name, _COMMAND_TIMEOUT_S * _COMMAND_ATTEMPTS)

    def set_mode(self, sub_mode: int) -> tuple[int, str | None]:
        """DO_SET_MODE to PX4's AUTO.<sub_mode> (MAVSDK's way)."""
        return self.command(mavlink2.MAV_CMD_DO_SET_MODE, (
            mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, sub_mode))

    def home(self, timeout_s: float = 2.0) -> tuple[float, float, float]:
        """The vehicle's HOME_POSITION as (lat_deg, lon_deg, alt_amsl_m)."""
        result, _ = self.command(mavlink2.MAV_CMD_REQUEST_MESSAGE,
                                 (mavlink2.MAVLINK_MSG_ID_HOME_POSITION,))
        msg = self.receive(lambda m: m.get_type() == "HOME_POSITION", timeout_s)
        if msg is None:
            raise GcsError(f"the vehicle at {self.where} sent no HOME_POSITION "
                           f"(REQUEST_MESSAGE answered {result_name(result)})")
        return msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3

    # -- missions ------------------------------------------------------------------------

    def _mission_ack(self, msg: Any) -> bool:
        return (msg.get_type() == "MISSION_ACK" and self._for_us(msg)
                and getattr(msg, "mission_type", 0) == 0)

    def upload_mission(
        self,
        items: Sequence[MissionItem],
        progress: Callable[[int, int], None] | None = None,
    ) -> None:
        """Upload ``items`` (MISSION_ITEM_INT); ``progress(sent, total)`` after each item.

        Raises :class:`GcsError` with the vehicle's MAV_MISSION_RESULT if it refuses.
        """
        count = len(items)
        first_text = len(self.statustexts)

        def answer(msg: Any) -> bool:
            kind = msg.get_type()
            return (self._for_us(msg) and getattr(msg, "mission_type", 0) == 0
                    and kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))

        reply = None
        for _ in range(_TRANSFER_ATTEMPTS):
            self.send(mavlink2.MAVLink_mission_count_message(*self.target, count, 0))
            reply = self.receive(answer, _TRANSFER_TIMEOUT_S)
            if reply is not None:
                break
        if reply is None:
            raise self._timeout("MISSION_COUNT", _TRANSFER_TIMEOUT_S * _TRANSFER_ATTEMPTS)
        sent: set[int] = set()
        while reply.get_type() != "MISSION_ACK":
            seq = reply.seq
            if 0 <= seq < count:
                self.send(item_to_message(items[seq], seq, target=self.target,
                                          as_int=reply.get_type() == "MISSION_REQUEST_INT"))
                if seq not in sent:
                    sent.add(seq)
                    if progress is not None:
                        progress(len(sent), count)
            reply = self.receive(answer, _UPLOAD_STEP_S)
            if reply is None:
                raise self._timeout(f"mission item {seq}", _UPLOAD_STEP_S)
        if reply.type != mavlink2.MAV_MISSION_ACCEPTED:
            self.receive(lambda m: m.get_type() == "STATUSTEXT", _REASON_WAIT_S)
            texts = self.statustexts[first_text:]
            detail = f": {texts[-1]}" if texts else ""
            raise GcsError(f"the vehicle refused the mission "
                           f"({result_name(reply.type, 'MAV_MISSION_RESULT')}){detail}")

    def download_mission(self) -> tuple[MissionItem, ...]:
        """The vehicle's mission, items in their file frames (6 -> 3, 5 -> 0, 11 -> 10)."""

        def count_reply(msg: Any) -> bool:
            return (msg.get_type() == "MISSION_COUNT" and self._for_us(msg)
                    and getattr(msg, "mission_type", 0) == 0)

        reply = self._ask(mavlink2.MAVLink_mission_request_list_message(*self.target, 0),
                          count_reply, "MISSION_REQUEST_LIST")
        items = []
        for seq in range(reply.count):
            def item_reply(msg: Any, seq: int = seq) -> bool:
                return (msg.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM")
                        and self._for_us(msg) and msg.seq == seq
                        and getattr(msg, "mission_type", 0) == 0)

            msg = self._ask(mavlink2.MAVLink_mission_request_int_message(*self.target, seq, 0),
                            item_reply, f"the request for mission item {seq}")
            item = item_from_message(msg)
            items.append(_file_frame(item))
        self.send(mavlink2.MAVLink_mission_ack_message(
            *self.target, mavlink2.MAV_MISSION_ACCEPTED, 0))
        return tuple(items)

    def clear_mission(self) -> None:
        """MISSION_CLEAR_ALL, until its ACK."""
        reply = self._ask(mavlink2.MAVLink_mission_clear_all_message(*self.target, 0),
                          self._mission_ack, "MISSION_CLEAR_ALL")
        if reply.type != mavlink2.MAV_MISSION_ACCEPTED:
            raise GcsError("the vehicle refused to clear its mission "
                           f"({result_name(reply.type, 'MAV_MISSION_RESULT')})")

    def _ask(self, msg: Any, match: Callable[[Any], bool], what: str) -> Any:
        for _ in range(_TRANSFER_ATTEMPTS):
            self.send(msg)
            reply = self.receive(match, _TRANSFER_TIMEOUT_S)
            if reply is not None:
                return reply
        raise self._timeout(what, _TRANSFER_TIMEOUT_S * _TRANSFER_ATTEMPTS)


def _file_frame(item: MissionItem) -> MissionItem:
    frame = _FILE_FRAME.get(item.frame)
    if frame is None:
        return item
    return MissionItem(item.command, frame, item.x, item.y, item.z, item.param1, item.param2,
                       item.param3, item.param4, item.autocontinue)
