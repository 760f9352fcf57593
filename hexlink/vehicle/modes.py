"""The flight modes hexlink flies and their PX4 custom-mode encoding.

hexlink flies PX4's AUTO sub modes, OFFBOARD and the two stick-driven modes POSCTL and
ALTCTL, by the names MAVProxy and QGroundControl show. PX4 packs a mode into HEARTBEAT's
``custom_mode`` as ``main << 16 | sub << 24`` (its ``px4_custom_mode`` union); DO_SET_MODE
carries the same two numbers as param2 and param3. OFFBOARD is PX4's main mode 6 with sub
mode 0 (``custom_mode`` 0x00060000, what MAVSDK's offboard plugin asks for and reads back);
POSCTL is main mode 3 (sub 0: PX4's position mode proper; its sub modes 1 ORBIT and 2 SLOW
are not flown), ALTCTL main mode 2 (no sub modes), AUTO.FOLLOW_TARGET AUTO's sub mode 8
(``custom_mode`` 0x00030000, 0x00020000 and 0x08040000: what MAVSDK's
``start_position_control``, ``start_altitude_control`` and ``FollowMe.start`` ask for).

MAVLink's standard modes (mavlink.io's standard modes protocol, as PX4 v1.15 maps its own
onto them): TAKEOFF, MISSION, LAND, for RTL SAFE_RECOVERY ("return"), for POSCTL
POSITION_HOLD and for ALTCTL ALTITUDE_HOLD; AUTO.LOITER is not a standard mode
(POSITION_HOLD is the manual mode), so it is reported NON_STANDARD with its name, and so
are OFFBOARD and AUTO.FOLLOW_TARGET (PX4's choice too). :func:`available_modes` and :func:`current_mode` build AVAILABLE_MODES and
CURRENT_MODE, which pymavlink 2.4.50 defines in its development dialect only.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2
from pymavlink.dialects.v20 import development

__all__ = [
    "MANUAL_MODES",
    "MODES",
    "PX4_MAIN_ALTCTL",
    "PX4_MAIN_AUTO",
    "PX4_MAIN_OFFBOARD",
    "PX4_MAIN_POSCTL",
    "Mode",
    "available_modes",
    "current_mode",
    "custom_mode_of",
    "mode_of_custom",
    "mode_of_px4",
    "mode_of_standard",
    "standard_mode_of",
]

PX4_MAIN_ALTCTL = 2
"""PX4's main mode ALTCTL (altitude mode; no sub modes)."""
PX4_MAIN_POSCTL = 3
"""PX4's main mode POSCTL (position mode; hexlink flies its sub mode 0)."""
PX4_MAIN_AUTO = 4
"""PX4's main mode AUTO: the modes hexlink flies but OFFBOARD, POSCTL and ALTCTL are its sub modes."""
PX4_MAIN_OFFBOARD = 6
"""PX4's main mode OFFBOARD (no sub modes)."""


class Mode:
    """The PX4 modes hexlink flies, by the names MAVProxy and QGC show."""

    TAKEOFF = "AUTO.TAKEOFF"
    LOITER = "AUTO.LOITER"  # MAVSDK "Hold"
    MISSION = "AUTO.MISSION"
    RTL = "AUTO.RTL"
    LAND = "AUTO.LAND"
    OFFBOARD = "OFFBOARD"  # setpoints streamed by a companion computer (hexlink.vehicle.offboard)
    POSCTL = "POSCTL"  # MAVSDK "Position": sticks (MANUAL_CONTROL) fly velocities (hexlink.vehicle.manual)
    ALTCTL = "ALTCTL"  # MAVSDK "Altitude": sticks fly tilt and climb rate, no position hold
    FOLLOW_TARGET = "AUTO.FOLLOW_TARGET"  # MAVSDK "Follow Me" (hexlink.vehicle.follow_me)


MANUAL_MODES = frozenset({Mode.POSCTL, Mode.ALTCTL})
"""The modes the sticks fly (MANUAL_CONTROL needed to enter them, its loss a failsafe)."""

# (main, sub) of each mode in PX4's numbering.
_PX4_MODE = {Mode.TAKEOFF: (PX4_MAIN_AUTO, 2), Mode.LOITER: (PX4_MAIN_AUTO, 3),
             Mode.MISSION: (PX4_MAIN_AUTO, 4), Mode.RTL: (PX4_MAIN_AUTO, 5),
             Mode.LAND: (PX4_MAIN_AUTO, 6), Mode.OFFBOARD: (PX4_MAIN_OFFBOARD, 0),
             Mode.POSCTL: (PX4_MAIN_POSCTL, 0), Mode.ALTCTL: (PX4_MAIN_ALTCTL, 0),
             Mode.FOLLOW_TARGET: (PX4_MAIN_AUTO, 8)}
_MODE_OF_PX4 = {numbers: mode for mode, numbers in _PX4_MODE.items()}

MODES = tuple(_PX4_MODE)
"""Every mode flown: the AUTO ones in PX4's sub-mode order, then OFFBOARD (AVAILABLE_MODES'
indices 1..6), then those added later, POSCTL, ALTCTL and AUTO.FOLLOW_TARGET (7..9), so
that every older index stays."""

_STANDARD = {
    Mode.TAKEOFF: mavlink2.MAV_STANDARD_MODE_TAKEOFF,
    Mode.LOITER: mavlink2.MAV_STANDARD_MODE_NON_STANDARD,
    Mode.MISSION: mavlink2.MAV_STANDARD_MODE_MISSION,
    Mode.RTL: mavlink2.MAV_STANDARD_MODE_SAFE_RECOVERY,
    Mode.LAND: mavlink2.MAV_STANDARD_MODE_LAND,
    Mode.OFFBOARD: mavlink2.MAV_STANDARD_MODE_NON_STANDARD,
    Mode.POSCTL: mavlink2.MAV_STANDARD_MODE_POSITION_HOLD,
    Mode.ALTCTL: mavlink2.MAV_STANDARD_MODE_ALTITUDE_HOLD,
    Mode.FOLLOW_TARGET: mavlink2.MAV_STANDARD_MODE_NON_STANDARD,
}
_MODE_OF_STANDARD = {std: mode for mode, std in _STANDARD.items()
                     if std != mavlink2.MAV_STANDARD_MODE_NON_STANDARD}
# The names PX4 and QGroundControl show.
_NAME = {Mode.TAKEOFF: "Takeoff", Mode.LOITER: "Hold", Mode.MISSION: "Mission",
         Mode.RTL: "Return", Mode.LAND: "Land", Mode.OFFBOARD: "Offboard",
         Mode.POSCTL: "Position", Mode.ALTCTL: "Altitude", Mode.FOLLOW_TARGET: "Follow Me"}


def custom_mode_of(mode: str) -> int:
    """HEARTBEAT ``custom_mode`` of a :class:`Mode`: PX4's ``main << 16 | sub << 24``."""
    main, sub = _PX4_MODE[mode]
    return main << 16 | sub << 24


def mode_of_px4(main: int, sub: int) -> str | None:
    """The :class:`Mode` of PX4's main and sub mode numbers, or None for one hexlink does
    not fly (OFFBOARD and ALTCTL have no sub modes: any sub is taken as 0, as PX4 does)."""
    if main == PX4_MAIN_OFFBOARD:
        return Mode.OFFBOARD
    if main == PX4_MAIN_ALTCTL:
        return Mode.ALTCTL
    return _MODE_OF_PX4.get((main, sub))


def mode_of_custom(custom_mode: int) -> str | None:
    """The :class:`Mode` of a PX4 ``custom_mode``, or None for one hexlink does not fly."""
    return mode_of_px4((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


def standard_mode_of(mode: str) -> int:
    """MAV_STANDARD_MODE of a :class:`Mode` (NON_STANDARD for AUTO.LOITER, OFFBOARD and
    AUTO.FOLLOW_TARGET)."""
    return _STANDARD[mode]


def mode_of_standard(standard_mode: int) -> str | None:
    """The :class:`Mode` of a MAV_STANDARD_MODE, or None for one hexlink does not fly."""
    return _MODE_OF_STANDARD.get(standard_mode)


def available_modes(index: int = 0) -> list[development.MAVLink_available_modes_message]:
    """AVAILABLE_MODES: every mode for ``index`` 0, else the mode at ``index`` (1-based;
    an empty list when there is none)."""
    if index == 0:
        chosen = list(enumerate(MODES, 1))
    elif 1 <= index <= len(MODES):
        chosen = [(index, MODES[index - 1])]
    else:
        return []
    return [development.MAVLink_available_modes_message(
        len(MODES), i, _STANDARD[mode], custom_mode_of(mode), 0, _NAME[mode].encode("ascii"))
        for i, mode in chosen]


def current_mode(custom_mode: int) -> development.MAVLink_current_mode_message:
    """CURRENT_MODE of the mode in force (its PX4 ``custom_mode``); ``intended_custom_mode``
    0 ("not supplied": the vehicle does not keep apart the mode asked for and the mode a
    failsafe chose)."""
    mode = mode_of_custom(custom_mode)
    standard = _STANDARD[mode] if mode is not None else mavlink2.MAV_STANDARD_MODE_NON_STANDARD
    return development.MAVLink_current_mode_message(standard, custom_mode & 0xFFFFFFFF, 0)
