"""Manual control: MANUAL_CONTROL's sticks shaped as PX4 shapes them, the commands they give
in POSCTL and ALTCTL, and the target (a carrot) those commands move (pure: no clock, no
socket; the vehicle passes the time in).

The message (MANUAL_CONTROL, 69)
--------------------------------
``x`` pitch (forward +), ``y`` roll (right +) and ``r`` yaw (clockwise +) in -1000..1000;
``z`` throttle in 0..1000 with 500 the centre ("no climb"). MAVSDK's
``set_manual_control_input(x, y, z, r)`` takes z in 0..1 and sends each value times 1000
(``manual_control_impl.cpp``); PX4 reads each as value / 1000 and recentres the throttle to
-1..1 as ``2 (z - 0.5)`` (its ``Sticks`` class). An axis at INT16_MAX is "not in use"
(MAVLink's definition): it is taken as centred. Values beyond the range are clamped.

Shaping (PX4's, ``Sticks::checkAndUpdateStickInputs``)
------------------------------------------------------
Each axis goes through a dead zone of ``MPC_HOLD_DZ`` about the centre (the travel beyond it
rescaled to 0..1, so the command starts from zero at its edge) and then an expo
``(1 - e) s + e s^3`` (``MPC_XY_MAN_EXPO`` for pitch and roll, ``MPC_Z_MAN_EXPO`` for the
throttle, ``MPC_YAW_EXPO`` for yaw; 0 linear, 1 cubic); pitch and roll together are limited
to the unit circle (a square gimbal's corner is no faster than full forward). This is
PX4's position-mode dead zone, not ``MAN_DEADZONE`` (which PX4 applies to the
stabilized modes' attitude sticks, which hexlink does not fly).

The commands (:func:`position_command`, :func:`altitude_command`)
---------------------------------------------------------------
- Both modes: the throttle commands a climb rate up to ``MPC_Z_VEL_MAX_UP`` and a descent
  rate up to ``MPC_Z_VEL_MAX_DN``; the yaw stick a yaw rate up to ``MPC_MAN_Y_MAX``.
- POSCTL: pitch and roll command a horizontal velocity in the heading frame (forward,
  right) up to ``MPC_VEL_MANUAL``, turned into NED by the vehicle's heading.
- ALTCTL: pitch and roll command a tilt up to ``MPC_MAN_TILT_MAX`` in the heading frame,
  which is the horizontal acceleration ``g tan(tilt)``.

The carrot (:class:`ManualCarrot`)
----------------------------------
The controllers fly positions, so the commands move a target that every controller flies
unchanged in law (as OFFBOARD's carrot, :mod:`hexlink.vehicle.setpoints`):

- Horizontal, POSCTL: a deflected stick moves the target at the commanded velocity, kept
  within a leash of ``v^2 / (2 BRAKE) + LEASH`` of the vehicle (:data:`BRAKE_MPS2`,
  :data:`LEASH_M`): the distance the loop needs to brake from that speed, so it can fly it,
  and no more, so a target the vehicle cannot follow does not run away. Centring the stick
  puts the target where the vehicle can stop from its speed at ``BRAKE`` (with room for the
  loop's reference, which leads the vehicle: :data:`STOP_RAMP_S`, :data:`STOP_LEAD_M`;
  vertically :data:`STOP_LEAD_Z_M`) and
  holds it there: a position hold, whatever pushes the vehicle (the wind). The omni-hex's
  loops have no braking profile and trail by a fixed time instead (:data:`OMNI_LAG_S`):
  their hold point is that time of the vehicle's speed ahead.
- Horizontal, ALTCTL: no position is held. The target is re-anchored at the vehicle at
  every update, pushed ahead by the tilt's acceleration over :data:`ALTITUDE_LEAD_S`
  (``a T^2 / 2``) and by :data:`ALTITUDE_COAST` of the vehicle's own velocity over it;
  with the sticks centred nothing pulls the vehicle back to a point: a released vehicle
  coasts and slows (PX4's slows by drag), and one pushed by the wind moves with it as far
  as the loop's damping lets it (the loops were not written to fly attitudes, so their
  velocity damping and integral still resist a steady push: see the README's figure).
- Vertical, both: as POSCTL's horizontal, with :data:`BRAKE_Z_MPS2` and
  :data:`LEASH_Z_M`; a centred throttle holds the altitude where the vehicle stops. Never
  below the ground (down > 0 about home).
- Heading: the yaw stick turns the target heading at the commanded rate, at most
  :data:`YAW_LEAD_RAD` ahead of the vehicle's heading (the controllers turn slower than
  ``MPC_MAN_Y_MAX``); centred, the heading is held.

The carrot moves on the vehicle's (sim) time, one call per control step; the waypoint it
gives carries the commanded speed (``speed_mps``), so that the loop's cruise speed does not
cap a stick faster than it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from hexlink.flight_plan import Waypoint
from hexlink.geometry import Vec3

__all__ = [
    "ALTITUDE_COAST",
    "ALTITUDE_LEAD_S",
    "BRAKE_MPS2",
    "BRAKE_Z_MPS2",
    "LEASH_M",
    "LEASH_Z_M",
    "OMNI_LAG_S",
    "STOP_LEAD_M",
    "STOP_LEAD_Z_M",
    "STOP_RAMP_S",
    "TARGET_RADIUS_M",
    "YAW_LEAD_RAD",
    "ManualCarrot",
    "ManualCommand",
    "StickSettings",
    "Sticks",
    "altitude_command",
    "expo_deadzone",
    "position_command",
    "sticks_of",
]

BRAKE_MPS2 = 1.2
"""Horizontal deceleration the target allows for (m/s^2): about the path loop's braking
(``brake_accel_fraction`` 0.7 of its 1.75 m/s^2); the other loops brake harder."""
BRAKE_Z_MPS2 = 1.75
"""The same vertically (0.7 of the path loop's 2.5 m/s^2)."""
LEASH_M = 1.0
"""Horizontal lead of a moving target beyond the braking distance (m)."""
LEASH_Z_M = 0.5
"""The same vertically (m)."""
STOP_RAMP_S = 0.85
"""A centred stick's hold point allows this long (s) at the speed for the loop's
deceleration to ramp up: from its full acceleration to braking, the path loop's
(1.75 + 1.2) m/s^2 at its 3.5 m/s^3 take 0.84 s (a stick released while the vehicle still
speeds up; at a steady speed it stops somewhat short of the point and flies on to it)..."""
STOP_LEAD_M = 1.0
"""... and this far (m, at 1 m/s and faster) for its reference's lead on the vehicle (its
``max_lag_m``): a hold point the reference has already passed is flown back to at speed."""
OMNI_LAG_S = 2.07
"""The omni-hex's loops (eq. 29 stepping to the target, no braking profile) trail a moving
point by ``2.07 v`` (s of its speed; measured: 2.07 m at 1 m/s, 4.14 m at 2 m/s), and stop
that far beyond where a moving vehicle is told to stop."""
STOP_LEAD_Z_M = 0.2
"""The same vertically, where the loop is 4.5 times stiffer and its reference leads less (m)."""
ALTITUDE_LEAD_S = 1.0
"""ALTCTL: the tilt's acceleration pushes the target ``a T^2 / 2`` ahead (s)."""
ALTITUDE_COAST = 0.67
"""ALTCTL: the target also leads by this share of the vehicle's own velocity over
:data:`ALTITUDE_LEAD_S`, so that a released vehicle coasts on and slows over a few seconds
(a time constant of about 3 s), as PX4's, level, slows by its drag, instead of braking."""
YAW_LEAD_RAD = 0.5
"""Largest lead of the target heading over the vehicle's (rad)."""
TARGET_RADIUS_M = 0.1
"""Acceptance radius of the carrot's waypoint: a moving target is not "reached" on the way."""

_AXIS_UNUSED = 32767  # INT16_MAX: MAVLink's "this axis is not in use"
_MAX_STEP_S = 0.1  # a longer gap between calls moves the carrot by this much only
_G = 9.80665


class Sticks(NamedTuple):
    """Four axes in -1..1, before shaping: pitch (forward +), roll (right +), throttle
    (climb +, 0 at the centre), yaw (clockwise +)."""

    pitch: float
    roll: float
    throttle: float
    yaw: float


class StickSettings(NamedTuple):
    """What the parameters say (SI units, radians): full-stick speeds, rates and tilt; the
    dead zone and the expos (PX4's names in the module docstring)."""

    max_speed_mps: float = 10.0
    max_climb_mps: float = 3.0
    max_descent_mps: float = 1.5
    max_yaw_rate_radps: float = math.radians(150.0)
    max_tilt_rad: float = math.radians(35.0)
    deadzone: float = 0.1
    expo_xy: float = 0.6
    expo_z: float = 0.6
    expo_yaw: float = 0.6


class ManualCommand(NamedTuple):
    """What the sticks ask for: a horizontal velocity (POSCTL, m/s) or acceleration (ALTCTL,
    m/s^2) in NED, a vertical velocity (NED down, m/s) and a yaw rate (rad/s)."""

    horizontal_ne: tuple[float, float]
    down_mps: float
    yaw_rate_radps: float
    acceleration: bool  # True: ``horizontal_ne`` is an acceleration (ALTCTL)


def _axis(value: object, low: int = -1000) -> float:
    """One MANUAL_CONTROL axis in -1..1 (0..1 for ``low`` 0, the throttle); an unused or
    unreadable axis is centred."""
    if not isinstance(value, int) or value == _AXIS_UNUSED:
        return 0.0 if low < 0 else 0.5
    clamped = min(1000, max(low, value))
    return clamped / 1000.0


def sticks_of(x: object, y: object, z: object, r: object) -> Sticks:
    """The four axes of a MANUAL_CONTROL's ``x, y, z, r`` (module docstring)."""
    return Sticks(_axis(x), _axis(y), 2.0 * (_axis(z, 0) - 0.5), _axis(r))


def expo_deadzone(value: float, expo: float, deadzone: float) -> float:
    """PX4's stick shaping of one axis in -1..1: dead zone, then expo (module docstring); a
    value that is not finite is centred."""
    if not math.isfinite(value):
        return 0.0
    v = min(1.0, max(-1.0, value))
    dz = min(0.99, max(0.0, deadzone))
    e = min(1.0, max(0.0, expo))
    magnitude = abs(v)
    if magnitude <= dz:
        return 0.0
    s = math.copysign((magnitude - dz) / (1.0 - dz), v)
    return (1.0 - e) * s + e * s * s * s


def _shaped_xy(sticks: Sticks, settings: StickSettings) -> tuple[float, float]:
    forward = expo_deadzone(sticks.pitch, settings.expo_xy, settings.deadzone)
    right = expo_deadzone(sticks.roll, settings.expo_xy, settings.deadzone)
    length = math.hypot(forward, right)
    if length > 1.0:
        forward, right = forward / length, right / length
    return forward, right


def _vertical_and_yaw(sticks: Sticks, settings: StickSettings) -> tuple[float, float]:
    up = expo_deadzone(sticks.throttle, settings.expo_z, settings.deadzone)
    down = -up * (settings.max_climb_mps if up > 0.0 else settings.max_descent_mps)
    yaw_rate = expo_deadzone(sticks.yaw, settings.expo_yaw, settings.deadzone) * settings.max_yaw_rate_radps
    return down, yaw_rate


def _to_ned(forward: float, right: float, heading_rad: float) -> tuple[float, float]:
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return forward * c - right * s, forward * s + right * c


def position_command(sticks: Sticks, heading_rad: float, settings: StickSettings) -> ManualCommand:
    """POSCTL: the velocity, climb and yaw rate the sticks ask of a vehicle heading ``heading_rad``."""
    forward, right = _shaped_xy(sticks, settings)
    down, yaw_rate = _vertical_and_yaw(sticks, settings)
    vn, ve = _to_ned(forward * settings.max_speed_mps, right * settings.max_speed_mps, heading_rad)
    return ManualCommand((vn, ve), down, yaw_rate, False)


def altitude_command(sticks: Sticks, heading_rad: float, settings: StickSettings) -> ManualCommand:
    """ALTCTL: the acceleration of the tilt the sticks ask for (its direction in the heading
    frame, ``g tan`` of the tilt), the climb and the yaw rate."""
    forward, right = _shaped_xy(sticks, settings)
    down, yaw_rate = _vertical_and_yaw(sticks, settings)
    deflection = math.hypot(forward, right)
    if deflection == 0.0:
        return ManualCommand((0.0, 0.0), down, yaw_rate, True)
    accel = _G * math.tan(deflection * min(settings.max_tilt_rad, math.radians(80.0)))
    an, ae = _to_ned(forward / deflection * accel, right / deflection * accel, heading_rad)
    return ManualCommand((an, ae), down, yaw_rate, True)


def _stop_point(position: float, velocity: float, brake: float, lead_m: float) -> float:
    """Where an axis moving at ``velocity`` can stop at ``brake``, with room for the loop's
    reference: its jerk-limited ramp to ``brake`` and its lead ``lead_m`` on the vehicle."""
    speed = abs(velocity)
    return position + math.copysign(speed * (speed / (2.0 * brake) + STOP_RAMP_S) + min(speed, 1.0) * lead_m,
                                    velocity)


class ManualCarrot:
    """The target the sticks move (module docstring, "The carrot"); explicit memory, pure.

    Parameters
    ----------
    stop_lag_s : float, optional
        Loops that trail a moving point by a fixed time of its speed and have no braking
        profile (the omni-hex's: :data:`OMNI_LAG_S`) stop that far ahead of where they are
        told to, so a centred stick holds ``v stop_lag_s`` ahead of the vehicle; None (the
        planar path loop) takes the braking distance with room for its reference.
    """

    def __init__(self, stop_lag_s: float | None = None) -> None:
        self.stop_lag_s = stop_lag_s
        self.time_s: float | None = None  # of the last step; None: start from the vehicle
        self._ne = (0.0, 0.0)
        self._down = 0.0
        self._yaw = 0.0
        self._moving_xy = False
        self._moving_z = False
        self._speed_mps: float | None = None

    def reset(self) -> None:
        """Start again from the vehicle at the next step (entering the mode, on the ground)."""
        self.time_s = None

    def step(self, command: ManualCommand, now_s: float, position_ned_m: Vec3, velocity_ned_mps: Vec3,
             heading_rad: float) -> Waypoint:
        """Move the target by ``command`` to ``now_s`` for a vehicle at ``position_ned_m``
        moving at ``velocity_ned_mps`` heading ``heading_rad``; the waypoint to fly."""
        n, e, d = position_ned_m
        vn, ve, vd = velocity_ned_mps
        if self.time_s is None:
            # From the vehicle; a centred stick holds where it stops, not where it was.
            self._ne, self._down, self._yaw = (n, e), min(d, 0.0), heading_rad
            self._moving_xy = self._moving_z = True
            dt = 0.0
        else:
            dt = min(max(now_s - self.time_s, 0.0), _MAX_STEP_S)
        self.time_s = now_s
        speed_xy = self._horizontal(command, dt, (n, e), (vn, ve))
        speed_z = self._vertical(command.down_mps, dt, d, vd)
        self._turn(command.yaw_rate_radps, dt, heading_rad)
        speed = max(speed_xy, speed_z)
        return Waypoint((self._ne[0], self._ne[1], self._down), yaw_rad=self._yaw,
                        acceptance_radius_m=TARGET_RADIUS_M, speed_mps=speed if speed > 0.0 else None,
                        seq=-1)

    def _horizontal(self, command: ManualCommand, dt: float, here: tuple[float, float],
                    velocity: tuple[float, float]) -> float:
        cn, ce = command.horizontal_ne
        if command.acceleration:  # ALTCTL: no hold, pushed ahead of the vehicle by the tilt
            lead = 0.5 * ALTITUDE_LEAD_S * ALTITUDE_LEAD_S
            coast = ALTITUDE_LEAD_S * ALTITUDE_COAST
            self._ne = (here[0] + velocity[0] * coast + cn * lead, here[1] + velocity[1] * coast + ce * lead)
            self._moving_xy = False
            return math.hypot(velocity[0] + cn * ALTITUDE_LEAD_S, velocity[1] + ce * ALTITUDE_LEAD_S)
        speed = math.hypot(cn, ce)
        if speed > 0.0:
            n, e = self._ne[0] + cn * dt, self._ne[1] + ce * dt
            leash = speed * speed / (2.0 * BRAKE_MPS2) + LEASH_M
            lead_n, lead_e = n - here[0], e - here[1]
            lead = math.hypot(lead_n, lead_e)
            if lead > leash:
                n, e = here[0] + lead_n * leash / lead, here[1] + lead_e * leash / lead
            self._ne = (n, e)
            self._moving_xy = True
            return speed
        if self._moving_xy:  # just centred: stop where the vehicle can, and hold there
            lag = self.stop_lag_s
            if lag is not None:
                self._ne = (here[0] + velocity[0] * lag, here[1] + velocity[1] * lag)
            else:
                self._ne = (_stop_point(here[0], velocity[0], BRAKE_MPS2, STOP_LEAD_M),
                            _stop_point(here[1], velocity[1], BRAKE_MPS2, STOP_LEAD_M))
            self._moving_xy = False
        return 0.0

    def _vertical(self, down_mps: float, dt: float, here: float, velocity: float) -> float:
        if down_mps != 0.0:
            d = self._down + down_mps * dt
            leash = down_mps * down_mps / (2.0 * BRAKE_Z_MPS2) + LEASH_Z_M
            d = min(max(d, here - leash), here + leash)
            self._down = min(d, 0.0)
            self._moving_z = True
            return abs(down_mps)
        if self._moving_z:
            self._down = min(_stop_point(here, velocity, BRAKE_Z_MPS2, STOP_LEAD_Z_M), 0.0)
            self._moving_z = False
        return 0.0

    def _turn(self, yaw_rate: float, dt: float, heading: float) -> None:
        if yaw_rate == 0.0:
            return
        lead = math.remainder(self._yaw + yaw_rate * dt - heading, 2.0 * math.pi)
        lead = min(max(lead, -YAW_LEAD_RAD), YAW_LEAD_RAD)
        self._yaw = math.remainder(heading + lead, 2.0 * math.pi)
