"""Guided control: OFFBOARD wired to the vehicle's parts, and the commands that steer a
flying vehicle (DO_REPOSITION, DO_CHANGE_SPEED, DO_ORBIT), after PX4's commander and
navigator.

:class:`Guided` is the facade's one entry for all of it: setpoint messages go to
:meth:`Guided.on_setpoint`, every control step's state to :meth:`Guided.follow` (the
OFFBOARD target moves), the vehicle's tick to :meth:`Guided.tick` (offboard loss, the
position targets reported); the command handler calls :meth:`reposition`,
:meth:`change_speed` and :meth:`orbit`.

Rules
-----
- OFFBOARD (:mod:`hexlink.vehicle.offboard`): the switch needs the stream, whose age (at
  the switch and for the loss failsafe) is timed on the ground-station clock, as the
  station times its own stream (README, "Time"); the setpoints' kinematics are on sim
  time. In OFFBOARD the
  plan is one waypoint at the carrot, moved (a new OFFBOARD epoch, which the runner
  retargets) when the carrot moved :data:`~hexlink.vehicle.offboard.MOVE_M`; a stream
  silent for COM_OF_LOSS_T is the loss failsafe (COM_OBL_RC_ACT; a disarmed vehicle just
  goes to AUTO.LOITER). Setpoints streamed in another mode are taken (so that the switch
  finds a stream) and start from the vehicle: they are flown once OFFBOARD is entered.
- DO_REPOSITION (MAVSDK's ``goto_location``): as PX4, AUTO.LOITER to the point given
  (param2 bit 0, MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, switches to it; without the bit the
  vehicle must be in AUTO.LOITER already), at param1 m/s (-1 or NaN: the cruise speed),
  heading param4 deg (NaN: kept), latitude, longitude and altitude NaN: where the vehicle
  is. The altitude is AMSL in COMMAND_LONG and in COMMAND_INT frames GLOBAL(_INT) as
  MAVSDK sends it, above home in the relative frames. The vehicle holds there once arrived.
  Refused (DENIED) disarmed or on the ground (take off first) and for a point the
  feasibility limits refuse (farther than MIS_DIST_1WP from home, higher than MIS_MAX_ALT).
- DO_CHANGE_SPEED (a command in flight): param1 0 or 1 (horizontal speed), param2 the speed
  (m/s; -2: back to the default; -1: no change): the reposition or orbit under way is flown
  again from where the vehicle is at the new speed; a mission flown in AUTO.MISSION flies
  its remaining legs at it until the mission is started again or another mission replaces
  it (a DO_CHANGE_SPEED item met later does not take over from the command, as it does in
  PX4); climbs and descents keep their vertical limits, takeoffs and landings their
  speeds. Types 2 and 3 (climb, descent) are ACCEPTED and change nothing: the vertical
  limits are MPC_Z_VEL_MAX_UP / _DN.
- DO_ORBIT (MAVSDK's ``do_orbit``): a circle of |param1| m (> 0: clockwise seen from above,
  as MAVLink says) about the point (NaN latitude/longitude: where the vehicle is; NaN
  altitude: its altitude; the altitude is AMSL in every frame, as PX4's orbit takes it and
  MAVSDK sends it in a relative-altitude COMMAND_INT frame) at param2 m/s (NaN: 2 m/s), heading by param3's
  ORBIT_YAW_BEHAVIOUR (0 towards the centre, 1 held, 2 uncontrolled = held, 3 along the
  tangent; 4, the RC, = 0); param4 the number of turns (NaN or 0: 100). Flown as a polygon
  (:func:`hexlink.navigation` has no circle): the vehicle flies to the circle, then around
  its vertices; each side turns the velocity by no more than the path loop's corner limit
  allows at that speed, so the polygon is flown without braking at its corners. In
  AUTO.LOITER (PX4 has a mode ORBIT; hexlink reports AUTO.LOITER), holding at the last
  vertex when done. AUTO.LOITER asked for again (MAVSDK's ``hold()``) ends the orbit where
  the vehicle is, as leaving PX4's ORBIT for AUTO.LOITER does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.flight_plan import PlanKind, Waypoint
from hexlink.geometry import Vec3, geodetic_to_ned, quat_to_euler
from hexlink.mission_flow import cap_vertical_speed
from hexlink.params import Params
from hexlink.vehicle.commander import Commander, Outcome
from hexlink.vehicle.land_detector import LandDetector
from hexlink.vehicle.loss_action import take_loss_action
from hexlink.vehicle.modes import Mode
from hexlink.vehicle.navigator import Navigator
from hexlink.vehicle.offboard import Offboard, loss_mode
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.reporter import Reporter
from hexlink.vehicle.state_watch import StateWatch

__all__ = ["DEFAULT_ORBIT_SPEED_MPS", "Guided", "orbit_waypoints"]

DEFAULT_ORBIT_SPEED_MPS = 2.0
_DEFAULT_TURNS = 100
_CORNER_JUMP_MPS = 0.15  # the path loop's corner_velocity_jump_mps default (PathGains)
_MAX_ORBIT_WAYPOINTS = 20_000

_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
_DENIED = mavlink2.MAV_RESULT_DENIED
_AMSL_FRAMES = frozenset({0, 5})
_RELATIVE_FRAMES = frozenset({3, 6, 10, 11})


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def orbit_waypoints(centre_ned_m: Vec3, radius_m: float, speed_mps: float, clockwise: bool,
                    turns: float, start_ned_m: Vec3, yaw_behaviour: int, heading_rad: float,
                    acceptance_radius_m: float) -> tuple[Waypoint, ...]:
    """The polygon flown for an orbit (module docstring): from the point of the circle
    nearest ``start_ned_m``, ``turns`` times around, NED metres at the centre's depth."""
    # Sides: the velocity turns by 2 pi / n at each vertex; at most a jump of
    # _CORNER_JUMP_MPS: 2 v sin(pi / n) <= jump.
    ratio = min(1.0, _CORNER_JUMP_MPS / (2.0 * speed_mps))
    sides = max(12, math.ceil(math.pi / math.asin(ratio)))
    count = min(_MAX_ORBIT_WAYPOINTS, max(1, round(sides * turns)))
    cn, ce, cd = centre_ned_m
    start_angle = math.atan2(start_ned_m[1] - ce, start_ned_m[0] - cn)
    if math.hypot(start_ned_m[0] - cn, start_ned_m[1] - ce) < 1e-6:
        start_angle = 0.0
    step = (2.0 * math.pi / sides) * (1.0 if clockwise else -1.0)  # NED: clockwise from above is +
    out = []
    for k in range(count + 1):
        angle = start_angle + k * step
        n, e = cn + radius_m * math.cos(angle), ce + radius_m * math.sin(angle)
        if yaw_behaviour == 1 or yaw_behaviour == 2:
            yaw: float | None = heading_rad
        elif yaw_behaviour == 3:
            yaw = math.remainder(angle + (math.pi / 2 if clockwise else -math.pi / 2), 2.0 * math.pi)
        else:  # towards the centre (0, and 4: the RC's, which hexlink has not)
            yaw = math.remainder(angle + math.pi, 2.0 * math.pi)
        out.append(Waypoint((n, e, cd), yaw_rad=yaw, acceptance_radius_m=acceptance_radius_m,
                            speed_mps=speed_mps, seq=-1))
    return tuple(out)


class Guided:
    """OFFBOARD and the guided commands (module docstring).

    Parameters
    ----------
    offboard : Offboard
    params, navigator, commander, watch, land, reporter, outbox
        The vehicle's parts this one reads and drives.
    gcs_clock : the ground-station clock of the call in progress (s); sim time if None.
    """

    def __init__(self, offboard: Offboard, params: Params, navigator: Navigator, commander: Commander,
                 watch: StateWatch, land: LandDetector, reporter: Reporter, outbox: Outbox,
                 gcs_clock: Callable[[], float] | None = None) -> None:
        self.offboard = offboard
        self._gcs_clock: Callable[[], float] = gcs_clock if gcs_clock is not None else (lambda: reporter.now_s)
        self._params = params
        self._navigator = navigator
        self._commander = commander
        self._watch = watch
        self._land = land
        self._reporter = reporter
        self._outbox = outbox
        self._speed_mps: float | None = None  # DO_CHANGE_SPEED's, for the flight under way
        self._steered: tuple[str, Any] | None = None  # ("reposition" | "orbit", its arguments)
        self._steered_epoch = -1  # the plan epoch that flies it
        commander.offboard_problem = self._switch_problem
        commander.orbiting = self._orbiting
        navigator.offboard_target = self._target

    # -- OFFBOARD ------------------------------------------------------------------------

    def on_setpoint(self, msg: Any, now_s: float, gcs_s: float | None = None) -> None:
        """A setpoint message (SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, SET_ATTITUDE_TARGET)
        at sim time ``now_s``, ground-station time ``gcs_s`` (``now_s`` if None)."""
        in_offboard = self._commander.mode == Mode.OFFBOARD
        if not in_offboard:
            self.offboard.hold_here()  # flown from the vehicle once OFFBOARD is entered
        if self.offboard.on_message(msg, now_s, self._watch.state, self._watch.position_ned_m,
                                    self._navigator.home, gcs_s) and in_offboard:
            self.follow(now_s)

    def follow(self, now_s: float) -> None:
        """Move the OFFBOARD target if the carrot moved materially (after each state)."""
        plan = self._navigator.plan
        if self._commander.mode != Mode.OFFBOARD or plan.kind != PlanKind.OFFBOARD or not plan.armed:
            return
        target = self.offboard.target(now_s, self._watch.position_ned_m)
        if target is not None and (len(plan.waypoints) != 1 or self.offboard.moved(target, plan.waypoints[0])):
            self._navigator.fly_offboard(plan.armed, target)

    def tick(self, now_s: float) -> None:
        """Offboard loss and the position targets reported (while in OFFBOARD); ``now_s`` is
        the ground-station clock."""
        commander = self._commander
        if commander.mode != Mode.OFFBOARD:
            return
        if self.offboard.lost(now_s, self._params.offboard_loss_timeout_s):
            self._on_loss()
            return
        self._outbox.extend(self.offboard.reports(now_s, self._reporter.boot_ms(),
                                                  self._watch.position_ned_m, self._navigator.home))

    def _switch_problem(self) -> str | None:
        return self.offboard.switch_problem(self._gcs_clock(), self._params.offboard_loss_timeout_s)

    def _target(self) -> Waypoint | None:
        return self.offboard.target(self._reporter.now_s, self._watch.position_ned_m)

    def _on_loss(self) -> None:
        loss_s = self._params.offboard_loss_timeout_s
        take_loss_action(self._commander, self._outbox, loss_mode(self._params.offboard_loss_action),
                         f"Offboard setpoints lost for {loss_s:g} s", "Offboard loss: disarmed")

    # -- the guided commands ---------------------------------------------------------------

    def _flying_problem(self, what: str) -> Outcome | None:
        refusal = self._commander.needs_flight(what)
        if refusal is not None:
            return refusal
        if self._land.on_ground:
            return Outcome(_DENIED, f"{what} refused: the vehicle is on the ground; take off first")
        return None

    def _point(self, what: str, params: tuple[float, ...], frame: int | None,
               amsl: bool = False) -> Vec3 | Outcome:
        """The NED point of params 5..7 (NaN: where the vehicle is), or the refusal;
        ``amsl``: the altitude is AMSL whatever the frame says."""
        here = self._watch.position_ned_m
        home = self._navigator.home
        lat, lon, alt = params[4], params[5], params[6]
        if frame is not None and frame not in _AMSL_FRAMES and frame not in _RELATIVE_FRAMES:
            return Outcome(_DENIED, f"{what} refused: frame {frame} is not a global frame")
        if frame is not None:  # COMMAND_INT: x, y are degE7 (whole numbers)
            lat, lon = lat / 1e7, lon / 1e7
        if (_finite(lat) and abs(lat) > 90.0) or (_finite(lon) and abs(lon) > 180.0) or (
                _finite(alt) and abs(alt) > 1e5):
            return Outcome(_DENIED, f"{what} refused: the point is out of range")
        if _finite(lat) != _finite(lon):
            return Outcome(_DENIED, f"{what} refused: give both latitude and longitude, or neither")
        relative = frame in _RELATIVE_FRAMES and not amsl
        if _finite(lat):
            datum = (home[0], home[1], 0.0) if relative else home
            n, e, _ = geodetic_to_ned(lat, lon, home[2] if not relative else 0.0, datum)
        else:
            n, e = here[0], here[1]
        d = here[2] if not _finite(alt) else (-alt if relative else home[2] - alt)
        if not all(math.isfinite(v) for v in (n, e, d)):
            return Outcome(_DENIED, f"{what} refused: the point is out of range")
        limits = self._params.feasibility_limits()
        if limits.first_waypoint_max_m > 0.0 and math.hypot(n, e) > limits.first_waypoint_max_m:
            return Outcome(_DENIED, f"{what} refused: the point is {math.hypot(n, e):.0f} m from home, "
                           f"beyond MIS_DIST_1WP ({limits.first_waypoint_max_m:g} m)")
        if -d > limits.max_altitude_m:
            return Outcome(_DENIED, f"{what} refused: {-d:.1f} m above home is above MIS_MAX_ALT "
                           f"({limits.max_altitude_m:g} m)")
        return n, e, min(d, 0.0)

    def reposition(self, params: tuple[float, ...], frame: int | None) -> Outcome:
        """DO_REPOSITION (module docstring)."""
        refusal = self._flying_problem("DO_REPOSITION")
        if refusal is not None:
            return refusal
        change_mode = _finite(params[1]) and int(params[1]) & mavlink2.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if not change_mode and self._commander.mode != Mode.LOITER:
            return Outcome(_DENIED, "DO_REPOSITION refused: param2 bit 0 (change mode) is clear and "
                           "the vehicle is not in AUTO.LOITER")
        point = self._point("DO_REPOSITION", params, frame)
        if isinstance(point, Outcome):
            return point
        speed = params[0] if _finite(params[0]) and params[0] > 0.0 else None
        if speed is not None:
            speed = min(speed, 20.0)
        yaw = math.radians(params[3]) if _finite(params[3]) else None
        self._speed_mps = speed
        self._steered = ("reposition", (point, yaw))
        self._commander.change_mode(Mode.LOITER)
        self._fly_steered()
        return Outcome(_ACCEPTED)

    def orbit(self, params: tuple[float, ...], frame: int | None) -> Outcome:
        """DO_ORBIT (module docstring)."""
        refusal = self._flying_problem("DO_ORBIT")
        if refusal is not None:
            return refusal
        radius = params[0]
        if not _finite(radius) or not 1.0 <= abs(radius) <= 1000.0:
            return Outcome(_DENIED, "DO_ORBIT refused: param1, the radius, must be 1..1000 m")
        point = self._point("DO_ORBIT", params, frame, amsl=True)
        if isinstance(point, Outcome):
            return point
        speed = params[1] if _finite(params[1]) and params[1] > 0.0 else DEFAULT_ORBIT_SPEED_MPS
        yaw_behaviour = int(params[2]) if _finite(params[2]) and 0 <= params[2] <= 4 else 0
        turns = params[3] if _finite(params[3]) and params[3] > 0.0 else _DEFAULT_TURNS
        self._speed_mps = min(speed, 10.0)
        self._steered = ("orbit", (point, abs(radius), radius > 0.0, min(turns, 1000.0), yaw_behaviour))
        self._commander.change_mode(Mode.LOITER)
        self._fly_steered()
        return Outcome(_ACCEPTED)

    def change_speed(self, params: tuple[float, ...]) -> Outcome:
        """DO_CHANGE_SPEED as a command (module docstring)."""
        kind, speed = params[0], params[1]
        if not _finite(kind) or int(kind) not in (0, 1, 2, 3):
            return Outcome(_DENIED, "DO_CHANGE_SPEED refused: param1 (speed type) must be 0..3")
        if int(kind) in (2, 3) or (_finite(speed) and speed == -1.0):
            return Outcome(_ACCEPTED)
        if not _finite(speed) or not (speed == -2.0 or 0.0 < speed <= 20.0):
            return Outcome(_DENIED, "DO_CHANGE_SPEED refused: param2 must be 0..20 m/s, -1 or -2")
        new = None if speed == -2.0 else float(speed)
        commander = self._commander
        if commander.mode == Mode.MISSION and commander.armed:
            self._navigator.mission_speed_mps = new
            self._navigator.fly_mission(commander.armed)
        elif commander.mode == Mode.LOITER and self._steered is not None and self._steering():
            if self._steered[0] == "orbit" and new is None:
                new = DEFAULT_ORBIT_SPEED_MPS
            self._speed_mps = new
            self._fly_steered()
        else:
            self._navigator.mission_speed_mps = new  # for the mission, when it flies
        return Outcome(_ACCEPTED)

    def _orbiting(self) -> bool:
        """Whether the plan flown is the orbit last commanded."""
        return self._steered is not None and self._steered[0] == "orbit" and self._steering()

    def _steering(self) -> bool:
        """Whether the plan flown is still the reposition or orbit last commanded."""
        plan = self._navigator.plan
        return plan.kind == PlanKind.HOLD and plan.epoch == self._steered_epoch

    def _fly_steered(self) -> None:
        assert self._steered is not None
        kind, args = self._steered
        here = self._watch.position_ned_m
        radius = self._params.acceptance_radius_m
        if kind == "reposition":
            point, yaw = args
            waypoints: tuple[Waypoint, ...] = (Waypoint(point, yaw_rad=yaw, acceptance_radius_m=radius,
                                                        speed_mps=self._speed_mps, seq=-1),)
        else:
            point, orbit_radius, clockwise, turns, yaw_behaviour = args
            state = self._watch.state
            heading = 0.0 if state is None else quat_to_euler(state.quaternion)[2]
            speed = self._speed_mps or DEFAULT_ORBIT_SPEED_MPS
            waypoints = orbit_waypoints(point, orbit_radius, speed, clockwise, turns, here, yaw_behaviour,
                                        heading, radius)
        nav = self._params.nav_settings()
        count = len(waypoints)
        waypoints = cap_vertical_speed(waypoints, here, [nav.max_climb_mps] * count,
                                       [nav.max_descent_mps] * count,
                                       max(self._params.get("PATH_CRUISE"), self._params.get("LEL_VMAX")))
        self._navigator.steer(self._commander.armed, waypoints)
        self._steered_epoch = self._navigator.plan.epoch

