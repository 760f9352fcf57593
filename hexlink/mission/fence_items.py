"""Geofence and rally point items (mission types 1 and 2) and what they describe.

MAVLink carries a geofence as a list of items (MAV_MISSION_TYPE_FENCE, common.xml):

- MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION (5001) / _EXCLUSION (5002): one vertex each,
  x/y latitude/longitude, param 1 the polygon's vertex count (at least 3), repeated on
  each of its consecutive vertices;
- MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION (5003) / _EXCLUSION (5004): x/y the centre, param 1
  the radius (m);
- MAV_CMD_NAV_FENCE_RETURN_POINT (5000): x/y/z where a fence breach returns to (hexlink
  flies a GF_ACTION 3 breach there: :mod:`hexlink.vehicle.fence_guard`; PX4 returns home).

Rally points (MAV_MISSION_TYPE_RALLY) are MAV_CMD_NAV_RALLY_POINT (5100) items, x/y/z.
:func:`validate_area_items` checks a list as an upload's items are checked (one sentence
and its MAV_MISSION_RESULT); :func:`geofence_of` and :func:`rally_of` read a checked list as
shapes and points in NED metres about home.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as _mav

from hexlink.mission.items import (
    FENCE_COMMANDS,
    GLOBAL_FRAMES,
    MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    MAV_CMD_NAV_FENCE_RETURN_POINT,
    RALLY_COMMANDS,
    MissionItem,
    item_position_ned,
)
from hexlink.mission.validate import ItemProblem, shown_command

__all__ = ["MAX_FENCE_RADIUS_M", "Circle", "Geofence", "Polygon", "geofence_of", "rally_of",
           "validate_area_items"]

MAX_FENCE_RADIUS_M = 100_000.0
"""Largest fence circle radius (m) taken."""

_FENCE = 1
_RALLY = 2
_POLYGON = frozenset({MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                      MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION})
_CIRCLE = frozenset({MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION})
_INCLUSION = frozenset({MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION})


@dataclass(frozen=True)
class Polygon:
    """A fence polygon: vertices (north, east) in metres about home; ``inclusion`` True
    keeps the vehicle inside, False outside."""

    vertices: tuple[tuple[float, float], ...]
    inclusion: bool


@dataclass(frozen=True)
class Circle:
    """A fence circle: centre (north, east) in metres about home and radius (m)."""

    centre: tuple[float, float]
    radius_m: float
    inclusion: bool


@dataclass(frozen=True)
class Geofence:
    """The shapes of a geofence; ``return_point`` (NED m) if it gave one."""

    polygons: tuple[Polygon, ...] = ()
    circles: tuple[Circle, ...] = ()
    return_point: tuple[float, float, float] | None = None

    @property
    def empty(self) -> bool:
        return not self.polygons and not self.circles


def _kind(mission_type: int) -> str:
    return "geofence" if mission_type == _FENCE else "rally point"


def validate_area_items(items: Sequence[MissionItem], mission_type: int, *,
                        first_seq: int = 0, whole: bool = True) -> ItemProblem | None:
    """The first problem of a fence (``mission_type`` 1) or rally (2) list, or None.

    ``first_seq`` numbers the items. An upload checks each item as it arrives
    (``whole`` False: its own fields only) and the whole list at the last item (``whole``
    True: complete polygons too)."""
    allowed = FENCE_COMMANDS if mission_type == _FENCE else RALLY_COMMANDS
    kind = _kind(mission_type)
    for offset, item in enumerate(items):
        seq = first_seq + offset
        if item.command not in allowed:
            return ItemProblem(seq, _mav.MAV_MISSION_UNSUPPORTED,
                               f"{kind} item {seq} has command {shown_command(item.command)}, "
                               f"which is no {kind} item hexlink knows")
        if item.frame not in GLOBAL_FRAMES:
            return ItemProblem(seq, _mav.MAV_MISSION_UNSUPPORTED_FRAME,
                               f"{kind} item {seq} has frame {shown_command(item.frame)}; "
                               f"{kind} items must be global (latitude, longitude)")
        if not (math.isfinite(item.x) and -90.0 <= item.x <= 90.0):
            return ItemProblem(seq, _mav.MAV_MISSION_INVALID_PARAM5_X,
                               f"{kind} item {seq} has latitude {item.x}, outside -90..90 degrees")
        if not (math.isfinite(item.y) and -180.0 <= item.y <= 180.0):
            return ItemProblem(seq, _mav.MAV_MISSION_INVALID_PARAM6_Y,
                               f"{kind} item {seq} has longitude {item.y}, outside -180..180 degrees")
        needs_altitude = item.command in (MAV_CMD_NAV_FENCE_RETURN_POINT,) or mission_type == _RALLY
        if needs_altitude and not math.isfinite(item.z):
            return ItemProblem(seq, _mav.MAV_MISSION_INVALID_PARAM7,
                               f"{kind} item {seq} has a NaN or infinite altitude")
        if item.command in _POLYGON and not (math.isfinite(item.param1) and item.param1 >= 3
                                              and item.param1 == int(item.param1)):
            return ItemProblem(seq, _mav.MAV_MISSION_INVALID_PARAM1,
                               f"geofence item {seq} says its polygon has {item.param1:g} vertices, "
                               "not a whole number of at least 3 (param 1)")
        if item.command in _CIRCLE and not (math.isfinite(item.param1)
                                             and 0.0 < item.param1 <= MAX_FENCE_RADIUS_M):
            return ItemProblem(seq, _mav.MAV_MISSION_INVALID_PARAM1,
                               f"geofence item {seq} has radius {item.param1:g} m, outside "
                               f"0..{MAX_FENCE_RADIUS_M:g} m (param 1)")
    if mission_type == _FENCE and whole:
        return _polygons_problem(items)
    return None


def _polygons_problem(items: Sequence[MissionItem]) -> ItemProblem | None:
    """Each polygon's vertices consecutive, of one kind, as many as they say."""
    seq = 0
    while seq < len(items):
        item = items[seq]
        if item.command not in _POLYGON:
            seq += 1
            continue
        count = int(item.param1)
        run = items[seq:seq + count]
        if len(run) < count or any(v.command != item.command or v.param1 != item.param1
                                   for v in run):
            return ItemProblem(seq, _mav.MAV_MISSION_INVALID_PARAM1,
                               f"geofence item {seq} starts a polygon of {count} vertices, but "
                               f"fewer than {count} of the same kind follow it")
        seq += count
    return None


def _flat(item: MissionItem) -> MissionItem:
    """A vertex or centre: only its latitude and longitude count (z may be NaN)."""
    return item if math.isfinite(item.z) else replace(item, z=0.0)


def geofence_of(items: Sequence[MissionItem], home: tuple[float, float, float]) -> Geofence:
    """A checked fence list as shapes in NED metres about ``home``."""
    polygons: list[Polygon] = []
    circles: list[Circle] = []
    return_point = None
    seq = 0
    while seq < len(items):
        item = items[seq]
        if item.command in _POLYGON:
            count = max(1, int(item.param1))
            vertices = tuple(item_position_ned(_flat(v), home)[:2] for v in items[seq:seq + count])
            polygons.append(Polygon(vertices, item.command in _INCLUSION))
            seq += count
            continue
        if item.command in _CIRCLE:
            centre = item_position_ned(_flat(item), home)[:2]
            circles.append(Circle(centre, float(item.param1), item.command in _INCLUSION))
        elif item.command == MAV_CMD_NAV_FENCE_RETURN_POINT:
            return_point = item_position_ned(item, home)
        seq += 1
    return Geofence(tuple(polygons), tuple(circles), return_point)


def rally_of(items: Sequence[MissionItem],
             home: tuple[float, float, float]) -> tuple[tuple[float, float, float], ...]:
    """Rally points in NED metres about ``home``."""
    return tuple(item_position_ned(item, home) for item in items)
