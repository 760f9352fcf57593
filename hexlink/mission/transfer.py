"""The vehicle side of the MAVLink mission protocol, sans-IO (after h11: docs/architecture.md#style).

:class:`MissionTransfer` takes received pymavlink messages and the time, and returns the
replies to send; it never touches a socket or a clock. ``handle(msg, now_s)`` answers one
message, ``tick(now_s)`` repeats unanswered item requests and ends abandoned uploads. What
the vehicle layer must act on is appended to :attr:`MissionTransfer.events` as a small typed
event (:class:`MissionCommitted`, :class:`MissionCleared`, :class:`CurrentRequested`,
:class:`UploadFailed`; h11's habit) and drained with ``pop_events()``. The vehicle's own
progress through the mission moves the current item with :meth:`MissionTransfer.set_current`,
which raises no event.

What ground stations need from this (docs/mavlink.md#mission-protocol):

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT for 0..N-1 -> MISSION_ACK ACCEPTED. Items
  come as MISSION_ITEM_INT (x/y scaled by 1e7 in global frames, 1e4 in local frames) or as
  legacy MISSION_ITEM (float). Each item is validated as it arrives
  (:func:`~hexlink.mission.validate.validate_item`); the whole mission, once the last item
  is in, by the ``feasibility`` callable the vehicle gives (its home and parameters are
  the vehicle's business, not the transfer's). The committed mission changes only at the
  final ACCEPTED.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then any MISSION_REQUEST_INT or
  MISSION_REQUEST is served on its own, in any order; no closing ACK is awaited.
- Each mission_type is stored on its own: the mission (0), the geofence (1, the
  MAV_CMD_NAV_FENCE_* items) and the rally points (2, MAV_CMD_NAV_RALLY_POINT), each
  uploaded, downloaded and cleared by the same exchanges with its ``mission_type``; a fence
  or rally upload checks its items with :func:`~hexlink.mission.fence_items.validate_area_items`
  and, like the mission, replaces the list in use only at its final ACCEPTED
  (:class:`AreaCommitted`).

Every reply that has a target is addressed to the system/component that sent the message
it answers, so several ground stations can talk to the vehicle at once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.mission.fence_items import validate_area_items
from hexlink.mission.item_messages import (
    MISSION_TYPE_ALL,
    MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    item_from_message,
    item_to_message,
)
from hexlink.mission.items import MissionError, MissionItem
from hexlink.mission.transfer_events import (
    AreaCommitted,
    CurrentRequested,
    Event,
    MissionCleared,
    MissionCommitted,
    UploadFailed,
)
from hexlink.mission.validate import ItemProblem, validate_item

__all__ = [
    "MISSION_TYPE_ALL",
    "MISSION_TYPE_FENCE",
    "MISSION_TYPE_MISSION",
    "MISSION_TYPE_RALLY",
    "AreaCommitted",
    "CurrentRequested",
    "Event",
    "Feasibility",
    "MissionCleared",
    "MissionCommitted",
    "MissionTransfer",
    "UploadFailed",
]


# The lists stored besides the mission (MAVProxy asks for both on connect).
_AREA_TYPES = frozenset({MISSION_TYPE_FENCE, MISSION_TYPE_RALLY})
_TYPE_NAMES = {MISSION_TYPE_MISSION: "mission", MISSION_TYPE_FENCE: "geofence",
               MISSION_TYPE_RALLY: "rally point"}


Feasibility = Callable[[Sequence[MissionItem]], ItemProblem | None]
"""Whether a whole mission can be flown: None, or why not (:class:`ItemProblem`)."""

class _Peer(NamedTuple):
    """A ground station, as the system/component ids of the messages it sends."""

    system: int
    component: int

    def __str__(self) -> str:
        return f"{self.system}/{self.component}"


@dataclass
class _Upload:
    """An upload in progress: who sends it, what arrived so far, and the retry clock."""

    peer: _Peer
    count: int
    mission_type: int
    deadline_s: float
    items: list[MissionItem] = field(default_factory=list)
    retries: int = 0

    @property
    def expected_seq(self) -> int:
        return len(self.items)


def _mission_type(msg: mavlink2.MAVLink_message) -> int:
    # An extension field: a MAVLink 1 sender leaves it out, which means the mission.
    return getattr(msg, "mission_type", MISSION_TYPE_MISSION)


class MissionTransfer:
    """The vehicle's mission store and its MAVLink transfer state machine.

    Parameters
    ----------
    capacity : int
        Most items a mission may have; a larger MISSION_COUNT is answered NO_SPACE.
    system_id, component_id : int
        Ours: messages addressed to another system or component are ignored.
    retry_s : float
        Seconds before an unanswered MISSION_REQUEST_INT is sent again.
    max_retries : int
        Repeats of one request before the upload is given up: with the defaults a request
        goes out at t, t+1, ..., t+5 s and the upload ends with OPERATION_CANCELLED at t+6 s.
    feasibility : callable, optional
        ``feasibility(items) -> ItemProblem | None``, asked about every complete mission
        before it is committed (an upload's last item, :meth:`replace_mission`): a problem
        refuses it with the problem's result code and sentence, and the committed mission
        stays. None commits every mission whose items are valid.

    Attributes
    ----------
    events : list of Event
        What happened, oldest first; the vehicle layer drains it with :meth:`pop_events`.
    mission_state : int or None
        MISSION_STATE_* that the vehicle layer keeps up to date for MISSION_CURRENT; None
        reports NO_MISSION for an empty mission and NOT_STARTED otherwise.
    """

    def __init__(
        self,
        capacity: int = 1000,
        system_id: int = 1,
        component_id: int = 1,
        retry_s: float = 1.0,
        max_retries: int = 5,
        feasibility: Feasibility | None = None,
    ) -> None:
        self.capacity = capacity
        self.feasibility = feasibility
        self.system_id = system_id
        self.component_id = component_id
        self.retry_s = retry_s
        self.max_retries = max_retries
        self.events: list[Event] = []
        self.mission_state: int | None = None
        self._mission: tuple[MissionItem, ...] = ()
        self._areas: dict[int, tuple[MissionItem, ...]] = {t: () for t in _AREA_TYPES}
        self._current_seq = 0
        self._upload: _Upload | None = None
        self._handlers: dict[str, Callable[[Any, _Peer, float], list]] = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_WRITE_PARTIAL_LIST": self._on_partial_list,
            "MISSION_REQUEST_PARTIAL_LIST": self._on_partial_list,
        }

    # -- state ---------------------------------------------------------------------------

    @property
    def mission(self) -> tuple[MissionItem, ...]:
        """The committed mission: what the vehicle flies and what a download returns."""
        return self._mission

    @property
    def fence(self) -> tuple[MissionItem, ...]:
        """The committed geofence items (mission_type 1)."""
        return self._areas[MISSION_TYPE_FENCE]

    @property
    def rally(self) -> tuple[MissionItem, ...]:
        """The committed rally points (mission_type 2)."""
        return self._areas[MISSION_TYPE_RALLY]

    def replace_area(self, mission_type: int, items: Sequence[MissionItem]) -> None:
        """Commit a geofence or rally list exactly as given (a .plan file's sections).
        Raises :class:`MissionError` (one sentence) and keeps the list in use if refused."""
        items = tuple(items)
        problem = validate_area_items(items, mission_type)
        if problem is not None:
            raise MissionError(problem.message)
        if len(items) > self.capacity:
            raise MissionError(f"{_TYPE_NAMES[mission_type]} list of {len(items)} items refused: "
                               f"hexlink holds at most {self.capacity}")
        self._areas[mission_type] = items
        self.events.append(AreaCommitted(mission_type, len(items)))

    @property
    def current_seq(self) -> int:
        """Index of the current item (0 for a new or empty mission)."""
        return self._current_seq

    @property
    def upload_in_progress(self) -> bool:
        """True between an accepted MISSION_COUNT and the upload's final ACK."""
        return self._upload is not None

    @property
    def upload_mission_type(self) -> int | None:
        """The mission_type of the upload under way, None when there is none."""
        return None if self._upload is None else self._upload.mission_type

    def set_current(self, seq: int) -> None:
        """Make item ``seq`` current: the vehicle's own progress through the mission.

        Unlike a ground station's MISSION_SET_CURRENT this raises no event (the vehicle
        moved on itself, there is nothing to act on) and answers nothing (the vehicle says
        MISSION_CURRENT on every change). Raises ``ValueError`` for an item the mission
        does not have, other than the current one (0 of an empty mission).
        """
        if seq == self._current_seq:
            return
        if not 0 <= seq < len(self._mission):
            raise ValueError(f"there is no item {seq} in a mission of {len(self._mission)}")
        self._current_seq = seq

    def pop_events(self) -> list[Event]:
        """Return the events so far, oldest first, and forget them."""
        events, self.events = self.events, []
        return events

    def mission_current_message(self) -> mavlink2.MAVLink_message:
        """MISSION_CURRENT as it stands, for replies and the vehicle's 1 Hz stream."""
        state = self.mission_state
        if state is None:
            state = (mavlink2.MISSION_STATE_NOT_STARTED if self._mission
                     else mavlink2.MISSION_STATE_NO_MISSION)
        return mavlink2.MAVLink_mission_current_message(
            self._current_seq, len(self._mission), state, 0
        )

    # -- inputs --------------------------------------------------------------------------

    def handle(self, msg: mavlink2.MAVLink_message, now_s: float) -> list[mavlink2.MAVLink_message]:
        """Answer one received message; returns the replies to send (often none)."""
        handler = self._handlers.get(msg.get_type())
        if handler is None or not self._addressed_to_us(msg):
            return []
        return handler(msg, _Peer(msg.get_srcSystem(), msg.get_srcComponent()), now_s)

    def replace_mission(self, items: Sequence[MissionItem]) -> list[mavlink2.MAVLink_message]:
        """Commit ``items`` exactly as given: the runner's own mission (a file flown at start-up).

        Validated and checked for feasibility as an upload is, but without the
        MISSION_ITEM_INT round trip, whose degE7 would move a global waypoint by up to about
        5 mm: a file flown here flies the very waypoints ``hexsim run`` flies. An upload
        under way is cut off (its peer gets OPERATION_CANCELLED, returned here). Raises
        :class:`MissionError` (the problem's sentence) and keeps the committed mission if an
        item is refused, the mission cannot be flown or it is over capacity.
        """
        items = tuple(items)
        if len(items) > self.capacity:
            raise MissionError(f"mission of {len(items)} items refused: hexlink holds at most {self.capacity}")
        for seq, item in enumerate(items):
            problem = validate_item(item, seq)
            if problem is not None:
                raise MissionError(problem.message)
        problem = self._infeasibility(items)
        if problem is not None:
            raise MissionError(problem.message)
        replies = self._supersede(_Peer(0, 0), "the vehicle's own mission")
        if not items:
            self._clear()
            return replies
        self._mission = items
        self._current_seq = 0
        self.events.append(MissionCommitted(len(items)))
        return replies

    def tick(self, now_s: float) -> list[mavlink2.MAVLink_message]:
        """Repeat an unanswered item request, or give the upload up after ``max_retries``.

        One step per call whatever the gap since the last: a late tick repeats the request
        once rather than failing the upload outright.
        """
        upload = self._upload
        if upload is None or now_s < upload.deadline_s:
            return []
        if upload.retries >= self.max_retries:
            return self._fail(
                mavlink2.MAV_MISSION_OPERATION_CANCELLED,
                f"mission upload from {upload.peer} abandoned: item {upload.expected_seq} "
                f"never came after {upload.retries + 1} requests",
            )
        upload.retries += 1
        upload.deadline_s = now_s + self.retry_s
        return [self._request(upload)]

    def _addressed_to_us(self, msg: mavlink2.MAVLink_message) -> bool:
        # 0 is broadcast. Messages without a target (none of ours) count as broadcast.
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.system_id) and component in (0, self.component_id)

    # -- upload --------------------------------------------------------------------------

    def _on_count(self, msg: Any, peer: _Peer, now_s: float) -> list:
        mission_type = _mission_type(msg)
        if mission_type not in _TYPE_NAMES:
            return [_ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mission_type)]
        replies = self._supersede(peer, "a new MISSION_COUNT")
        count = msg.count
        if count == 0:
            self._clear(mission_type)
            replies.append(_ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mission_type))
        elif count > self.capacity:
            self.events.append(UploadFailed(
                mavlink2.MAV_MISSION_NO_SPACE,
                f"mission of {count} items refused: hexlink holds at most {self.capacity}",
            ))
            replies.append(_ack(peer, mavlink2.MAV_MISSION_NO_SPACE, mission_type))
        else:
            self._upload = _Upload(peer, count, mission_type, now_s + self.retry_s)
            replies.append(self._request(self._upload))
        return replies

    def _on_item(self, msg: Any, peer: _Peer, now_s: float) -> list:
        upload = self._upload
        if upload is None or peer != upload.peer or _mission_type(msg) != upload.mission_type:
            return []  # not part of the transfer under way
        seq = msg.seq
        if seq < upload.expected_seq:
            return []  # a repeat of an item we have: the first copy stands
        if seq > upload.expected_seq:
            # Ask again for the one we need. The retry clock is left alone, so a peer that
            # only ever sends the wrong item still has its upload ended in time.
            return [self._request(upload)]
        item = item_from_message(msg)
        if upload.mission_type == MISSION_TYPE_MISSION:
            problem = validate_item(item, seq)
        else:
            problem = validate_area_items((item,), upload.mission_type, first_seq=seq,
                                          whole=False)
        if problem is not None:
            return self._fail(problem.result, problem.message)
        upload.items.append(item)
        if upload.expected_seq == upload.count:
            return self._commit()
        upload.retries = 0
        upload.deadline_s = now_s + self.retry_s
        return [self._request(upload)]

    def _on_ack(self, msg: Any, peer: _Peer, now_s: float) -> list:
        # Ground stations ack downloads (or not: MAVProxy never does), and nothing waits for
        # that. An error ACK from the uploader is how it cancels its upload.
        upload = self._upload
        if (upload is not None and peer == upload.peer
                and _mission_type(msg) == upload.mission_type
                and msg.type != mavlink2.MAV_MISSION_ACCEPTED):
            self._upload = None
            self.events.append(UploadFailed(
                mavlink2.MAV_MISSION_OPERATION_CANCELLED,
                f"mission upload cancelled by {peer} (MISSION_ACK {msg.type})",
            ))
        return []

    def _supersede(self, peer: _Peer, cause: str) -> list:
        """End the upload under way, if any, because of ``cause`` from ``peer``.

        A peer that restarts its own upload needs no word; another peer whose upload is
        cut off gets OPERATION_CANCELLED at once instead of waiting for its timeout.
        """
        upload, self._upload = self._upload, None
        if upload is None or upload.peer == peer:
            return []
        self.events.append(UploadFailed(
            mavlink2.MAV_MISSION_OPERATION_CANCELLED,
            f"mission upload from {upload.peer} cancelled by {cause} from {peer}",
        ))
        return [_ack(upload.peer, mavlink2.MAV_MISSION_OPERATION_CANCELLED, upload.mission_type)]

    def _fail(self, result: int, message: str) -> list:
        """End the upload under way with an error ACK; the committed mission stays."""
        upload, self._upload = self._upload, None
        assert upload is not None
        self.events.append(UploadFailed(result, message))
        return [_ack(upload.peer, result, upload.mission_type)]

    def _infeasibility(self, items: Sequence[MissionItem]) -> ItemProblem | None:
        return None if self.feasibility is None or not items else self.feasibility(items)

    def _commit(self) -> list:
        """The last item arrived: the new mission replaces the old one, here and only here,
        unless it cannot be flown (then the upload fails and the old one stays)."""
        assert self._upload is not None
        if self._upload.mission_type != MISSION_TYPE_MISSION:
            return self._commit_area()
        problem = self._infeasibility(self._upload.items)
        if problem is not None:
            return self._fail(problem.result, problem.message)
        upload, self._upload = self._upload, None
        self._mission = tuple(upload.items)
        self._current_seq = 0
        self.events.append(MissionCommitted(len(self._mission)))
        return [_ack(upload.peer, mavlink2.MAV_MISSION_ACCEPTED, upload.mission_type)]

    def _commit_area(self) -> list:
        """A whole fence or rally list: checked as a whole (polygons complete), then stored."""
        assert self._upload is not None
        problem = validate_area_items(self._upload.items, self._upload.mission_type)
        if problem is not None:
            return self._fail(problem.result, problem.message)
        upload, self._upload = self._upload, None
        self._areas[upload.mission_type] = tuple(upload.items)
        self.events.append(AreaCommitted(upload.mission_type, len(upload.items)))
        return [_ack(upload.peer, mavlink2.MAV_MISSION_ACCEPTED, upload.mission_type)]

    def _request(self, upload: _Upload) -> mavlink2.MAVLink_message:
        # Always the INT form: MAVSDK refuses the old MISSION_REQUEST.
        return mavlink2.MAVLink_mission_request_int_message(
            upload.peer.system, upload.peer.component, upload.expected_seq, upload.mission_type
        )

    # -- download ------------------------------------------------------------------------

    def _on_request_list(self, msg: Any, peer: _Peer, now_s: float) -> list:
        mission_type = _mission_type(msg)
        if mission_type == MISSION_TYPE_MISSION:
            count = len(self._mission)
        elif mission_type in _AREA_TYPES:
            count = len(self._areas[mission_type])
        else:
            return [_ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mission_type)]
        return [mavlink2.MAVLink_mission_count_message(peer.system, peer.component, count,
                                                       mission_type)]

    def _on_request(self, msg: Any, peer: _Peer, now_s: float) -> list:
        # Each request stands alone: no download state, so any order and repeats are fine.
        mission_type = _mission_type(msg)
        if mission_type == MISSION_TYPE_MISSION:
            items = self._mission
        else:
            items = self._areas.get(mission_type, ())
        seq = msg.seq
        if not 0 <= seq < len(items):
            return [_ack(peer, mavlink2.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        return [item_to_message(
            items[seq], seq, target=peer,
            current=mission_type == MISSION_TYPE_MISSION and seq == self._current_seq,
            as_int=msg.get_type() == "MISSION_REQUEST_INT", mission_type=mission_type,
        )]

    def _on_partial_list(self, msg: Any, peer: _Peer, now_s: float) -> list:
        # Partial writes would break atomic commits, and nobody we serve reads partially.
        return [_ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, _mission_type(msg))]

    # -- clear and current ---------------------------------------------------------------

    def _on_clear_all(self, msg: Any, peer: _Peer, now_s: float) -> list:
        mission_type = _mission_type(msg)
        if mission_type in _TYPE_NAMES or mission_type == MISSION_TYPE_ALL:
            # A clear also ends an upload under way, which would otherwise bring a mission
            # back right after the user asked for none.
            replies = self._supersede(peer, "MISSION_CLEAR_ALL")
            for kind in _TYPE_NAMES:
                if mission_type in (kind, MISSION_TYPE_ALL):
                    self._clear(kind)
        else:
            return [_ack(peer, mavlink2.MAV_MISSION_UNSUPPORTED, mission_type)]
        replies.append(_ack(peer, mavlink2.MAV_MISSION_ACCEPTED, mission_type))
        return replies

    def _clear(self, mission_type: int = MISSION_TYPE_MISSION) -> None:
        if mission_type != MISSION_TYPE_MISSION:
            if self._areas[mission_type]:
                self._areas[mission_type] = ()
                self.events.append(AreaCommitted(mission_type, 0))
            return
        self._mission = ()
        self._current_seq = 0
        self.events.append(MissionCleared())

    def _on_set_current(self, msg: Any, peer: _Peer, now_s: float) -> list:
        # Out of range changes nothing, but is still answered with the seq in force, so the
        # ground station sees at once that its request did not take.
        if 0 <= msg.seq < len(self._mission):
            self._current_seq = msg.seq
            self.events.append(CurrentRequested(msg.seq))
        return [self.mission_current_message()]


def _ack(peer: _Peer, result: int, mission_type: int) -> mavlink2.MAVLink_message:
    return mavlink2.MAVLink_mission_ack_message(peer.system, peer.component, result,
                                                mission_type)
