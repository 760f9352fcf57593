"""The navigator: what to fly for the mode in force, and the mission's progress through it.

:class:`Navigator` owns the :class:`~hexlink.flight_plan.FlightPlan` (a new epoch whenever
it changes), the home, the mission's waypoints (:mod:`hexlink.navigation` builds every
plan) and the reports of the mission flown: MISSION_ITEM_REACHED for every item in order
(DO_ items when the vehicle passes them), the current item, and the mission's state
(:mod:`hexlink.vehicle.mission_progress`). It never arms or changes the mode: it takes
``armed`` and ``mode`` as arguments, and when a flight ends in a hold (a mission that ends
in the air, a takeoff done, a mission replaced or cleared under a flying vehicle) it returns
the mode to switch to, AUTO.LOITER, for the commander to apply.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.flight_plan import IDLE_PLAN, FlightPlan, FlightProgress, PlanKind, Waypoint
from hexlink.mission.feasibility import GROUND_LEVEL_M
from hexlink.mission.items import (
    MAV_CMD_DO_SET_HOME,
    MAV_CMD_NAV_TAKEOFF,
    Mission,
    MissionError,
    MissionItem,
    item_position_ned,
)
from hexlink.mission.transfer import MissionTransfer
from hexlink.mission_flow import cap_vertical_speed, mission_flow
from hexlink.navigation import (
    NavSettings,
    ends_on_ground,
    hold_plan,
    land_plan,
    return_plan_to,
    takeoff_plan,
)
from hexlink.params import Params
from hexlink.vehicle.flow_tracker import FlowTracker
from hexlink.vehicle.land_detector import LandDetector
from hexlink.vehicle.mission_progress import MissionEvent, MissionProgress, MissionState
from hexlink.vehicle.modes import Mode
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.state_watch import StateWatch

__all__ = ["Navigator"]

_NO_MISSION = "there is no mission; upload one first"
# The legs a DO_CHANGE_SPEED command speeds up or slows down (not takeoffs, landings).
_HORIZONTAL_COMMANDS = frozenset({mavlink2.MAV_CMD_NAV_WAYPOINT, mavlink2.MAV_CMD_NAV_LOITER_TIME,
                                  mavlink2.MAV_CMD_NAV_LOITER_UNLIM, mavlink2.MAV_CMD_NAV_LOITER_TURNS})


class Navigator:
    """Plans for each mode, and the mission flown (see the module docstring).

    Parameters
    ----------
    airframe_kind : str
        Only the omni-hex flies attitude waypoints.
    home : (lat_deg, lon_deg, alt_amsl_m)
        The local NED origin the mission is flown about.
    params, transfer, progress, watch, land, outbox
        The vehicle's parts this one reads (settings, the mission and its current item,
        the mission state, the last position, whether on the ground) and writes (the
        current item, the mission state, messages).
    """

    def __init__(self, airframe_kind: str, home: tuple[float, float, float], params: Params,
                 transfer: MissionTransfer, progress: MissionProgress, watch: StateWatch,
                 land: LandDetector, outbox: Outbox) -> None:
        self._attitude_items = airframe_kind == "omni-hex"
        self._home = (float(home[0]), float(home[1]), float(home[2]))
        self._params = params
        self._transfer = transfer
        self._progress = progress
        self._watch = watch
        self._land = land
        self._outbox = outbox
        self.takeoff_altitude_m = params.takeoff_altitude_m
        """Above home: the target of AUTO.TAKEOFF (the commander sets it)."""
        self._plan: FlightPlan = IDLE_PLAN
        self._reached = 0  # waypoints of the current plan reached, as the runner said
        self._processed = 0  # of those, the ones turned into MISSION_ITEM_REACHED
        self._waypoints: tuple[Waypoint, ...] = ()
        self._mission_problem: str | None = _NO_MISSION
        self._tracker = FlowTracker(transfer, outbox, self._do_item)
        self.home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
        """Where a return goes, about the local origin (DO_SET_HOME in flight moves it)."""
        self.rally_ned_m: tuple[tuple[float, float, float], ...] = ()
        """Rally points about the local origin: a return goes to the nearest of them and home."""
        self.offboard_target: Callable[[], Waypoint | None] = lambda: None
        """The OFFBOARD target now (:mod:`hexlink.vehicle.guided` sets it)."""
        self.carrots: dict[str, Callable[[], Waypoint | None]] = {}
        """Per mode flown as a moving target (POSCTL, ALTCTL: :mod:`hexlink.vehicle.manual`;
        AUTO.FOLLOW_TARGET: :mod:`hexlink.vehicle.follow_me`), its target now; None: nothing
        to fly yet (idle on the ground, else a hold where the vehicle is)."""
        self.breach_return_ned_m: tuple[float, float, float] | None = None
        """Where the next return goes instead of home and the rally points (a geofence
        breach's return point, :mod:`hexlink.vehicle.fence_guard`); the next plan made
        forgets it, whatever its mode."""
        self.mission_speed_mps: float | None = None
        """DO_CHANGE_SPEED's (the command's) speed of the mission's horizontal legs; None: theirs.
        A mission started again or replaced forgets it."""

    @property
    def tracker(self) -> FlowTracker:
        """The mission's flow as flown (its ``utc_s`` clock is the vehicle's to set)."""
        return self._tracker

    # -- what the rest of the vehicle reads ----------------------------------------------

    @property
    def plan(self) -> FlightPlan:
        return self._plan

    @property
    def home(self) -> tuple[float, float, float]:
        return self._home

    @property
    def item_count(self) -> int:
        """Items in the committed mission."""
        return len(self._transfer.mission)

    @property
    def current_seq(self) -> int:
        return self._transfer.current_seq

    @property
    def mission_problem(self) -> str | None:
        """Why the committed mission cannot be flown (a clause), or None."""
        return self._mission_problem

    def landing_intended(self) -> bool:
        """True while a landing is flown: AUTO.LAND, or a touchdown point as the target."""
        if self._plan.kind == PlanKind.LAND:
            return True
        target = self._target_waypoint()
        return (self._plan.kind in (PlanKind.RETURN, PlanKind.MISSION) and target is not None
                and target.landing)

    def descending_to_ground(self) -> bool:
        """True while the vehicle is flown onto the ground: a landing (:meth:`landing_intended`)
        or the plan's last waypoint, on the ground, as the target (the land detector takes
        ground contact as landed only then, as PX4's needs a commanded descent)."""
        if self.landing_intended():
            return True
        waypoints = self._plan.waypoints
        return (self._plan.kind != PlanKind.IDLE and bool(waypoints) and self._reached >= len(waypoints) - 1
                and waypoints[-1].position_ned_m[2] >= -GROUND_LEVEL_M)

    def climbing(self) -> bool:
        """True while a takeoff is flown: AUTO.TAKEOFF, or a NAV_TAKEOFF item as the target."""
        target = self._target_waypoint()
        return self._plan.kind == PlanKind.TAKEOFF or (
            self._plan.kind == PlanKind.MISSION and target is not None
            and target.command == MAV_CMD_NAV_TAKEOFF)

    # -- home and mission ----------------------------------------------------------------

    def set_home(self, home: tuple[float, float, float]) -> None:
        """A new local origin; the mission's waypoints follow it."""
        home = (float(home[0]), float(home[1]), float(home[2]))
        self.home_ned_m = (0.0, 0.0, 0.0)
        if home != self._home:
            self._home = home
            self._load_waypoints()

    def on_committed(self, count: int, armed: bool, mode: str) -> str | None:
        """A new mission of ``count`` items replaced the old one (the atomic rule: a flying
        mission switches to it at item 0, or holds if it cannot be flown)."""
        flying = self._flying_mission(armed, mode)
        self._load_waypoints()
        self.mission_speed_mps = None
        self._progress.apply(MissionEvent.REPLACED)
        if self._mission_problem is not None:
            self._outbox.say(f"Mission of {count} items stored but not flyable: "
                             f"{self._mission_problem}", mavlink2.MAV_SEVERITY_WARNING)
            if flying:
                self._outbox.say("New mission cannot be flown: holding",
                                 mavlink2.MAV_SEVERITY_WARNING)
                return self._hold_here(armed)
            return None
        if flying:
            self._outbox.say(f"New mission of {count} items: flying it from item 0",
                             mavlink2.MAV_SEVERITY_NOTICE)
            return self.fly_mission(armed)
        self._outbox.say(f"Mission of {count} items received")
        return None

    def on_cleared(self, armed: bool, mode: str) -> str | None:
        """The mission was cleared: a flying mission holds."""
        flying = self._flying_mission(armed, mode)
        self._load_waypoints()
        self._progress.apply(MissionEvent.CLEARED)
        if flying:
            self._outbox.say("Mission cleared: holding", mavlink2.MAV_SEVERITY_NOTICE)
            return self._hold_here(armed)
        return None

    def restart_at(self, first: int) -> None:
        """Make ``first`` (a valid item) current and the mission not started."""
        self._transfer.set_current(first)
        self._tracker.go_to(first)
        self._progress.apply(MissionEvent.START)
        self.mission_speed_mps = None

    def jump_to(self, seq: int, armed: bool, mode: str, *, reset: bool = False) -> str | None:
        """Item ``seq`` (valid) was asked for: fly from it if the mission is being flown;
        ``reset`` (or not flying) makes a completed mission resumable there."""
        if reset and self._progress.state is MissionState.COMPLETE:
            self._progress.apply(MissionEvent.RESET)
        self._transfer.set_current(seq)
        self._tracker.go_to(seq)
        if mode == Mode.MISSION and armed and self._mission_problem is None:
            if self._progress.state is MissionState.COMPLETE:
                self._progress.apply(MissionEvent.START)
            return self.fly_mission(armed)
        if self._progress.state is MissionState.COMPLETE:
            self._progress.apply(MissionEvent.RESET)
        return None

    # -- flying --------------------------------------------------------------------------

    def fly_mode(self, mode: str, armed: bool) -> str | None:
        """Set the plan for ``mode``, from where the vehicle is (idle when disarmed)."""
        breach_return, self.breach_return_ned_m = self.breach_return_ned_m, None
        if not armed:
            self._set_plan(PlanKind.IDLE, armed)
            return None
        position = self._watch.position_ned_m
        if mode == Mode.MISSION:
            return self.fly_mission(armed)
        if mode == Mode.LOITER:
            if self._land.on_ground:
                self._set_plan(PlanKind.IDLE, armed)
            else:
                self._set_plan(PlanKind.HOLD, armed, hold_plan(position, self._nav()))
        elif mode == Mode.TAKEOFF:
            self._set_plan(PlanKind.TAKEOFF, armed, takeoff_plan(
                position, self.takeoff_altitude_m, self._nav()))
        elif mode == Mode.RTL:
            destination = breach_return if breach_return is not None else self.return_destination(position)
            self._set_plan(PlanKind.RETURN, armed, return_plan_to(position, destination, self._nav()))
        elif mode == Mode.LAND:
            self._set_plan(PlanKind.LAND, armed, land_plan(position, self._nav()))
        elif mode == Mode.OFFBOARD:
            target = self.offboard_target()
            self._set_plan(PlanKind.OFFBOARD, armed, (target,) if target is not None
                           else hold_plan(position, self._nav()))
        elif mode in self.carrots:
            target = self.carrots[mode]()
            if target is None and self._land.on_ground:
                self._set_plan(PlanKind.IDLE, armed)
            else:
                self._set_plan(PlanKind.OFFBOARD, armed, (target,) if target is not None
                               else hold_plan(position, self._nav()))
        return None

    def fly_offboard(self, armed: bool, target: Waypoint) -> None:
        """A moving target moved (OFFBOARD's, or a carrot's: :attr:`carrots`): a new plan of
        kind OFFBOARD (the runner retargets its controller)."""
        self._set_plan(PlanKind.OFFBOARD, armed, (target,))

    def move_home(self, north_m: float, east_m: float, text: str) -> None:
        """Returns go to (``north_m``, ``east_m``) on the ground from now on (DO_SET_HOME as a
        mission item or a command, SET_HOME_POSITION); the local origin stays. Says ``text``."""
        self.home_ned_m = (float(north_m), float(east_m), 0.0)
        self._outbox.say(text)

    def move_home_here(self, text: str) -> None:
        """:meth:`move_home` to below the vehicle."""
        north, east, _ = self._watch.position_ned_m
        self.move_home(north, east, text)

    def steer(self, armed: bool, waypoints: Sequence[Waypoint]) -> None:
        """A hold somewhere else (DO_REPOSITION, DO_ORBIT): fly ``waypoints``, then hold."""
        self._set_plan(PlanKind.HOLD, armed, waypoints, restart=True)

    def fly_mission(self, armed: bool) -> str | None:
        """Fly the (flyable) mission from the current item; a completed one from item 0."""
        if self._progress.state is MissionState.COMPLETE:
            self.restart_at(0)
        tracker = self._tracker
        tracker.resume()
        tracker.enter()
        self._progress.apply(MissionEvent.ACTIVATE)
        if tracker.finished:
            return self._finish_mission(armed)
        cruise = max(self._params.get("PATH_CRUISE"), self._params.get("LEL_VMAX"))
        position = self._watch.position_ned_m
        waypoints = tracker.plan(position, self._nav(), cruise)
        if self.mission_speed_mps is not None:
            waypoints = self._at_mission_speed(waypoints, position, cruise)
        self._set_plan(PlanKind.MISSION, armed, waypoints, restart=True)
        return None

    def _at_mission_speed(self, waypoints: Sequence[Waypoint], position, cruise: float) -> tuple[Waypoint, ...]:
        """The horizontal legs at :attr:`mission_speed_mps`, the vertical limits kept."""
        speed = self.mission_speed_mps
        out = tuple(dataclasses.replace(wp, speed_mps=speed)
                    if wp.command in _HORIZONTAL_COMMANDS and not wp.landing else wp for wp in waypoints)
        nav = self._nav()
        return cap_vertical_speed(out, position, [nav.max_climb_mps] * len(out),
                                  [nav.max_descent_mps] * len(out), cruise)

    def return_destination(self, position) -> tuple[float, float, float]:
        """Where a return from ``position`` goes: the nearest of home and the rally points
        (PX4's RTL_TYPE 0 with rally points), horizontally."""
        best = self.home_ned_m
        for point in self.rally_ned_m:
            if (math.hypot(point[0] - position[0], point[1] - position[1])
                    < math.hypot(best[0] - position[0], best[1] - position[1])):
                best = point
        return best

    def on_progress(self, progress: FlightProgress, armed: bool) -> str | None:
        """How far the runner got: items reached, the end of a mission or takeoff."""
        plan = self._plan
        if progress.epoch != plan.epoch or not plan.armed:
            return None
        count = len(plan.waypoints)
        reached = count if progress.done else max(0, min(int(progress.reached), count))
        self._reached = max(self._reached, reached)
        if plan.kind == PlanKind.MISSION:
            while self._processed < self._reached:
                i = self._processed
                self._processed += 1
                if self._tracker.reached(i, i == count - 1) == "refly":
                    return self.fly_mission(armed)
            if (progress.done and self._progress.state is MissionState.ACTIVE
                    and self._tracker.finished):
                return self._finish_mission(armed)
        elif plan.kind == PlanKind.TAKEOFF and progress.done:
            self._outbox.say("Takeoff complete: holding")
            self._set_plan(PlanKind.HOLD, armed, hold_plan(
                plan.waypoints[-1].position_ned_m, self._nav()))
            return Mode.LOITER
        return None

    # -- inside --------------------------------------------------------------------------

    def _nav(self) -> NavSettings:
        return self._params.nav_settings()

    def _set_plan(self, kind: str, armed: bool, waypoints: Sequence[Waypoint] = (), *,
                  restart: bool = False) -> None:
        """Replace the plan (new epoch) unless it would be the same; ``restart`` forces a
        new epoch, for "fly this from the start" even when the waypoints are the same."""
        waypoints = tuple(waypoints)
        plan = self._plan
        if (not restart and plan.kind == kind and plan.armed == armed
                and plan.waypoints == waypoints):
            return
        self._plan = FlightPlan(plan.epoch + 1, kind, armed, waypoints)
        self._reached = 0
        self._processed = 0

    def _flying_mission(self, armed: bool, mode: str) -> bool:
        return armed and mode == Mode.MISSION and self._progress.state is MissionState.ACTIVE

    def _hold_here(self, armed: bool) -> str:
        self.fly_mode(Mode.LOITER, armed)
        return Mode.LOITER

    def _target_waypoint(self) -> Waypoint | None:
        waypoints = self._plan.waypoints
        if not waypoints:
            return None
        return waypoints[min(self._reached, len(waypoints) - 1)]

    def _load_waypoints(self) -> None:
        items = self._transfer.mission
        self._waypoints = ()
        self._tracker.load(mission_flow(Mission()))
        if not items:
            self._mission_problem = _NO_MISSION
            return
        try:
            flow = mission_flow(Mission(items, self._home), attitude_items=self._attitude_items)
        except MissionError as exc:
            self._mission_problem = str(exc)
            return
        self._mission_problem = None
        self._waypoints = tuple(step.waypoint for step in flow.steps)
        self._tracker.load(flow)

    def _do_item(self, seq: int, item: MissionItem) -> None:
        """A DO_ item that acts when passed: DO_SET_HOME (param 1 = 1: here)."""
        if item.command != MAV_CMD_DO_SET_HOME:
            return
        if item.param1 == 1.0:
            self.move_home_here(f"Mission item {seq}: home moved")
        else:
            north, east, _ = item_position_ned(item, self._home)
            self.move_home(north, east, f"Mission item {seq}: home moved")

    def _finish_mission(self, armed: bool) -> str | None:
        """The last item is done: land there if the mission ends on the ground (staying in
        AUTO.MISSION), else hold at the last waypoint in AUTO.LOITER."""
        self._progress.apply(MissionEvent.COMPLETE)
        if ends_on_ground(self._waypoints):
            self._outbox.say("Mission complete: landing")
            self._set_plan(PlanKind.LAND, armed, land_plan(
                self._watch.position_ned_m, self._nav()))
            return None
        if self._waypoints:
            last = self._waypoints[-1].position_ned_m
        else:
            last = self._watch.position_ned_m
        self._outbox.say("Mission complete: holding at the last waypoint")
        self._set_plan(PlanKind.HOLD, armed, hold_plan(last, self._nav()))
        return Mode.LOITER
