"""Whether the vehicle has a usable state: the last valid one, and when it was lost.

The state is invalid while ``observe`` gets None (or a state with a NaN, or of the wrong
shape), or when no state came for :data:`STATE_TIMEOUT_S`. Losing it and regaining it are
each said once (:class:`~hexlink.vehicle.outbox.Note`); the first valid state is not a
"regained". The last valid position is kept while the state is lost: plans built then
start from it (there is nothing better to fly without a state).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.state import VehicleState
from hexlink.vehicle.outbox import Note

__all__ = ["STATE_TIMEOUT_S", "StateWatch", "is_usable"]

STATE_TIMEOUT_S = 0.5
"""A state older than this is no longer valid."""


def is_usable(state: VehicleState | None) -> bool:
    """True for a state with 13 finite numbers (position, velocity, quaternion, rates)."""
    if state is None:
        return False
    try:
        values = (*state.position_ned_m, *state.velocity_ned_mps, *state.quaternion,
                  *state.body_rates_radps)
    except (TypeError, AttributeError):
        return False
    if len(values) != 13:
        return False
    # Every control step: a state of plain floats, each tested as it comes (x - x is 0.0 for
    # a finite float, NaN for NaN and inf); anything else takes the general test.
    for value in values:
        if type(value) is not float:
            return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)
        if value - value != 0.0:
            return False
    return True


class StateWatch:
    """The last valid vehicle state, whether it is still valid, and the notes to say."""

    def __init__(self) -> None:
        self._last_state: VehicleState | None = None
        self._valid = False
        self._time_s = -math.inf
        self._ever = False
        self._position: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def valid(self) -> bool:
        return self._valid

    @property
    def state(self) -> VehicleState | None:
        """The last valid state while it is valid; None otherwise."""
        return self._last_state if self._valid else None

    @property
    def position_ned_m(self) -> tuple[float, float, float]:
        """The last valid position (NED m about home); the origin before the first."""
        return self._position

    def accept(self, state: VehicleState, now_s: float) -> Note | None:
        """A usable state (:func:`is_usable`) at ``now_s``; says if it regains a lost one."""
        self._last_state = state
        self._time_s = now_s
        north, east, down = state.position_ned_m
        self._position = (float(north), float(east), float(down))
        if self._valid:
            return None
        self._valid = True
        regained = self._ever
        self._ever = True
        return Note("Vehicle state regained", mavlink2.MAV_SEVERITY_NOTICE) if regained else None

    def reject(self, why: str) -> Note | None:
        """The state is unusable (``why``, a clause); says so if it was valid."""
        if not self._valid:
            return None
        self._valid = False
        return Note(f"Vehicle state lost: {why}", mavlink2.MAV_SEVERITY_CRITICAL)

    def check(self, now_s: float) -> Note | None:
        """Lose the state if none came for :data:`STATE_TIMEOUT_S` before ``now_s``."""
        if self._valid and now_s - self._time_s > STATE_TIMEOUT_S:
            return self.reject("no vehicle state for 0.5 s")
        return None
