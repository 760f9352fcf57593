"""The omni hexrotor's full controller (seed 001): waypoint sequencing, a control law (the
Lyapunov inverse-dynamics law, eq. 29, or the geometric baseline) and the control allocation
(eq. 9), composed into one pure step with the shape of
:class:`hexlink.control.planar.PlanarController`.

Laws
----
``lyapunov`` (eq. 29), ``lyapunov-di`` (eq. 29 with a disturbance estimate) and ``geometric``
(:mod:`hexlink.control.geometric`: position PID and Lee's SO(3) attitude law, the fully
actuated baseline) fly the same references, sequencing, allocation and fault response below;
only the wrench differs.

Commands
--------
Each mission item is a pose: a position and an attitude (roll/pitch/yaw of
MAV_CMD_WAYPOINT_USER_1; NAV_WAYPOINT items keep roll = pitch = 0). As in the paper
(Section 4) the pose is commanded as a step with zero linear and angular velocity,
``x_bar^j = (w^j, 0_6)``. Optionally (``smoothing_s``; off by default, docs/errata.md#seed-001
erratum 8) the step is replaced by a minimum-jerk move of that duration from the previous
command, with the matching velocity and acceleration feed-forward (eq. 25's ``v_bar_dot``,
eq. 28's ``w_bar`` and ``w_bar_dot``), so the force does not jump at the switch.

Large rotations
---------------
A step command whose attitude turns by more than the Gibbs bound's angle (120 deg) is
shaped (``attitude_shaping``, on by default): the attitude reference turns from the attitude
in force to the goal about the step's axis with bounded rate and acceleration, and eq. 29
tracks it with its angular rate and acceleration feed-forward, so it settles without going
past the goal (:mod:`hexlink.control.attitude_shaper`). Smaller steps, every step of the
paper's mission among them, are the paper's steps, untouched. The minimum-jerk smoother,
when on, shapes every step itself.

Sequencing
----------
* Arrival (default): the current item is reached when the position is inside its
  acceptance radius AND the attitude error is below ``attitude_tolerance_rad``; then its
  hold (``hold_s``) is waited out wherever the vehicle drifts meanwhile, and the last item
  ends the run once its hold is over and the vehicle is there: the rule the planar loops
  share (:mod:`hexlink.control.arrival`).
* Timed (``timed_s``): the paper's schedule, item k (0-based) is commanded at
  ``t0 + k * timed_s`` whatever the vehicle does, and the run is done at
  ``t0 + n * timed_s``; t0 is the time of :meth:`OmniController.initial_memory`.

The controller is pure: time comes from ``state.time_s``, everything else from the memory.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from hexlink.airframe import OmniHexParams
from hexlink.control.arrival import NOT_HOLDING, hold_step, inside_radius
from hexlink.control.attitude_shaper import (
    NO_TURN,
    ShapedTurn,
    exp_rotation,
    lag_acceleration,
    plan_turn,
    rotation_vector,
    shaped_attitude,
    shaper_limits,
    turn_active,
)
from hexlink.control.fault_detection import FaultDetector
from hexlink.control.fault_tolerance import (
    FaultResponse,
    FaultSupervision,
    initial_supervision,
    supervise,
)
from hexlink.control.fault_tolerance import report as report_failure
from hexlink.control.geometric import GeometricGains, geometric_wrench
from hexlink.control.geometric import hold_force_ned as geometric_hold_force_ned
from hexlink.control.lyapunov import (
    LyapunovDIMemory,
    LyapunovGains,
    PoseCommand,
    lyapunov_di_step,
    lyapunov_wrench,
)
from hexlink.control.lyapunov import hold_force_ned as lyapunov_hold_force_ned
from hexlink.control.omni_allocation import allocate
from hexlink.control.omni_fault import allocate_five, wrench_of_thrusts
from hexlink.control.omni_fault_guidance import (
    IDLE,
    FiveRotorMemory,
    attitude_reference,
    position_reference,
    recovery_gains,
    recovery_geometric_gains,
    start_references,
)
from hexlink.control.route import Route, build_route
from hexlink.flight_plan import Waypoint
from hexlink.geometry import (
    Quat,
    Vec3,
    euler_to_quat,
    quat_conjugate,
    quat_multiply,
    quat_rotate,
    quat_to_euler,
)
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = [
    "DEFAULT_ATTITUDE_TOLERANCE_RAD",
    "OmniController",
    "OmniMemory",
    "OmniStepInfo",
    "min_jerk",
]

DEFAULT_ATTITUDE_TOLERANCE_RAD = math.radians(2.0)

_ZERO3: Vec3 = (0.0, 0.0, 0.0)
# Slack on the timed schedule: t = steps * dt is not exactly k * timed_s in floating point.
_TIME_EPS_S = 1e-9


class OmniMemory(NamedTuple):
    """What :class:`OmniController` keeps between steps.

    Fields
    ------
    start_time_s : t0, when the first item was commanded (timed mode counts from it)
    goal_quaternions : attitude of every route vertex, body (FRD) to NED; vertex 0 is the
        attitude the vehicle started with, and a yaw of None keeps the heading in force
    vertex : route vertex being commanded (1 = first mission item)
    hold_until_s : end of the hold at the current vertex (< 0: not holding)
    done : True once the last item is reached (arrival) or its slot ended (timed)
    switch_time_s : when ``vertex`` became the current one
    from_position_ned_m, from_quaternion : the command in force at that switch (where the
        optional smoother starts from)
    observer : ``lyapunov-di``'s disturbance observer (unused by the other laws)
    turn : the attitude shaper's plan for the current item (:data:`NO_TURN` when its step is
        the paper's, or the smoother is on)
    fault : the rotor-failure supervision (detector memory, the response in force)
    integral_m_s : ``geometric``'s position integral, NED, m s (zero for the other laws)
    five : the position and attitude references flown once a rotor has failed
        (:mod:`hexlink.control.omni_fault_guidance`; idle until then)
    """

    start_time_s: float
    goal_quaternions: tuple[Quat, ...]
    vertex: int
    hold_until_s: float
    done: bool
    switch_time_s: float
    from_position_ned_m: Vec3
    from_quaternion: Quat
    observer: LyapunovDIMemory
    turn: ShapedTurn
    fault: FaultSupervision  # a rotor failure: detected, reported, and the response (fault_tolerance)
    integral_m_s: Vec3 = _ZERO3
    five: FiveRotorMemory = IDLE  # the references flown on five rotors


class OmniStepInfo(NamedTuple):
    """Diagnostics of one step, for logs, plots, progress and segment metrics.

    Fields
    ------
    command : the PoseCommand given to the law (the step, or the smoother's reference)
    force_body_n, torque_body_nm : the wrench the law asked for, FRD (before allocation)
    allocation_scale : factor in (0, 1] the allocation applied (1: the wrench fitted)
    target_index : route vertex being commanded
    done : the mission has ended
    goal_position_ned_m, goal_quaternion : the current item's pose (the step target)
    """

    command: PoseCommand
    force_body_n: Vec3
    torque_body_nm: Vec3
    allocation_scale: float
    target_index: int
    done: bool
    goal_position_ned_m: Vec3
    goal_quaternion: Quat
    fault_response: FaultResponse | None = None  # a known rotor failure and what is done about it
    fault_new: bool = False  # the response was decided at this step


def min_jerk(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk blend ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` and its first two
    derivatives with respect to tau, for tau clamped to [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (
        t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * tau + t2),
        60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2),
    )


def _scaled(k: float, v: Vec3) -> Vec3:
    return k * v[0], k * v[1], k * v[2]


def _angle(q: Quat, goal: Quat) -> float:
    """Rotation angle (rad, 0..pi) between two attitudes."""
    ew = abs(q[0] * goal[0] + q[1] * goal[1] + q[2] * goal[2] + q[3] * goal[3])
    return 2.0 * math.acos(min(1.0, ew))


@dataclass(frozen=True)
class OmniController:
    """A pure controller: ``step(state, memory) -> (thrusts_n, memory, info)``.

    Attributes
    ----------
    name : ``lyapunov`` (eq. 29), ``lyapunov-di`` (eq. 29 plus a disturbance estimate) or
        ``geometric`` (the baseline); the registry (:mod:`hexlink.controllers`) lists and checks
        the names, this class only reads them
    model : what the controller believes about the airframe; the plant may differ
    route : vertex 0 = start, then one vertex per mission item (positions, yaw, radius, hold)
    roll_pitch_rad : (roll, pitch) in rad per route vertex, ZYX like the items' p2/p3;
        ``()`` means level everywhere (vertex 0's entry is ignored: the start attitude is
        the vehicle's)
    control_period_s : the period at which ``step`` is called (the observer's dt)
    gains : K1, K2 of eq. 29 (the paper's by default); also what the attitude shaper's limits
        are derived from, for every law (the same reference whatever law flies it)
    timed_s : None for arrival sequencing, else the paper's fixed period per item, s
    attitude_tolerance_rad : the attitude half of the arrival test
    smoothing_s : None for the paper's steps, else the duration of the minimum-jerk move
    attitude_shaping : shape attitude steps beyond the Gibbs bound's angle into a rate- and
        acceleration-limited turn (steps only, not with the smoother; module docstring)
    """

    name: str
    model: OmniHexParams
    route: Route
    roll_pitch_rad: tuple[tuple[float, float], ...] = ()
    control_period_s: float = 1.0 / 250.0
    gains: LyapunovGains = field(default_factory=LyapunovGains)
    timed_s: float | None = None
    attitude_tolerance_rad: float = DEFAULT_ATTITUDE_TOLERANCE_RAD
    smoothing_s: float | None = None
    attitude_shaping: bool = True
    detect_failures: bool = True  # run the rotor-failure detector (hexlink.control.fault_detection)
    geometric_gains: GeometricGains = field(default_factory=GeometricGains)  # ``geometric`` only
    _detector: FaultDetector | None = field(init=False, repr=False, compare=False)
    _fault_gains: LyapunovGains = field(init=False, repr=False, compare=False)
    _fault_geometric_gains: GeometricGains = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_fault_gains", recovery_gains(self.gains))
        object.__setattr__(self, "_fault_geometric_gains", recovery_geometric_gains(self.geometric_gains))
        detector = (FaultDetector(self.model, self.control_period_s, self.model.motor_time_constant_s)
                    if self.detect_failures else None)
        object.__setattr__(self, "_detector", detector)
        if self.timed_s is not None and not (math.isfinite(self.timed_s) and self.timed_s > 0.0):
            raise ValueError("timed_s must be a positive number of seconds")
        if self.smoothing_s is not None and not (math.isfinite(self.smoothing_s) and self.smoothing_s > 0.0):
            raise ValueError("smoothing_s must be a positive number of seconds")
        if self.roll_pitch_rad and len(self.roll_pitch_rad) != len(self.route.vertices):
            raise ValueError("roll_pitch_rad needs one (roll, pitch) per route vertex")

    @classmethod
    def from_waypoints(
        cls,
        name: str,
        model: OmniHexParams,
        waypoints: Sequence[Waypoint],
        start_ned_m: Sequence[float] = (0.0, 0.0, 0.0),
        **options,
    ) -> OmniController:
        """The controller for ``waypoints`` flown from ``start_ned_m``; ``options`` are the
        remaining attributes (timed_s, gains, ...)."""
        route = build_route(start_ned_m, waypoints)
        tilts = ((0.0, 0.0),) + tuple((wp.roll_rad, wp.pitch_rad) for wp in waypoints)
        return cls(name, model, route, tilts, **options)

    def initial_memory(self, state: VehicleState, known_failure: FaultResponse | None = None) -> OmniMemory:
        """Memory for a run starting at ``state`` (its time is t0 of the timed schedule);
        ``known_failure``: the response to a rotor failure an earlier plan's controller knew
        (:func:`hexlink.control.fault_tolerance.carry`)."""
        yaw0 = quat_to_euler(state.quaternion)[2]
        goals: list[Quat] = [state.quaternion]
        for i in range(1, len(self.route.vertices)):
            roll, pitch = self.roll_pitch_rad[i] if self.roll_pitch_rad else (0.0, 0.0)
            yaw = self.route.yaw_goal_rad[i]
            goals.append(euler_to_quat(roll, pitch, yaw0 if yaw is None else yaw))
        index = min(1, self.route.last)
        turn = self._plan_turn(state.quaternion, goals[index], state.time_s)
        return OmniMemory(state.time_s, tuple(goals), index, NOT_HOLDING, self.route.last == 0,
                          state.time_s, state.position_ned_m, state.quaternion, LyapunovDIMemory(), turn,
                          initial_supervision(self._detector, known_failure))

    def report_failure(self, memory: OmniMemory, rotor: int, effectiveness: float, time_s: float) -> OmniMemory:
        """A rotor failure the companion was told of (MAV_CMD_INJECT_FAILURE): known from now."""
        return memory._replace(fault=report_failure(self.model, memory.fault, rotor, effectiveness, time_s))

    def _plan_turn(self, from_quaternion: Quat, goal: Quat, t: float) -> ShapedTurn:
        """The shaper's plan for a step from the attitude in force to ``goal`` at t."""
        if not self.attitude_shaping or self.smoothing_s is not None:
            return NO_TURN
        return plan_turn(from_quaternion, goal, t, shaper_limits(self.model, self.gains))

    # --- sequencing --------------------------------------------------------------------

    def _arrived(self, memory: OmniMemory, index: int, state: VehicleState) -> bool:
        """Position inside the acceptance radius and attitude error below the tolerance (the
        position alone once a rotor failure has freed the attitude: fault_tolerance)."""
        p = state.position_ned_m
        if not inside_radius(self.route, index, p[0], p[1], p[2]):
            return False
        if memory.fault.response is not None or (index == 1 and self.route.take_off):
            return True  # the take-off point: its heading is turned to in the air, not on the ground
        return _angle(state.quaternion, memory.goal_quaternions[index]) <= self.attitude_tolerance_rad

    def _sequence(self, state: VehicleState, memory: OmniMemory) -> tuple[int, float, bool]:
        """(index, hold_until_s, done) after this step's arrival or schedule check."""
        t = state.time_s
        last = self.route.last
        if self.timed_s is not None:
            slot = math.floor((t - memory.start_time_s) / self.timed_s + _TIME_EPS_S)
            return min(last, max(1, slot + 1)), NOT_HOLDING, slot >= last
        index, hold_until, done = memory.vertex, memory.hold_until_s, memory.done
        # The planar loops' rule (hexlink.control.arrival): arrive, wait out the hold, move on;
        # the last item ends the run only while the vehicle is there.
        while not done:
            arrived = self._arrived(memory, index, state)
            leave, hold_until = hold_step(self.route.hold_s[index], hold_until, t, arrived, arrived or index != last)
            if not leave:
                break
            if index == last:
                done = True
            else:
                index += 1
        return index, hold_until, done

    def _command(self, memory: OmniMemory, t: float) -> PoseCommand:
        """The pose command at t: a step (the paper), the step with its attitude shaped
        (large rotations), or the minimum-jerk reference."""
        goal_p = self.route.vertices[memory.vertex]
        goal_q = memory.goal_quaternions[memory.vertex]
        if self.smoothing_s is None:
            if turn_active(memory.turn, t):
                quaternion, rates, accelerations = shaped_attitude(memory.turn, t, self.control_period_s)
                # Rotor lag: lead the weight's force as the body turns (lyapunov-di's observer
                # already takes that lag for a disturbance and removes it: a lead would count twice).
                lead = (lag_acceleration(memory.turn, quaternion, rates, self.model.gravity_mps2)
                        if self.name != "lyapunov-di" else _ZERO3)
                return PoseCommand(goal_p, quaternion, _ZERO3, rates, lead, accelerations)
            return PoseCommand(goal_p, goal_q)
        duration = self.smoothing_s
        s, ds, dds = min_jerk((t - memory.switch_time_s) / duration)
        ds, dds = ds / duration, dds / (duration * duration)
        a = memory.from_position_ned_m
        delta = (goal_p[0] - a[0], goal_p[1] - a[1], goal_p[2] - a[2])
        rel = quat_multiply((memory.from_quaternion[0], -memory.from_quaternion[1],
                             -memory.from_quaternion[2], -memory.from_quaternion[3]), goal_q)
        turn = rotation_vector(rel)  # a fixed axis: the same in the from- and desired frames
        quaternion = quat_multiply(memory.from_quaternion, exp_rotation(_scaled(s, turn)))
        return PoseCommand(
            (a[0] + s * delta[0], a[1] + s * delta[1], a[2] + s * delta[2]),
            quaternion,
            _scaled(ds, delta),
            _scaled(ds, turn),
            _scaled(dds, delta),
            _scaled(dds, turn),
        )

    # --- the step ----------------------------------------------------------------------

    def step(
        self, state: VehicleState, memory: OmniMemory, disturbance=None
    ) -> tuple[list[float], OmniMemory, OmniStepInfo]:
        """One control period: signed thrusts (N) for rotors 1..6, the new memory, diagnostics.

        The law (eq. 29, or the geometric baseline) gives the body wrench for the current pose
        command; eq. 9 (at the thrust limits the weight kept, the rest scaled: omni_allocation) turns it
        into rotor thrusts.
        ``disturbance`` exists for the shape shared with the planar controller; seed 000's
        command noise has no meaning here, so it must be None.
        """
        if disturbance is not None:
            raise ValueError("the omni controllers take no command disturbance")
        t = state.time_s
        index, hold_until, done = self._sequence(state, memory)
        if index != memory.vertex:
            # The smoother and the attitude shaper start from the command in force at the switch.
            previous = self._command(memory, t)
            memory = memory._replace(vertex=index, switch_time_s=t,
                                     from_position_ned_m=previous.position_ned_m,
                                     from_quaternion=previous.quaternion,
                                     turn=self._plan_turn(previous.quaternion, memory.goal_quaternions[index], t))
        memory = memory._replace(hold_until_s=hold_until, done=done)
        command = self._command(memory, t)
        response = memory.fault.response
        if response is not None:
            command, memory = self._five_rotor_command(state, memory, command, response.fault.rotor)
        force, torque, memory = self._wrench(state, memory, command, response is not None)
        if response is None:
            allocation = allocate(force, torque, self.model)
            if allocation.saturated:
                # At the thrust limits the law's steady force (the weight's support, its
                # integral or disturbance estimate) is kept and the rest scaled
                # (omni_allocation); only then is it needed.
                keep = quat_rotate(quat_conjugate(state.quaternion), self._hold_force_ned(memory, False))
                allocation = allocate(force, torque, self.model, keep)
            thrusts, scale = list(allocation.thrusts_n), allocation.scale
            given = scale < 1.0
        else:
            # Five rotors: every torque, the force in the intact pairs' plane (omni_fault).
            thrusts, scale = allocate_five(force, torque, response.fault.rotor, self.model), 1.0
            given = True
        if given and self.name == "lyapunov-di":
            # The observer is told the wrench the rotors give, not the one asked for (anti-
            # windup): a shortfall at the thrust limits, or the force off the plane five
            # rotors push in, is not a disturbance to estimate. Told it is, the observer asks
            # for more each step and the allocation scales harder.
            given_force, given_torque = wrench_of_thrusts(thrusts, self.model)
            memory = memory._replace(observer=memory.observer._replace(force_body_n=given_force,
                                                                       torque_body_nm=given_torque))
        fault, announce = supervise(self.model, self._detector, memory.fault, state, thrusts,
                                    self.route.vertices[index][2])
        memory = memory._replace(fault=fault)
        info = OmniStepInfo(command, force, torque, scale, index, done,
                            self.route.vertices[index], memory.goal_quaternions[index], fault.response, announce)
        return thrusts, memory, info

    def _wrench(self, state: VehicleState, memory: OmniMemory, command: PoseCommand,
                faulted: bool) -> tuple[Vec3, Vec3, OmniMemory]:
        """The law's body wrench (force N, torque N m, FRD) for ``command`` and the memory with
        the law's state updated; ``faulted``: with the gains flown after a rotor failure."""
        if self.name == "lyapunov":
            force, torque = lyapunov_wrench(state, command, self.model,
                                            self._fault_gains if faulted else self.gains)
            return force, torque, memory
        if self.name == "geometric":
            force, torque, integral = geometric_wrench(
                state, command, memory.integral_m_s, self.model,
                self._fault_geometric_gains if faulted else self.geometric_gains, self.control_period_s)
            return force, torque, memory._replace(integral_m_s=integral)
        force, torque, observer = lyapunov_di_step(state, command, memory.observer, self.model,
                                                   self._fault_gains if faulted else self.gains,
                                                   self.control_period_s)
        return force, torque, memory._replace(observer=observer)

    def _hold_force_ned(self, memory: OmniMemory, faulted: bool) -> Vec3:
        """The law's force at no error (NED, N), from its memory after this step's wrench."""
        if self.name == "geometric":
            gains = self._fault_geometric_gains if faulted else self.geometric_gains
            return geometric_hold_force_ned(memory.integral_m_s, self.model, gains)
        if self.name == "lyapunov-di":
            return lyapunov_hold_force_ned(memory.observer.accel_disturbance_ned_mps2, self.model)
        return lyapunov_hold_force_ned(_ZERO3, self.model)

    def _five_rotor_command(self, state: VehicleState, memory: OmniMemory, command: PoseCommand,
                            failed_rotor: int) -> tuple[PoseCommand, OmniMemory]:
        """The pose command on five rotors (:mod:`hexlink.control.omni_fault_guidance`): a
        position reference moving to the commanded position at bounded speed and
        acceleration, and an attitude that puts the force the law asks for there in the
        plane the five rotors can push in, turned to with bounded rate and acceleration."""
        dt = self.control_period_s
        five = memory.five if memory.five.started else start_references(state)
        cap = self.route.speed_mps[memory.vertex]
        p, v, a, five = position_reference(five, command.position_ned_m, math.inf if cap is None else cap, dt,
                                          self.model)
        reference = PoseCommand(p, command.quaternion, v, _ZERO3, a, _ZERO3)
        force, _, _ = self._wrench(state, memory, reference, True)  # the force does not depend on the attitude
        q, w, w_dot, five = attitude_reference(five, quat_rotate(state.quaternion, force), failed_rotor, dt)
        return PoseCommand(p, q, v, w, a, w_dot), memory._replace(five=five)

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)
