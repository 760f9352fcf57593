"""On-ground detection, "has flown" and the auto-disarm timer (after PX4's land detector).

Inputs are explicit (a valid state, whether the vehicle is armed, the time in seconds);
outputs are :attr:`LandDetector.on_ground`, :attr:`LandDetector.has_flown` and
:meth:`LandDetector.disarm_due` (which of the two auto-disarms is due, if one is). No
MAVLink, no clock.

- On the ground: within :data:`GROUND_TOLERANCE_M` of the ground plane (down = 0, the flat
  ground at home) and slower than :data:`GROUND_SPEED_MPS`, for :data:`GROUND_DEBOUNCE_S`;
  or, while the vehicle is flown onto the ground (``descending``: a landing, or a last
  waypoint on the ground as the target), landed by the evidence of ground contact
  (:mod:`hexlink.ground_contact`: thrust well under hover, or the estimate in the band, and
  no motion, through its three stages), whatever the estimated height says: a vehicle flying on an estimate that
  puts it half a metre up is down all the same, and is disarmed after its landing; the
  evidence then holds, disarmed too, until it fails (thrust up, or motion). Leaving the band
  without that evidence is "in the air" at once. The vehicle starts on the ground.
- Has flown: seen in the air while armed, or armed in the air. Only a vehicle that has
  flown (or that is landing on purpose) is disarmed automatically, so arming on the
  ground and waiting never ends in a disarm.
- Auto-disarm after a landing (:data:`LANDED`): due once the vehicle has wanted it for the
  whole delay (``COM_DISARM_LAND``) without a break.
- Auto-disarm before a launch (:data:`PREFLIGHT`, PX4's ``COM_DISARM_PRFLT``): armed on the
  ground, not flown since arming and with nothing to fly, for the whole pre-flight delay
  (a delay <= 0 disables it). One timer serves both; it restarts when the reason changes.
  The landed delay runs on sim time (how long the vehicle has been down), the pre-flight
  one on the ground-station clock when one is given (how long nobody launched it: README,
  "Time").
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence

from hexlink.ground_contact import CONTACT_START, GROUND_BAND_M, contact_step
from hexlink.ground_contact import LANDED as CONTACT_LANDED
from hexlink.state import VehicleState

__all__ = ["GROUND_DEBOUNCE_S", "GROUND_SPEED_MPS", "GROUND_TOLERANCE_M", "LANDED", "PREFLIGHT",
           "LandDetector"]

GROUND_TOLERANCE_M = GROUND_BAND_M
"""Within this of down = 0 counts as on the ground (0.15 m, the ground-contact rule's band)."""
GROUND_SPEED_MPS = 0.3
"""And slower than this (the norm of the NED velocity)."""
GROUND_DEBOUNCE_S = 0.3
"""For this long without a break."""
LANDED = "landed"
"""An auto-disarm after a landing (``COM_DISARM_LAND``)."""
PREFLIGHT = "preflight"
"""An auto-disarm of a vehicle armed on the ground and never launched (``COM_DISARM_PRFLT``)."""


class LandDetector:
    """Whether the vehicle is on the ground, whether it has flown, and when to disarm.

    ``hover_thrust_n``: the collective thrust, N, that holds the airframe still
    (:func:`hexlink.ground_contact.hover_thrust_n`); None turns the ground-contact evidence
    off (the height test alone, as for the omni-hex).
    """

    def __init__(self, hover_thrust_n: float | None = None) -> None:
        self._hover_n = hover_thrust_n
        self._contact = CONTACT_START
        self._on_ground = True  # the vehicle starts landed at home
        self._ground_since_s: float | None = None
        self._has_flown = False
        self._disarm_since_s: float | None = None
        self._disarm_reason: str | None = None

    @property
    def on_ground(self) -> bool:
        return self._on_ground

    @property
    def has_flown(self) -> bool:
        """Seen in the air since it was armed (or armed in the air)."""
        return self._has_flown

    def update(self, state: VehicleState, armed: bool, now_s: float, thrusts_n: Sequence[float] = (),
               *, descending: bool = False) -> None:
        """Take one valid state (NED metres, m/s) at ``now_s``, with the thrusts (N, one per
        rotor) commanded on it and whether the vehicle is being flown onto the ground."""
        # The evidence is looked for while the vehicle is flown onto the ground, and once
        # found it holds (disarmed too: motors off and still) until it fails.
        if self._hover_n is not None and ((descending and armed) or self._contact.stage == CONTACT_LANDED):
            collective = 0.0
            for thrust in thrusts_n:
                collective += thrust
            self._contact = contact_step(self._contact, now_s, collective / self._hover_n, state.position_ned_m[2],
                                         state.velocity_ned_mps, state.body_rates_radps)
        else:
            self._contact = CONTACT_START
        down = state.position_ned_m[2]
        velocity = state.velocity_ned_mps
        speed = math.sqrt(sum(map(operator.mul, velocity, velocity)))  # the sum of the squares
        if down > -GROUND_TOLERANCE_M and speed < GROUND_SPEED_MPS:
            if self._ground_since_s is None:
                self._ground_since_s = now_s
            if not self._on_ground and now_s - self._ground_since_s >= GROUND_DEBOUNCE_S:
                self._on_ground = True
        elif self._contact.stage == CONTACT_LANDED:
            self._ground_since_s = None
            self._on_ground = True  # down by the evidence, wherever the estimate puts it
        else:
            self._ground_since_s = None
            self._on_ground = False
            if armed:
                self._has_flown = True

    def armed(self) -> None:
        """The vehicle was just armed: it has flown only if it is in the air already."""
        self._has_flown = not self._on_ground
        self._disarm_since_s = None
        self._disarm_reason = None

    def disarmed(self) -> None:
        self._disarm_since_s = None
        self._disarm_reason = None

    def disarm_due(self, *, armed: bool, state_valid: bool, landing: bool, idle: bool,
                   now_s: float, delay_s: float, preflight_delay_s: float = 0.0,
                   gcs_s: float | None = None) -> str | None:
        """Which auto-disarm is due, :data:`LANDED` or :data:`PREFLIGHT`, or None.

        Armed with a valid state and on the ground: :data:`LANDED` after ``delay_s`` s of
        ``landing`` (a landing is what is being flown) or, after a flight, ``idle`` (nothing
        is being flown, or a hold); :data:`PREFLIGHT` after ``preflight_delay_s`` s of
        ``idle`` without a flight since arming (``preflight_delay_s`` <= 0: never), timed
        on ``gcs_s`` (``now_s`` if None).
        """
        reason = None
        delay = delay_s
        if armed and state_valid and self._on_ground:
            if landing or (self._has_flown and idle):
                reason = LANDED
            elif idle and not self._has_flown and preflight_delay_s > 0.0:
                reason, delay = PREFLIGHT, preflight_delay_s
        if reason != self._disarm_reason:
            self._disarm_since_s = None
            self._disarm_reason = reason
        if reason is None:
            return None
        clock = gcs_s if reason == PREFLIGHT and gcs_s is not None else now_s
        if self._disarm_since_s is None:
            self._disarm_since_s = clock
        return reason if clock - self._disarm_since_s >= delay else None
