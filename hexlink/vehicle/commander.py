"""The commander: arming, disarming and mode changes (after PX4's commander).

:meth:`Commander.change_mode` is the one place the mode is written, and it applies the
pause rule: leaving AUTO.MISSION while the mission is active pauses it. Every request
(a ground station's command, through :mod:`hexlink.vehicle.commands`, or the runner's own,
through the facade) returns an :class:`Outcome`; after every change of arming or mode the
commander has the navigator fly the mode in force, and applies the mode the navigator
returns when a flight ends in a hold.

Rules (the package docstring has them all):

- Arming is TEMPORARILY_REJECTED without a valid state or while ``preflight`` has a
  problem (the navigation filter's "Preflight Fail: ...": waiting can fix both) and DENIED
  in AUTO.MISSION without a flyable mission (the operator must act). Arming in
  AUTO.MISSION flies the mission at once; in AUTO.LOITER it waits on the ground.
  Disarming in the air is DENIED. :data:`FORCE_MAGIC` forces either; a forced arm in
  AUTO.MISSION without a flyable mission holds instead.
- Takeoff, land and return need the vehicle armed and a valid state.
- A mode already in force is accepted and changes nothing (retries, repeats), with one
  exception: AUTO.LOITER asked for during an orbit ends the orbit and holds where the
  vehicle is (:attr:`Commander.orbiting`; PX4 flies its orbit in a mode of its own, which a
  switch to AUTO.LOITER leaves; hexlink flies it in AUTO.LOITER).
- OFFBOARD is DENIED unless setpoints stream (:attr:`Commander.offboard_problem`, which
  :mod:`hexlink.vehicle.guided` sets: :mod:`hexlink.vehicle.offboard` has the rule); any
  other mode with a condition of its own (POSCTL and ALTCTL need MANUAL_CONTROL:
  :mod:`hexlink.vehicle.manual`) is DENIED while :attr:`Commander.mode_problems` says why.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.flight_plan import FlightProgress, PlanKind
from hexlink.params import Params
from hexlink.vehicle.land_detector import PREFLIGHT, LandDetector
from hexlink.vehicle.mission_progress import MissionEvent, MissionProgress, MissionState
from hexlink.vehicle.modes import Mode
from hexlink.vehicle.navigator import Navigator
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.state_watch import StateWatch

__all__ = ["FORCE_MAGIC", "MAX_TAKEOFF_M", "MIN_TAKEOFF_M", "Commander", "Outcome"]

FORCE_MAGIC = 21196
"""COMPONENT_ARM_DISARM param2 that skips the safety checks (PX4's and MAVLink's)."""
MIN_TAKEOFF_M = 0.5
"""Lowest takeoff altitude above home."""
MAX_TAKEOFF_M = 500.0

_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
_DENIED = mavlink2.MAV_RESULT_DENIED
_TEMP_REJECTED = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED


class Outcome(NamedTuple):
    """What a request came to: a MAV_RESULT, a sentence to say with it (or None), and
    messages that follow the ACK (the answers of requests for messages)."""

    result: int
    reason: str | None = None
    extra: tuple[Any, ...] = ()


def _no_problem() -> str | None:
    return None


class Commander:
    """Armed or not, the mode, and every request that changes them.

    Parameters
    ----------
    params : Params
        Reads MIS_TAKEOFF_ALT (AUTO.TAKEOFF's default), COM_DISARM_LAND and COM_DISARM_PRFLT.
    navigator : Navigator
        Flies the mode in force; owns the plan and the mission flown.
    progress : MissionProgress
        The mission state, for the pause rule (the navigator owns the rest of it).
    watch, land : StateWatch, LandDetector
        Whether the state is valid and the vehicle on the ground (arming checks).
    outbox : Outbox
        Where "Armed", "Disarmed" and the like are said.
    """

    def __init__(self, params: Params, navigator: Navigator, progress: MissionProgress,
                 watch: StateWatch, land: LandDetector, outbox: Outbox) -> None:
        self._params = params
        self._navigator = navigator
        self._progress = progress
        self._watch = watch
        self._land = land
        self._outbox = outbox
        self._armed = False
        self._mode = Mode.LOITER  # on the ground: "armed, motors idle, waiting"
        self.arming_checks: list[Callable[[], str | None]] = []
        """More reasons to refuse arming (each: one clause or None), skipped when forced (the
        battery's, :mod:`hexlink.vehicle.battery_monitor`)."""
        self.offboard_problem: Callable[[], str | None] = lambda: "OFFBOARD refused: no setpoint stream"
        """Why OFFBOARD would be refused now (a sentence), or None."""
        self.mode_problems: dict[str, Callable[[], str | None]] = {}
        """Per mode, why a switch to it would be refused now (a sentence), or None."""
        self.preflight: Callable[[], str | None] = _no_problem
        """Why the estimate forbids arming, one sentence, or None (the facade sets it)."""
        self.orbiting: Callable[[], bool] = lambda: False
        """Whether a DO_ORBIT is being flown (:mod:`hexlink.vehicle.guided` sets it)."""

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> str:
        return self._mode

    def arming_problem(self) -> str | None:
        """Why arming would be refused now (one clause), or None."""
        if not self._watch.valid:
            return "no valid vehicle state (is the plant running?)"
        preflight = self.preflight()
        if preflight is not None:
            return preflight
        if self._mode == Mode.MISSION and self._navigator.mission_problem is not None:
            return f"AUTO.MISSION cannot start: {self._navigator.mission_problem}"
        return self._extra_problem()

    def _extra_problem(self) -> str | None:
        for check in self.arming_checks:
            problem = check()
            if problem is not None:
                return problem
        return None

    def change_mode(self, mode: str) -> None:
        """Switch to ``mode``: the one place the mode changes. Leaving AUTO.MISSION while
        the mission is active pauses it (resuming flies on from the current item)."""
        if (self._mode == Mode.MISSION and mode != Mode.MISSION
                and self._progress.state is MissionState.ACTIVE):
            self._progress.apply(MissionEvent.PAUSE)
        self._mode = mode

    # -- requests ------------------------------------------------------------------------

    def arm(self, force: bool) -> Outcome:
        if self._armed:
            return Outcome(_ACCEPTED)
        if not force:
            if not self._watch.valid:
                return Outcome(_TEMP_REJECTED,
                               "Arming refused: no valid vehicle state (is the plant running?)")
            preflight = self.preflight()
            if preflight is not None:
                return Outcome(_TEMP_REJECTED, preflight)
            if self._mode == Mode.MISSION and self._navigator.mission_problem is not None:
                return Outcome(_DENIED, "Arming refused: AUTO.MISSION cannot start: "
                               f"{self._navigator.mission_problem}")
            problem = self._extra_problem()
            if problem is not None:
                return Outcome(_DENIED, f"Arming refused: {problem}")
        self._armed = True
        self._land.armed()
        if force:
            self._outbox.say("Armed (forced)", mavlink2.MAV_SEVERITY_NOTICE)
        else:
            self._outbox.say("Armed")
        if self._mode == Mode.MISSION and self._navigator.mission_problem is not None:
            self.change_mode(Mode.LOITER)  # forced: never fly a mission that cannot be flown
        self._fly()
        return Outcome(_ACCEPTED)

    def disarm(self, force: bool, text: str = "Disarmed") -> Outcome:
        if not self._armed:
            return Outcome(_ACCEPTED)
        if not force and self._watch.valid and not self._land.on_ground:
            return Outcome(_DENIED, "Disarming refused: the vehicle is in the air; land "
                           f"first, or force with param2 = {FORCE_MAGIC}")
        self._armed = False
        if self._progress.state is MissionState.ACTIVE:
            self._progress.apply(MissionEvent.PAUSE)
        if self._mode in (Mode.TAKEOFF, Mode.LAND, Mode.RTL):
            self.change_mode(Mode.LOITER)  # these end with the flight
        self._land.disarmed()
        if force:
            self._outbox.say(f"{text} (forced)", mavlink2.MAV_SEVERITY_NOTICE)
        else:
            self._outbox.say(text)
        self._fly()
        return Outcome(_ACCEPTED)

    def set_mode(self, mode: str) -> Outcome:
        if mode == self._mode:
            if mode == Mode.LOITER and self.orbiting():
                self._fly()  # MAVSDK's hold() during do_orbit: stop and hold, as PX4 leaves ORBIT
            return Outcome(_ACCEPTED)  # idempotent: retries and repeats change nothing
        if mode == Mode.MISSION:
            if self._navigator.mission_problem is not None:
                return Outcome(_DENIED,
                               f"AUTO.MISSION refused: {self._navigator.mission_problem}")
            self.change_mode(mode)
            if self._armed:
                self._follow(self._navigator.fly_mission(self._armed))
            return Outcome(_ACCEPTED)
        if mode == Mode.TAKEOFF:
            return self.takeoff(self._params.takeoff_altitude_m)
        if mode == Mode.OFFBOARD:
            problem = self.offboard_problem()
            if problem is not None:
                return Outcome(_DENIED, problem)
        check = self.mode_problems.get(mode)
        problem = None if check is None else check()
        if problem is not None:
            return Outcome(_DENIED, problem)
        if mode in (Mode.RTL, Mode.LAND):
            refusal = self.needs_flight(mode)
            if refusal is not None:
                return refusal
        self.change_mode(mode)
        self._fly()
        return Outcome(_ACCEPTED)

    def needs_flight(self, what: str) -> Outcome | None:
        """The refusal of ``what`` (a takeoff, a mode) if the vehicle cannot fly now."""
        if not self._armed:
            return Outcome(_DENIED, f"{what} refused: the vehicle is disarmed; arm first")
        if not self._watch.valid:
            return Outcome(_TEMP_REJECTED, f"{what} refused: no valid vehicle state")
        return None

    def takeoff(self, altitude_m: float) -> Outcome:
        """AUTO.TAKEOFF to ``altitude_m`` above home."""
        refusal = self.needs_flight("Takeoff")
        if refusal is not None:
            return refusal
        if not MIN_TAKEOFF_M <= altitude_m <= MAX_TAKEOFF_M:
            return Outcome(_DENIED, f"Takeoff refused: {altitude_m:.1f} m above home is "
                           f"outside {MIN_TAKEOFF_M:g}..{MAX_TAKEOFF_M:g} m")
        if self._mode == Mode.TAKEOFF and altitude_m == self._navigator.takeoff_altitude_m:
            return Outcome(_ACCEPTED)
        self._navigator.takeoff_altitude_m = altitude_m
        self.change_mode(Mode.TAKEOFF)
        self._fly()
        return Outcome(_ACCEPTED)

    def start_mission_from(self, first: int) -> Outcome:
        """AUTO.MISSION from item ``first``, afresh (MISSION_START, ``start_mission``)."""
        problem = self._navigator.mission_problem
        if problem is not None:
            return Outcome(_DENIED, f"Mission start refused: {problem}")
        if not 0 <= first < self._navigator.item_count:
            return Outcome(_DENIED, f"Mission start refused: there is no item {first}")
        self._navigator.restart_at(first)
        self.change_mode(Mode.MISSION)
        if self._armed:
            self._follow(self._navigator.fly_mission(self._armed))
        return Outcome(_ACCEPTED)

    # -- what the mission, the runner and the land detector report -----------------------

    def jump_to(self, seq: int, *, reset: bool = False) -> None:
        """Item ``seq`` (valid) was made current (DO_SET_MISSION_CURRENT, whose param2 is
        ``reset``, or MISSION_SET_CURRENT)."""
        self._follow(self._navigator.jump_to(seq, self._armed, self._mode, reset=reset))

    def on_mission_committed(self, count: int) -> None:
        self._follow(self._navigator.on_committed(count, self._armed, self._mode))

    def on_mission_cleared(self) -> None:
        self._follow(self._navigator.on_cleared(self._armed, self._mode))

    def on_progress(self, progress: FlightProgress) -> None:
        self._follow(self._navigator.on_progress(progress, self._armed))

    def check_auto_disarm(self, now_s: float, gcs_s: float | None = None) -> None:
        """Disarm once the land detector says it is time: ``COM_DISARM_LAND`` after a
        landing (sim time ``now_s``: the vehicle has been down that long), ``COM_DISARM_PRFLT``
        armed on the ground and never launched (ground-station time ``gcs_s``, ``now_s`` if
        None: the wait is for a person or a program outside the simulation)."""
        navigator = self._navigator
        preflight_s = self._params.disarm_preflight_s
        due = self._land.disarm_due(
            armed=self._armed, state_valid=self._watch.valid,
            landing=navigator.landing_intended(),
            idle=navigator.plan.kind in (PlanKind.IDLE, PlanKind.HOLD),
            now_s=now_s, delay_s=self._params.disarm_after_landing_s,
            preflight_delay_s=preflight_s, gcs_s=gcs_s)
        if due == PREFLIGHT:
            self.disarm(force=False, text=f"Not launched in {preflight_s:g} s: disarmed")
        elif due is not None:
            self.disarm(force=False, text="Landed: disarmed")

    # -- inside --------------------------------------------------------------------------

    def _fly(self) -> None:
        self._follow(self._navigator.fly_mode(self._mode, self._armed))

    def _follow(self, mode: str | None) -> None:
        """Apply the mode the navigator asked for (a flight that ended in a hold)."""
        if mode is not None:
            self.change_mode(mode)
