"""What the mission transfer tells the vehicle (h11's habit: small typed events).

:class:`~hexlink.mission.transfer.MissionTransfer` appends these to its ``events`` and the
vehicle drains them with ``pop_events()``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AreaCommitted", "CurrentRequested", "Event", "MissionCleared", "MissionCommitted", "UploadFailed"]


@dataclass(frozen=True)
class MissionCommitted:
    """A new mission of ``count`` items replaced the committed one (an upload's final ACK,
    or :meth:`~hexlink.mission.transfer.MissionTransfer.replace_mission`); its current item is 0."""

    count: int


@dataclass(frozen=True)
class AreaCommitted:
    """The geofence (``mission_type`` 1) or the rally points (2) now hold ``count`` items:
    an upload's final ACK, a clear (count 0) or :meth:`~hexlink.mission.transfer.MissionTransfer.replace_area`."""

    mission_type: int
    count: int


@dataclass(frozen=True)
class MissionCleared:
    """The committed mission is now empty (MISSION_CLEAR_ALL, a MISSION_COUNT of 0, or an
    empty :meth:`~hexlink.mission.transfer.MissionTransfer.replace_mission`)."""


@dataclass(frozen=True)
class CurrentRequested:
    """A ground station made item ``seq`` current (MISSION_SET_CURRENT within the mission)."""

    seq: int


@dataclass(frozen=True)
class UploadFailed:
    """An upload ended without a new mission: ``result`` is the MAV_MISSION_RESULT its
    uploader was told (or would have been), ``reason`` one sentence saying why."""

    result: int
    reason: str


Event = MissionCommitted | MissionCleared | CurrentRequested | UploadFailed | AreaCommitted
"""What :attr:`~hexlink.mission.transfer.MissionTransfer.events` holds."""
