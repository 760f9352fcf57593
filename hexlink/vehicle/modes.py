"""The flight modes hexlink flies and their PX4 custom-mode encoding.

hexlink flies PX4's AUTO sub modes only, by the names MAVProxy and QGroundControl show.
PX4 packs a mode into HEARTBEAT's ``custom_mode`` as ``main << 16 | sub << 24`` (its
``px4_custom_mode`` union); DO_SET_MODE carries the same two numbers as param2 and param3.
"""

from __future__ import annotations

__all__ = ["PX4_MAIN_AUTO", "Mode", "custom_mode_of", "mode_of_custom", "mode_of_px4"]

PX4_MAIN_AUTO = 4
"""PX4's main mode AUTO, the only one hexlink flies."""


class Mode:
    """The PX4 AUTO sub modes hexlink flies, by the names MAVProxy and QGC show."""

    TAKEOFF = "AUTO.TAKEOFF"
    LOITER = "AUTO.LOITER"  # MAVSDK "Hold"
    MISSION = "AUTO.MISSION"
    RTL = "AUTO.RTL"
    LAND = "AUTO.LAND"


_SUB_MODE = {Mode.TAKEOFF: 2, Mode.LOITER: 3, Mode.MISSION: 4, Mode.RTL: 5, Mode.LAND: 6}
_MODE_OF_SUB = {sub: mode for mode, sub in _SUB_MODE.items()}


def custom_mode_of(mode: str) -> int:
    """HEARTBEAT ``custom_mode`` of a :class:`Mode`: PX4's ``main << 16 | sub << 24``."""
    return PX4_MAIN_AUTO << 16 | _SUB_MODE[mode] << 24


def mode_of_px4(main: int, sub: int) -> str | None:
    """The :class:`Mode` of PX4's main and sub mode numbers, or None for one hexlink does
    not fly."""
    return _MODE_OF_SUB.get(sub) if main == PX4_MAIN_AUTO else None


def mode_of_custom(custom_mode: int) -> str | None:
    """The :class:`Mode` of a PX4 ``custom_mode``, or None for one hexlink does not fly."""
    return mode_of_px4((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
