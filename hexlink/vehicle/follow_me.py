"""AUTO.FOLLOW_TARGET (MAVSDK's Follow Me) wired to the other parts (sans-IO).

:class:`FollowMe` takes FOLLOW_TARGET in any mode (the estimate is kept warm), and in
AUTO.FOLLOW_TARGET moves the point of :class:`~hexlink.vehicle.follow_target.FollowGeometry`
after every control step, in a plan of kind OFFBOARD that the runner retargets whenever it
moved :data:`~hexlink.vehicle.offboard.MOVE_M` (:mod:`hexlink.vehicle.follow_target` has
the rules it flies by).

- The switch needs no target (MAVSDK sends one only once the HEARTBEAT shows the mode);
  without one, and whenever the target is lost (no report for 3 s), the vehicle holds where
  it is, saying so once ("Follow target lost: holding"), and follows again, saying so, at
  the next report. Disarmed, or on the ground without a target, the plan is idle; with a
  target it climbs to the follow height first.
- Timing (README, "Time"): whether the target is lost is a ground station's silence, on
  the ground-station clock (wall time in the pair); the track itself is kept on sim time,
  with the flight, so that the target's speed and the lead that keeps up with it are what
  the vehicle flies (at ``--speed 4`` a target walking 2 m/s of wall time moves 0.5 m/s of
  sim time).
- A report farther from home than ``MIS_DIST_1WP`` is ignored, as DO_REPOSITION's point
  is refused there (:mod:`hexlink.vehicle.guided`). A report that is ignored says why in a
  STATUSTEXT, at most every :data:`~hexlink.vehicle.offboard.NOTE_PERIOD_S`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.flight_plan import PlanKind, Waypoint
from hexlink.params import Params
from hexlink.vehicle.commander import Commander
from hexlink.vehicle.follow_target import (
    OMNI_FOLLOW_LAG_S,
    STALE_S,
    FollowGeometry,
    FollowSettings,
    TargetEstimator,
    target_fix,
)
from hexlink.vehicle.land_detector import LandDetector
from hexlink.vehicle.modes import Mode
from hexlink.vehicle.navigator import Navigator
from hexlink.vehicle.offboard import NOTE_PERIOD_S, Offboard
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.state_watch import StateWatch
from hexlink.vehicle.sticks import TARGET_RADIUS_M

__all__ = ["FOLLOW_MESSAGES", "FollowMe"]

FOLLOW_MESSAGES = frozenset({"FOLLOW_TARGET"})
"""The messages :meth:`FollowMe.on_message` takes."""


class FollowMe:
    """FOLLOW_TARGET and AUTO.FOLLOW_TARGET (module docstring).

    Parameters
    ----------
    params, commander, navigator, watch, land, outbox
        The vehicle's parts this one reads and drives.
    clocks : (callable, callable)
        Sim time and the ground-station clock of the call the vehicle is in (s).
    omni : bool
        The omni-hex's loops fly it (their lag behind a moving point:
        :class:`~hexlink.vehicle.follow_target.FollowGeometry`).
    """

    def __init__(self, params: Params, commander: Commander, navigator: Navigator, watch: StateWatch,
                 land: LandDetector, outbox: Outbox,
                 clocks: tuple[Callable[[], float], Callable[[], float]], *, omni: bool = False) -> None:
        self._params = params
        self._commander = commander
        self._navigator = navigator
        self._watch = watch
        self._land = land
        self._outbox = outbox
        self._now, self._gcs_now = clocks
        self.estimator = TargetEstimator()
        self.last_report_s: float | None = None
        """Ground-station time of the last report taken; None before the first."""
        self._geometry = FollowGeometry(OMNI_FOLLOW_LAG_S, braking=False) if omni else FollowGeometry()
        self.taken = 0
        self.ignored = 0
        self._last_note_s = -math.inf
        self._flying = False  # the last target was made in AUTO.FOLLOW_TARGET
        self._hold: Waypoint | None = None  # where the vehicle holds without a target
        navigator.carrots[Mode.FOLLOW_TARGET] = self._target

    def on_message(self, msg: Any, now_s: float, gcs_s: float) -> bool:
        """One FOLLOW_TARGET at sim time ``now_s``, ground-station time ``gcs_s``; True if
        it was taken."""
        try:
            fix = target_fix(msg, self._navigator.home)
        except (TypeError, ValueError, OverflowError):
            fix = "its fields cannot be read"
        limit = self._params.feasibility_limits().first_waypoint_max_m
        if not isinstance(fix, str) and limit > 0.0 and math.hypot(*fix.position_ned_m[:2]) > limit:
            fix = (f"it is {math.hypot(*fix.position_ned_m[:2]):.0f} m from home, beyond MIS_DIST_1WP "
                   f"({limit:g} m)")
        if isinstance(fix, str):
            self.ignored += 1
            if gcs_s - self._last_note_s >= NOTE_PERIOD_S or gcs_s < self._last_note_s:
                self._last_note_s = gcs_s
                self._outbox.say(f"FOLLOW_TARGET ignored: {fix}", mavlink2.MAV_SEVERITY_WARNING)
            return False
        if self._lost(gcs_s):
            self.estimator.reset()  # a target found again starts afresh
        self.estimator.update(fix, now_s, self._params.get("FLW_TGT_RS"))
        self.last_report_s = gcs_s
        self.taken += 1
        return True

    def _lost(self, gcs_s: float) -> bool:
        """No target, or none reported for STALE_S of the ground-station clock."""
        return self.last_report_s is None or not 0.0 <= gcs_s - self.last_report_s <= STALE_S

    def follow(self, now_s: float) -> None:
        """Move the point after each state in AUTO.FOLLOW_TARGET (armed): a new plan when it
        moved materially; idle on the ground without a target."""
        commander = self._commander
        if commander.mode != Mode.FOLLOW_TARGET or not commander.armed:
            self._flying = False
            return
        plan = self._navigator.plan
        target = self._target()
        if target is None:
            if plan.kind == PlanKind.OFFBOARD and self._land.on_ground:
                self._navigator.fly_mode(commander.mode, commander.armed)
            return
        if (plan.kind != PlanKind.OFFBOARD or len(plan.waypoints) != 1
                or Offboard.moved(target, plan.waypoints[0])):
            self._navigator.fly_offboard(commander.armed, target)

    def settings(self) -> FollowSettings:
        get = self._params.get
        return FollowSettings(get("FLW_TGT_HT"), get("FLW_TGT_DST"), math.radians(get("FLW_TGT_FA")),
                              get("FLW_TGT_RS"), int(get("FLW_TGT_ALT_M")), get("FLW_TGT_MAX_VEL"))

    def _target(self) -> Waypoint | None:
        """The point to fly now (None: no state, or on the ground without a target)."""
        state = self._watch.state
        if state is None or self._commander.mode != Mode.FOLLOW_TARGET:
            return None
        if not self._flying:
            self._flying = True
            self._geometry.reset()
            self._hold = None
            if self._lost(self._gcs_now()):
                self._outbox.say("Follow Me: no target yet, holding")
                self._hold = self._hold_here(state.position_ned_m)
        estimate = None if self._lost(self._gcs_now()) else self.estimator.estimate(self._now())
        if estimate is None:
            if self._hold is None:
                self._outbox.say("Follow target lost: holding", mavlink2.MAV_SEVERITY_WARNING)
                self._hold = self._hold_here(state.position_ned_m)
            if self._land.on_ground:
                return None
            return self._hold
        if self._hold is not None:
            self._outbox.say("Follow target found: following")
            self._hold = None
            self._geometry.reset()
        position, velocity = estimate
        return self._geometry.step(position, velocity, state.position_ned_m, self._now(), self.settings())

    @staticmethod
    def _hold_here(position_ned_m: tuple[float, float, float]) -> Waypoint:
        n, e, d = position_ned_m
        return Waypoint((n, e, min(d, 0.0)), acceptance_radius_m=TARGET_RADIUS_M, seq=-1)
