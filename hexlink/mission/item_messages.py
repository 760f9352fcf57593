"""Mission items on the wire: MISSION_ITEM_INT and MISSION_ITEM to and from :class:`MissionItem`.

Global frames carry x/y as degrees * 1e7 in MISSION_ITEM_INT, local frames metres * 1e4;
MISSION_ITEM carries floats. Used by the vehicle's transfer (:mod:`hexlink.mission.transfer`),
the ground-station client and the log preamble.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.mission.items import GLOBAL_FRAMES, LOCAL_FRAMES, MissionItem

__all__ = ["MISSION_TYPE_ALL", "MISSION_TYPE_FENCE", "MISSION_TYPE_MISSION", "MISSION_TYPE_RALLY", "item_from_message",
           "item_to_message"]

# MAV_MISSION_TYPE: the lists a vehicle stores, each with its own transfers.
MISSION_TYPE_MISSION = 0
MISSION_TYPE_FENCE = 1
MISSION_TYPE_RALLY = 2
MISSION_TYPE_ALL = 255  # only meaningful in MISSION_CLEAR_ALL

_INT32_MIN = -(2**31)
_INT32_MAX = 2**31 - 1

_GLOBAL_SCALE = 1e7  # MISSION_ITEM_INT x/y: degrees * 1e7
_LOCAL_SCALE = 1e4  # MISSION_ITEM_INT x/y: metres * 1e4

# Download frames. MAVSDK's download only takes waypoints in frame 6, so relative items go
# back in 6; MISSION_ITEM (float) carries the float form of the same frame.
_INT_FRAME = {0: 5, 5: 5, 3: 6, 6: 6, 10: 11, 11: 11}
_FLOAT_FRAME = {0: 0, 5: 0, 3: 3, 6: 3, 10: 10, 11: 10}


def _int_scale(frame: int) -> float:
    """The MISSION_ITEM_INT x/y scale of a frame (1 for frames whose x/y are plain params)."""
    if frame in GLOBAL_FRAMES:
        return _GLOBAL_SCALE
    if frame in LOCAL_FRAMES:
        return _LOCAL_SCALE
    return 1.0


def _to_int32(value: float) -> int:
    """Round into an int32 field; non-finite values (unused x/y of RTL, say) become 0."""
    if not math.isfinite(value):
        return 0
    return max(_INT32_MIN, min(_INT32_MAX, round(value)))


def item_from_message(msg: mavlink2.MAVLink_message) -> MissionItem:
    """A MISSION_ITEM_INT or MISSION_ITEM as a :class:`MissionItem` (float degrees/metres).

    Integer x/y are divided by their frame's scale, which is exact in the sense that
    :func:`item_to_message` gives back the same integers. NaN params stay NaN.
    """
    if msg.get_type() == "MISSION_ITEM_INT":
        scale = _int_scale(msg.frame)
        x, y = msg.x / scale, msg.y / scale
    else:
        x, y = float(msg.x), float(msg.y)
    return MissionItem(
        command=msg.command,
        frame=msg.frame,
        x=x,
        y=y,
        z=float(msg.z),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        autocontinue=bool(msg.autocontinue),
    )


def item_to_message(
    item: MissionItem,
    seq: int,
    *,
    target: tuple[int, int],
    current: bool = False,
    as_int: bool = True,
    mission_type: int = MISSION_TYPE_MISSION,
) -> mavlink2.MAVLink_message:
    """A stored item as MISSION_ITEM_INT (``as_int``) or MISSION_ITEM for ``target``.

    Global frames go out in their INT form (5, 6, 11) in MISSION_ITEM_INT and in their
    float form (0, 3, 10) in MISSION_ITEM; local and other frames go out unchanged.
    """
    params = (item.param1, item.param2, item.param3, item.param4)
    if as_int:
        scale = _int_scale(item.frame)
        frame = _INT_FRAME.get(item.frame, item.frame)
        return mavlink2.MAVLink_mission_item_int_message(
            target[0], target[1], seq, frame, item.command, int(current), int(item.autocontinue),
            *params, _to_int32(item.x * scale), _to_int32(item.y * scale), item.z,
            mission_type,
        )
    frame = _FLOAT_FRAME.get(item.frame, item.frame)
    return mavlink2.MAVLink_mission_item_message(
        target[0], target[1], seq, frame, item.command, int(current), int(item.autocontinue),
        *params, item.x, item.y, item.z, mission_type,
    )
