"""OFFBOARD as PX4 has it: the setpoint stream, the switch rule, the loss failsafe and the
targets reported back (sans-IO).

:class:`Offboard` takes the setpoint messages (:mod:`hexlink.vehicle.setpoints` decodes
them), keeps the time of the last one taken and the :class:`~hexlink.vehicle.setpoints.Carrot`
they move, and says what to fly: one waypoint at the carrot (:meth:`Offboard.target`), which
the navigator puts in an OFFBOARD plan. The plan is replaced (a new epoch, which the runner
takes as "retarget, keep the controller's memory": :mod:`hexlink.flight_plan`) only when the
target moved materially, :data:`MOVE_M` or :data:`TURN_RAD` (:meth:`Offboard.moved`), not at
every repeat of a 20 Hz stream.

Rules
-----
- The stream: every setpoint message taken (addressed to us, decodable, finite) is proof of
  life; one that is ignored is not (its reason said in a STATUSTEXT at most every
  :data:`NOTE_PERIOD_S`).
- The switch to OFFBOARD is accepted only while the last setpoint is younger than
  COM_OF_LOSS_T (PX4's rule, commander's offboardCheck.cpp: the offboard signal counts as
  lost once that old) and than :data:`SWITCH_MAX_AGE_S`, the period of the 2 Hz stream PX4's
  documentation asks for before the switch; else DENIED with the reason in a STATUSTEXT.
- Loss: in OFFBOARD, a stream silent for COM_OF_LOSS_T (PX4's default 1 s) is the offboard
  loss failsafe, with one STATUSTEXT, and the mode COM_OBL_RC_ACT says (:func:`loss_mode`).
- The stream's age (the switch rule and COM_OF_LOSS_T) is on the ground-station clock, as the
  station times its stream (README, "Time"); the carrot moves on sim time, with the flight.
- While in OFFBOARD the vehicle streams POSITION_TARGET_LOCAL_NED and
  POSITION_TARGET_GLOBAL_INT at :data:`REPORT_HZ` (the carrot it flies; PX4 streams both).
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.flight_plan import Waypoint
from hexlink.geometry import Vec3, ned_to_geodetic, quat_to_euler
from hexlink.state import VehicleState
from hexlink.vehicle.modes import Mode
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.setpoints import (
    Carrot,
    Target,
    attitude_setpoint,
    global_int_setpoint,
    local_ned_setpoint,
)

__all__ = [
    "MOVE_M",
    "NOTE_PERIOD_S",
    "REPORT_HZ",
    "SETPOINT_MESSAGES",
    "SWITCH_MAX_AGE_S",
    "TARGET_RADIUS_M",
    "TURN_RAD",
    "Offboard",
    "loss_mode",
]

SETPOINT_MESSAGES = frozenset({"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
                               "SET_ATTITUDE_TARGET"})
"""The messages :meth:`Offboard.on_message` takes."""

SWITCH_MAX_AGE_S = 0.5
"""The switch needs a setpoint at most this old (s): the period of a 2 Hz stream."""
MOVE_M = 0.05
"""The target is moved (a new plan) once the carrot is this far (m) from it."""
TURN_RAD = math.radians(1.0)
"""... or its heading or attitude this far (rad) from the target's."""
TARGET_RADIUS_M = 0.1
"""Acceptance radius of the offboard waypoint: a moving carrot is not "reached" on the way."""
NOTE_PERIOD_S = 5.0
REPORT_HZ = 4.0

# COM_OBL_RC_ACT values 0..7 (PX4's failsafe.h): 0 position, 1 altitude, 2 stabilized, 3
# return, 4 land, 5 hold, 6 terminate, 7 disarm.
_LOSS_ACTIONS = ("return", "return", "return", "return", "land", "hold", "disarm", "disarm")
_LOSS_MODES = {"return": Mode.RTL, "land": Mode.LAND, "hold": Mode.LOITER}


def loss_mode(action_code: float) -> str:
    """What COM_OBL_RC_ACT does on offboard loss: ``"return"``, ``"land"``, ``"hold"`` or
    ``"disarm"``.

    PX4 (commander/failsafe/failsafe.cpp, ``checkModeFallback``): 0..2 fall back to
    Position, Altitude or Stabilized mode, which need manual control; without it (hexlink has
    no RC) PX4 takes NAV_RCL_ACT's action instead, whose default is 2, Return. So PX4's
    default, and hexlink's, is a return. 6 (terminate) cuts the motors as 7 (disarm) does.
    """
    code = int(action_code) if math.isfinite(action_code) else 0
    return _LOSS_ACTIONS[code] if 0 <= code < len(_LOSS_ACTIONS) else "return"


def _yaw_of(state: VehicleState | None) -> float:
    return 0.0 if state is None else quat_to_euler(state.quaternion)[2]


class Offboard:
    """The stream, its carrot and the offboard telemetry (module docstring).

    Parameters
    ----------
    attitude_capable : bool
        The airframe holds any attitude (omni-hex): SET_ATTITUDE_TARGET is flown.
    system_id, component_id : int
        Ours: setpoints addressed to another vehicle are left to it.
    outbox : Outbox
        Where the reasons of ignored setpoints are said.
    """

    def __init__(self, attitude_capable: bool, system_id: int, component_id: int, outbox: Outbox) -> None:
        self.attitude_capable = attitude_capable
        self._system_id = system_id
        self._component_id = component_id
        self._outbox = outbox
        self.carrot = Carrot()
        self.last_setpoint_s: float | None = None
        self.taken = 0
        self.ignored = 0
        self._last_note_s = -math.inf
        self._next_report_s = -math.inf
        self._lost_reported = False

    # -- the stream ----------------------------------------------------------------------

    def on_message(self, msg: Any, now_s: float, state: VehicleState | None,
                   position_ned_m: Vec3, home: tuple[float, float, float], gcs_s: float | None = None) -> bool:
        """One setpoint message at sim time ``now_s`` (the carrot's clock) and ground-station
        time ``gcs_s`` (the stream's: ``now_s`` if None); True if it was taken (it then counts
        as the stream)."""
        if (getattr(msg, "target_system", 0) not in (0, self._system_id)
                or getattr(msg, "target_component", 0) not in (0, self._component_id)):
            return False
        kind = msg.get_type()
        yaw = _yaw_of(state)
        try:
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                setpoint = local_ned_setpoint(msg, position_ned_m, yaw)
            elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
                setpoint = global_int_setpoint(msg, home)
            else:
                setpoint = attitude_setpoint(msg, self.attitude_capable)
        except (TypeError, ValueError, OverflowError):
            setpoint = "its fields cannot be read"
        if isinstance(setpoint, str):
            self.ignored += 1
            if now_s - self._last_note_s >= NOTE_PERIOD_S or now_s < self._last_note_s:
                self._last_note_s = now_s
                self._outbox.say(f"{kind} ignored: {setpoint}", mavlink2.MAV_SEVERITY_WARNING)
            return False
        self.carrot.take(setpoint, now_s, position_ned_m, yaw)
        self.last_setpoint_s = now_s if gcs_s is None else gcs_s
        self.taken += 1
        self._lost_reported = False
        return True

    def age_s(self, now_s: float) -> float:
        """Seconds of the ground-station clock since the last setpoint taken (inf before the first)."""
        if self.last_setpoint_s is None:
            return math.inf
        return max(0.0, now_s - self.last_setpoint_s)

    def switch_problem(self, now_s: float, loss_timeout_s: float) -> str | None:
        """Why a switch to OFFBOARD is refused now (a sentence), or None."""
        age = self.age_s(now_s)
        if age <= min(loss_timeout_s, SWITCH_MAX_AGE_S):
            return None
        if math.isinf(age):
            return ("OFFBOARD refused: no setpoint stream; send SET_POSITION_TARGET_* at 2 Hz "
                    "or more first")
        return (f"OFFBOARD refused: the last setpoint is {age:.1f} s old; stream at 2 Hz or more")

    def lost(self, now_s: float, loss_timeout_s: float) -> bool:
        """True once per loss: the stream has been silent for ``loss_timeout_s``."""
        if self._lost_reported or self.age_s(now_s) <= loss_timeout_s:
            return False
        self._lost_reported = True
        return True

    # -- what to fly ---------------------------------------------------------------------

    def target(self, now_s: float, position_ned_m: Vec3) -> Waypoint | None:
        """The waypoint at the carrot now (None before any setpoint)."""
        if self.carrot.time_s is None:
            return None
        return _waypoint(self.carrot.at(now_s, position_ned_m))

    @staticmethod
    def moved(new: Waypoint, old: Waypoint) -> bool:
        """Whether ``new`` differs materially from the waypoint flown (module docstring)."""
        a, b = new.position_ned_m, old.position_ned_m
        if math.dist(a, b) > MOVE_M:
            return True
        if (new.yaw_rad is None) != (old.yaw_rad is None):
            return True
        if new.yaw_rad is not None and old.yaw_rad is not None and abs(
                math.remainder(new.yaw_rad - old.yaw_rad, 2.0 * math.pi)) > TURN_RAD:
            return True
        return (abs(new.roll_rad - old.roll_rad) > TURN_RAD
                or abs(new.pitch_rad - old.pitch_rad) > TURN_RAD)

    def hold_here(self) -> None:
        """Forget the setpoint in force: the next one starts from the vehicle (leaving
        OFFBOARD)."""
        self.carrot.reset()

    # -- telemetry -----------------------------------------------------------------------

    def reports(self, now_s: float, boot_ms: int, position_ned_m: Vec3,
                home: tuple[float, float, float]) -> list[Any]:
        """POSITION_TARGET_LOCAL_NED and POSITION_TARGET_GLOBAL_INT, if due (call in OFFBOARD)."""
        period = 1.0 / REPORT_HZ
        if self.carrot.time_s is None or now_s < self._next_report_s <= now_s + period:
            return []  # not due (a time that went back more than a period resets it)
        self._next_report_s = now_s + period
        target = self.carrot.at(now_s, position_ned_m)
        return position_targets(target, boot_ms, home)


def _waypoint(target: Target) -> Waypoint:
    roll, pitch = target.roll_pitch_rad
    return Waypoint(target.position_ned_m, yaw_rad=target.yaw_rad, acceptance_radius_m=TARGET_RADIUS_M,
                    roll_rad=roll, pitch_rad=pitch, seq=-1)


def position_targets(target: Target, boot_ms: int, home: tuple[float, float, float]) -> list[Any]:
    """POSITION_TARGET_LOCAL_NED (LOCAL_NED) and POSITION_TARGET_GLOBAL_INT (GLOBAL_INT,
    altitude AMSL) of ``target``; the type_mask says that every field is set but the yaw
    when the heading is kept."""
    n, e, d = target.position_ned_m
    vn, ve, vd = target.velocity_ned_mps
    an, ae, ad = target.accel_ned_mps2
    mask = 0
    yaw = target.yaw_rad
    if yaw is None:
        mask |= mavlink2.POSITION_TARGET_TYPEMASK_YAW_IGNORE
        yaw = 0.0
    lat, lon, alt = ned_to_geodetic(n, e, d, home)
    t = boot_ms & 0xFFFFFFFF
    return [
        mavlink2.MAVLink_position_target_local_ned_message(
            t, mavlink2.MAV_FRAME_LOCAL_NED, mask, n, e, d, vn, ve, vd, an, ae, ad, yaw,
            target.yaw_rate_radps),
        mavlink2.MAVLink_position_target_global_int_message(
            t, mavlink2.MAV_FRAME_GLOBAL_INT, mask, round(lat * 1e7), round(lon * 1e7), alt,
            vn, ve, vd, an, ae, ad, yaw, target.yaw_rate_radps),
    ]
