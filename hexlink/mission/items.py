"""Mission items as MAVLink carries them, and their conversion to local NED waypoints.

A :class:`MissionItem` keeps an item the way a ground station sent it (command, frame,
params, x/y/z in the frame's own units, latitude/longitude in float degrees). A
:class:`Mission` is those items plus the home position they are relative to.
:func:`mission_to_waypoints` turns a mission into what the controllers fly: NED metres
about home, radians.

Frames (DESIGN.md section 7): global AMSL (0, 5), global relative altitude (3, 6), global
terrain altitude (10, 11; the ground is taken flat at home), local NED (1) and local ENU
(4) in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hexlink.geometry import geodetic_to_ned

__all__ = [
    "GLOBAL_FRAMES",
    "LOCAL_FRAMES",
    "MAV_CMD_DO_CHANGE_SPEED",
    "MAV_CMD_NAV_LAND",
    "MAV_CMD_NAV_LOITER_TIME",
    "MAV_CMD_NAV_RETURN_TO_LAUNCH",
    "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_CMD_WAYPOINT_USER_1",
    "SUPPORTED_COMMANDS",
    "SUPPORTED_FRAMES",
    "Mission",
    "MissionError",
    "MissionItem",
    "Waypoint",
    "mission_to_waypoints",
]

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_WAYPOINT_USER_1 = 31000  # attitude waypoint: p1 hold s, p2 roll, p3 pitch, p4 yaw (deg)

SUPPORTED_COMMANDS = frozenset(
    {
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_NAV_LOITER_TIME,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        MAV_CMD_NAV_LAND,
        MAV_CMD_NAV_TAKEOFF,
        MAV_CMD_DO_CHANGE_SPEED,
        MAV_CMD_WAYPOINT_USER_1,
    }
)

MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_LOCAL_ENU = 4
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
MAV_FRAME_GLOBAL_TERRAIN_ALT_INT = 11
MAV_FRAME_MISSION = 2  # for commands without a position (DO_CHANGE_SPEED)

GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
_AMSL_FRAMES = frozenset({0, 5})
LOCAL_FRAMES = frozenset({MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_ENU})
SUPPORTED_FRAMES = GLOBAL_FRAMES | LOCAL_FRAMES | {MAV_FRAME_MISSION}

# Commands that name a position the vehicle flies to.
_POSITION_COMMANDS = frozenset(
    {MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LAND,
     MAV_CMD_WAYPOINT_USER_1}
)


class MissionError(ValueError):
    """A mission that cannot be flown; the message is one sentence a user can act on."""


@dataclass(frozen=True)
class MissionItem:
    """One mission item, in the units of its frame.

    ``x``/``y`` are latitude/longitude in degrees for global frames and north/east (NED) or
    east/north (ENU) metres for local frames; ``z`` is altitude in metres (up) for global
    and ENU frames and down in metres for NED. NaN in ``param1..param4`` means "default".
    """

    command: int
    frame: int
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    param1: float = math.nan
    param2: float = math.nan
    param3: float = math.nan
    param4: float = math.nan
    autocontinue: bool = True


@dataclass(frozen=True)
class Mission:
    """Items plus the home they refer to: ``home`` = (lat_deg, lon_deg, alt_amsl_m)."""

    items: tuple[MissionItem, ...] = ()
    home: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Waypoint:
    """A target the controllers fly to, in NED metres about home and radians.

    ``yaw_rad`` None keeps the heading the vehicle has; ``acceptance_radius_m`` None uses
    the controller's default; ``roll_rad``/``pitch_rad`` are only set by attitude items
    (seed 001); ``speed_mps`` None keeps the cruise speed in force.
    """

    position_ned_m: tuple[float, float, float]
    yaw_rad: float | None = None
    hold_s: float = 0.0
    acceptance_radius_m: float | None = None
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    speed_mps: float | None = None
    command: int = MAV_CMD_NAV_WAYPOINT
    seq: int = 0
    meta: dict = field(default_factory=dict, compare=False, repr=False)


def _nan_to(value: float, default):
    return default if value is None or math.isnan(value) else value


def _changed_speed(item: MissionItem, speed: float | None) -> float | None:
    """DO_CHANGE_SPEED: p1 speed type (0 airspeed, 1 ground speed; climb/descent types are
    not ours), p2 speed m/s with -1 (or NaN) "no change" and -2 "back to default"."""
    kind = _nan_to(item.param1, 1.0)
    value = _nan_to(item.param2, -1.0)
    if kind not in (0.0, 1.0) or value == -1.0:
        return speed
    if value == -2.0:
        return None
    return value if value > 0.0 else speed


def item_position_ned(item: MissionItem, home: tuple[float, float, float]) -> tuple[float, float, float]:
    """Position of a positional item in NED metres about ``home``."""
    if item.frame in GLOBAL_FRAMES:
        alt_amsl = item.z if item.frame in _AMSL_FRAMES else home[2] + item.z
        return geodetic_to_ned(item.x, item.y, alt_amsl, home)
    if item.frame == MAV_FRAME_LOCAL_NED:
        return (item.x, item.y, item.z)
    if item.frame == MAV_FRAME_LOCAL_ENU:
        return (item.y, item.x, -item.z)
    raise MissionError(f"a mission item with command {item.command} has frame {item.frame}, which names no position")


def mission_to_waypoints(mission: Mission, *, attitude_items: bool = True) -> list[Waypoint]:
    """Turn a mission into local NED waypoints about its home.

    DO_CHANGE_SPEED sets the speed of the waypoints after it; RETURN_TO_LAUNCH flies back
    above home at the altitude of the previous waypoint and then down to it; TAKEOFF climbs
    straight up from where the vehicle is. ``attitude_items=False`` (the planar airframe,
    which cannot hold an attitude) rejects MAV_CMD_WAYPOINT_USER_1 with one sentence.
    """
    waypoints: list[Waypoint] = []
    speed: float | None = None
    last = (0.0, 0.0, 0.0)
    for seq, item in enumerate(mission.items):
        cmd = item.command
        if cmd not in SUPPORTED_COMMANDS:
            raise MissionError(f"mission item {seq} has command {cmd}, which hexlink does not fly")
        if cmd == MAV_CMD_DO_CHANGE_SPEED:
            speed = _changed_speed(item, speed)
            continue
        if cmd == MAV_CMD_WAYPOINT_USER_1 and not attitude_items:
            raise MissionError(
                f"mission item {seq} is an attitude waypoint (command 31000), which only the "
                "fully actuated omni-hex airframe can fly"
            )
        if cmd == MAV_CMD_NAV_RETURN_TO_LAUNCH:
            above_home = (0.0, 0.0, last[2])
            waypoints.append(Waypoint(above_home, speed_mps=speed, command=cmd, seq=seq))
            waypoints.append(Waypoint((0.0, 0.0, 0.0), speed_mps=speed, command=cmd, seq=seq))
            last = (0.0, 0.0, 0.0)
            continue
        position = item_position_ned(item, mission.home)
        if any(math.isnan(c) for c in position):
            raise MissionError(f"mission item {seq} has a NaN coordinate")
        if cmd == MAV_CMD_NAV_TAKEOFF:
            position = (last[0], last[1], position[2])
        # LOITER_TIME's param4 is the cross-track exit location, not a heading.
        yaw_deg = None if cmd == MAV_CMD_NAV_LOITER_TIME else _nan_to(item.param4, None)
        hold = 0.0
        radius = None
        roll = pitch = 0.0
        if cmd in (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME, MAV_CMD_WAYPOINT_USER_1):
            hold = max(0.0, _nan_to(item.param1, 0.0))
        if cmd == MAV_CMD_NAV_WAYPOINT:
            r = _nan_to(item.param2, 0.0)
            radius = r if r > 0.0 else None
        if cmd == MAV_CMD_WAYPOINT_USER_1:
            roll = math.radians(_nan_to(item.param2, 0.0))
            pitch = math.radians(_nan_to(item.param3, 0.0))
        waypoints.append(
            Waypoint(
                position_ned_m=position,
                yaw_rad=None if yaw_deg is None else math.radians(yaw_deg),
                hold_s=hold,
                acceptance_radius_m=radius,
                roll_rad=roll,
                pitch_rad=pitch,
                speed_mps=speed,
                command=cmd,
                seq=seq,
            )
        )
        last = position
    return waypoints
