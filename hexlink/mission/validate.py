"""Validation of mission items, with the MAV_MISSION_RESULT a vehicle answers.

One function serves the file readers (which turn a failure into a sentence) and the
MAVLink mission transfer (which answers the result code in MISSION_ACK).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as _mav

from hexlink.mission.items import (
    GLOBAL_FRAMES,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_FRAME_MISSION,
    SUPPORTED_COMMANDS,
    SUPPORTED_FRAMES,
    MissionItem,
)

__all__ = [
    "MAV_MISSION_ACCEPTED",
    "MAV_MISSION_ERROR",
    "MAV_MISSION_INVALID_PARAM5_X",
    "MAV_MISSION_INVALID_PARAM6_Y",
    "MAV_MISSION_INVALID_PARAM7",
    "MAV_MISSION_INVALID_SEQUENCE",
    "MAV_MISSION_NO_SPACE",
    "MAV_MISSION_UNSUPPORTED",
    "MAV_MISSION_UNSUPPORTED_FRAME",
    "ItemProblem",
    "validate_item",
    "validate_items",
]

# MAV_MISSION_RESULT values, from pymavlink's common.xml so they cannot drift.
MAV_MISSION_ACCEPTED = _mav.MAV_MISSION_ACCEPTED
MAV_MISSION_ERROR = _mav.MAV_MISSION_ERROR
MAV_MISSION_UNSUPPORTED_FRAME = _mav.MAV_MISSION_UNSUPPORTED_FRAME
MAV_MISSION_UNSUPPORTED = _mav.MAV_MISSION_UNSUPPORTED
MAV_MISSION_NO_SPACE = _mav.MAV_MISSION_NO_SPACE
MAV_MISSION_INVALID_PARAM5_X = _mav.MAV_MISSION_INVALID_PARAM5_X
MAV_MISSION_INVALID_PARAM6_Y = _mav.MAV_MISSION_INVALID_PARAM6_Y
MAV_MISSION_INVALID_PARAM7 = _mav.MAV_MISSION_INVALID_PARAM7
MAV_MISSION_INVALID_SEQUENCE = _mav.MAV_MISSION_INVALID_SEQUENCE

# Commands whose x/y/z are not a position and so are not checked as one.
_NO_POSITION = frozenset({MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_RETURN_TO_LAUNCH})


@dataclass(frozen=True)
class ItemProblem:
    """Why an item was refused: the MAV_MISSION_RESULT and one sentence."""

    seq: int
    result: int
    message: str


def validate_item(item: MissionItem, seq: int) -> ItemProblem | None:
    """Check one item; None when it can be flown."""
    if item.command not in SUPPORTED_COMMANDS:
        return ItemProblem(seq, MAV_MISSION_UNSUPPORTED,
                           f"mission item {seq} has command {item.command}, which hexlink does not fly")
    if item.command in _NO_POSITION:
        return None
    if item.frame not in SUPPORTED_FRAMES or item.frame == MAV_FRAME_MISSION:
        # Frame 2 is for commands without a position; a positional item in it has none.
        return ItemProblem(seq, MAV_MISSION_UNSUPPORTED_FRAME,
                           f"mission item {seq} has frame {item.frame}, which hexlink does not support")
    if item.frame in GLOBAL_FRAMES:
        if not (math.isfinite(item.x) and -90.0 <= item.x <= 90.0):
            return ItemProblem(seq, MAV_MISSION_INVALID_PARAM5_X,
                               f"mission item {seq} has latitude {item.x}, outside -90..90 degrees")
        if not (math.isfinite(item.y) and -180.0 <= item.y <= 180.0):
            return ItemProblem(seq, MAV_MISSION_INVALID_PARAM6_Y,
                               f"mission item {seq} has longitude {item.y}, outside -180..180 degrees")
    else:
        if not math.isfinite(item.x):
            return ItemProblem(seq, MAV_MISSION_INVALID_PARAM5_X, f"mission item {seq} has a non-finite x")
        if not math.isfinite(item.y):
            return ItemProblem(seq, MAV_MISSION_INVALID_PARAM6_Y, f"mission item {seq} has a non-finite y")
    if not math.isfinite(item.z):
        return ItemProblem(seq, MAV_MISSION_INVALID_PARAM7, f"mission item {seq} has a NaN or infinite altitude")
    for number, value in enumerate((item.param1, item.param2, item.param3, item.param4), start=1):
        if math.isinf(value):  # NaN means "default"; infinity means nothing
            return ItemProblem(seq, MAV_MISSION_ERROR, f"mission item {seq} has an infinite param{number}")
    return None


def validate_items(items: Iterable[MissionItem]) -> ItemProblem | None:
    """The first problem of a list of items, or None when all can be flown."""
    for seq, item in enumerate(items):
        problem = validate_item(item, seq)
        if problem is not None:
            return problem
    return None
