"""Mission progress: the one state machine behind MISSION_CURRENT's ``mission_state``.

One state (:class:`MissionState`, valued as MAVLink's MISSION_STATE enum) and one table of
legal transitions (:data:`TRANSITIONS`), in the manner of PX4's ``ArmStateMachine`` with its
``arming_transitions`` table: every change of the mission state is an event given to
:meth:`MissionProgress.apply`, nothing else writes the state, and an event the table does
not allow in the state in force is a bug in hexlink (:class:`IllegalTransition`, which is
not a :class:`~hexlink.errors.HexlinkError`: there is nothing the user could fix).

The events, and what the vehicle does that causes them:

- ``REPLACED``: a new mission was committed (upload or ``load_mission``): NOT_STARTED,
  whatever came before. ``CLEARED``: the mission is now empty: NO_MISSION.
- ``START``: the mission is started afresh from a chosen item (MISSION_START,
  ``start_mission``, DO_SET_MODE AUTO.MISSION after a completed mission, a new current
  item while a completed mission is in AUTO.MISSION): NOT_STARTED, until it is flown.
- ``ACTIVATE``: the vehicle flies the mission now, from the current item (armed in
  AUTO.MISSION); from ACTIVE too, when a new current item re-plans the flight. A
  completed mission must be started again first.
- ``PAUSE``: an active mission stops being flown (a disarm, or a mode other than
  AUTO.MISSION): PAUSED; flying it again resumes at the current item.
- ``COMPLETE``: the last item is done.
- ``RESET``: a completed mission gets a current item again without being flown
  (DO_SET_MISSION_CURRENT, MISSION_SET_CURRENT): PAUSED, so that AUTO.MISSION resumes
  there instead of restarting from item 0 (MAVLink's "reset mission", param2 of
  DO_SET_MISSION_CURRENT).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

from pymavlink.dialects.v20 import common as mavlink2

__all__ = ["TRANSITIONS", "IllegalTransition", "MissionEvent", "MissionProgress", "MissionState"]


class MissionState(enum.IntEnum):
    """Where the mission stands; the values are MAVLink's MISSION_STATE."""

    NO_MISSION = mavlink2.MISSION_STATE_NO_MISSION
    NOT_STARTED = mavlink2.MISSION_STATE_NOT_STARTED
    ACTIVE = mavlink2.MISSION_STATE_ACTIVE
    PAUSED = mavlink2.MISSION_STATE_PAUSED
    COMPLETE = mavlink2.MISSION_STATE_COMPLETE


class MissionEvent(enum.Enum):
    """What happened to the mission (see the module docstring)."""

    REPLACED = "replaced"
    CLEARED = "cleared"
    START = "start"
    ACTIVATE = "activate"
    PAUSE = "pause"
    COMPLETE = "complete"
    RESET = "reset"


_S = MissionState
_E = MissionEvent

TRANSITIONS: Mapping[tuple[MissionState, MissionEvent], MissionState] = {
    **{(state, _E.REPLACED): _S.NOT_STARTED for state in _S},
    **{(state, _E.CLEARED): _S.NO_MISSION for state in _S},
    **{(state, _E.START): _S.NOT_STARTED
       for state in (_S.NOT_STARTED, _S.ACTIVE, _S.PAUSED, _S.COMPLETE)},
    **{(state, _E.ACTIVATE): _S.ACTIVE for state in (_S.NOT_STARTED, _S.ACTIVE, _S.PAUSED)},
    (_S.ACTIVE, _E.PAUSE): _S.PAUSED,
    (_S.ACTIVE, _E.COMPLETE): _S.COMPLETE,
    (_S.COMPLETE, _E.RESET): _S.PAUSED,
}
"""(state, event) -> the next state; a pair that is not here is an illegal transition."""


class IllegalTransition(RuntimeError):
    """An event that :data:`TRANSITIONS` does not allow in the state in force (a bug)."""


class MissionProgress:
    """The mission state, changed only by :meth:`apply`; starts at NO_MISSION."""

    def __init__(self) -> None:
        self._state = MissionState.NO_MISSION

    @property
    def state(self) -> MissionState:
        return self._state

    def apply(self, event: MissionEvent) -> MissionState:
        """Take ``event``; returns the new state. Raises :class:`IllegalTransition` (and
        keeps the state) if the table does not allow it now."""
        try:
            self._state = TRANSITIONS[self._state, event]
        except KeyError:
            raise IllegalTransition(
                f"mission event {event.name} is not allowed in state {self._state.name}"
            ) from None
        return self._state
