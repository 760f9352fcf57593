"""The controller registry: which control laws fly which airframe, and how one is built.

This is the one place controller names are listed (:data:`CONTROLLERS`): ``hexsim run``,
``hexlink companion``, ``hexlink sitl``, replay and the bench all check and build through
it, and the control laws (:mod:`hexlink.control`) keep no table of their own.

* planar-hex (seed 000): ``lelkov`` (the paper's trajectory loop), ``path`` (ours, the
  default) and ``stabilize`` (the stabilization seed 000 compares with on test 1: no
  trajectory loop), all :class:`~hexlink.control.planar.PlanarController`, and ``px4``
  (PX4's multicopter cascade and auto-mode trajectory, :class:`~hexlink.control.px4.
  Px4Controller`); :func:`planar_controller` builds any of them;
* omni-hex (seed 001): ``lyapunov`` (eq. 29, the default), ``lyapunov-di`` (with a
  disturbance estimate) and ``geometric`` (the fully actuated baseline: position PID and a
  geometric SO(3) attitude law, :mod:`hexlink.control.geometric`), all
  :class:`~hexlink.control.omni.OmniController`.

A controller is a pure object: ``initial_memory(state)`` and
``step(state, memory) -> (thrusts_n, memory, info)``. :func:`control_step` is the one
definition of a step of a flight plan (the companion core's; the golden-log recorder and
the SITL launcher drive that core, replay rebuilds the same controllers from the log).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

from hexlink.airframe import Airframe, OmniHexParams
from hexlink.control import path as path_loop
from hexlink.control import trajectory as lelkov_loop
from hexlink.control.arrival import NOT_HOLDING
from hexlink.control.fault_tolerance import carry
from hexlink.control.planar import PlanarController
from hexlink.control.px4 import Px4Controller
from hexlink.control.route import Route, build_route
from hexlink.errors import UserError
from hexlink.flight_plan import FlightPlan, FlightProgress, PlanKind, Waypoint
from hexlink.ground_contact import CONTACT_START, ContactMemory, Lift, touchdown_info
from hexlink.state import VehicleState

if TYPE_CHECKING:
    from hexlink.params import Params

__all__ = [
    "CONTROLLERS",
    "AirframeControllers",
    "ControlStep",
    "check_controller",
    "control_step",
    "controller_names",
    "default_controller",
    "make_controller",
    "omni_gains",
    "plan_memory",
    "planar_controller",
    "planar_gains",
    "report_failure",
    "retarget",
    "with_params",
]


class AirframeControllers(NamedTuple):
    """The control laws of one airframe kind: their names (in the order messages list them)
    and the one flown when none is named."""

    names: tuple[str, ...]
    default: str


CONTROLLERS: dict[str, AirframeControllers] = {
    "planar-hex": AirframeControllers(("lelkov", "path", "stabilize", "px4"), "path"),
    "omni-hex": AirframeControllers(("lyapunov", "lyapunov-di", "geometric"), "lyapunov"),
}


def _kind(airframe: Airframe | str) -> str:
    return airframe if isinstance(airframe, str) else airframe.kind


def controller_names(airframe: Airframe | str) -> tuple[str, ...]:
    """The controllers that fly ``airframe`` (an airframe or its kind)."""
    return CONTROLLERS[_kind(airframe)].names


def default_controller(airframe: Airframe | str) -> str:
    """The controller flown on ``airframe`` (an airframe or its kind) when none is named."""
    return CONTROLLERS[_kind(airframe)].default


def check_controller(airframe: Airframe | str, name: str) -> None:
    """Raise :class:`UserError` (one sentence) unless ``name`` flies ``airframe`` (an
    airframe or its kind); a controller of the other airframe is named as such."""
    kind = _kind(airframe)
    allowed = CONTROLLERS[kind].names
    if name in allowed:
        return
    for other, controllers in CONTROLLERS.items():
        if other != kind and name in controllers.names:
            raise UserError(f"controller {name!r} flies the {other} airframe, not {kind}; "
                            f"choose {' or '.join(allowed)}")
    raise UserError(f"unknown controller {name!r} for the {kind} airframe; choose {' or '.join(allowed)}")


def _omni_module():
    # Imported on use: planar flights (and their replay) never load the omni laws.
    try:
        from hexlink.control import omni
    except ImportError:
        raise UserError("the omni-hex controllers are not available: hexlink.control.omni "
                        "(OmniController) is missing from this installation") from None
    return omni


def planar_gains(params: Params) -> dict:
    """PlanarController's gain fields as ``params`` has them (keyword arguments)."""
    return {"locomotion_gains": params.locomotion_gains(), "lelkov_gains": params.lelkov_gains(),
            "path_gains": params.path_gains()}


def planar_controller(name: str, model, route: Route, control_period_s: float = 1.0 / 250.0,
                      params: Params | None = None) -> PlanarController | Px4Controller:
    """The planar controller ``name`` flying ``route`` with ``model`` (a
    :class:`~hexlink.airframe.PlanarHexParams`) and the gains of ``params`` (the defaults if
    None); the name is not checked here (:func:`check_controller` does)."""
    if name == "px4":
        gains = {"gains": params.px4_gains()} if params is not None else {}
        return Px4Controller(name, model, route, control_period_s, **gains)
    planar = planar_gains(params) if params is not None else {}
    return PlanarController(name, model, route, control_period_s, **planar)


def omni_gains(params: Params) -> dict:
    """OmniController's gain fields as ``params`` has them (keyword arguments)."""
    return {"gains": params.lyapunov_gains(), "geometric_gains": params.geometric_gains()}


def make_controller(airframe: Airframe, name: str, start_ned_m: Sequence[float],
                    waypoints: Sequence[Waypoint], control_period_s: float,
                    params: Params | None = None):
    """The controller ``name`` that flies ``waypoints`` from ``start_ned_m`` (NED, m) at one
    step per ``control_period_s`` (s), with the gains of ``params`` (the defaults if None).

    Raises :class:`UserError` if ``name`` does not fly ``airframe``.
    """
    check_controller(airframe, name)
    if isinstance(airframe, OmniHexParams):
        omni = _omni_module()
        gains = omni_gains(params) if params is not None else {}
        return omni.OmniController.from_waypoints(name, airframe, waypoints, start_ned_m,
                                                  control_period_s=control_period_s, **gains)
    return planar_controller(name, airframe, build_route(start_ned_m, waypoints), control_period_s, params)


def with_params(controller, params: Params):
    """``controller`` with the gains of ``params``, same route (memory stays valid).

    ``dataclasses.replace`` builds a new controller: a PlanarController's ``__post_init__``
    derives the path plan and locomotion constants from the new gains, a Px4Controller its
    torque scales from PX4's parameters (its memory, integrators included, carries over); an
    omni controller takes eq. 29's and the geometric law's (its memory, the disturbance
    estimate and the position integral included, carries over).
    """
    if isinstance(controller, PlanarController):
        return dataclasses.replace(controller, **planar_gains(params))
    if isinstance(controller, Px4Controller):
        return dataclasses.replace(controller, gains=params.px4_gains())
    if isinstance(controller, _omni_module().OmniController):
        return dataclasses.replace(controller, **omni_gains(params))
    return controller


def plan_memory(controller, state: VehicleState, previous_memory=None):
    """The memory a controller built for a new plan starts from at ``state``: a rotor failure
    the previous plan's controller knew (its memory's ``fault``) stays known, so a switch to
    LAND after a failure keeps flying on the rotors left
    (:func:`hexlink.control.fault_tolerance.carry`). Every place that rebuilds a controller
    (the companion, replay, the in-process runner) starts it here."""
    known = carry(getattr(previous_memory, "fault", None))
    if known is None:
        return controller.initial_memory(state)
    return controller.initial_memory(state, known)


def retarget(controller, memory, waypoint: Waypoint, state: VehicleState):
    """``(controller, memory)`` flying to ``waypoint`` instead, the flight going on: the
    runner's answer to a new epoch of an OFFBOARD plan after another (a streamed setpoint
    moved; :mod:`hexlink.flight_plan`). Pure: the same arguments give the same controller
    and memory (replay does what the companion did).

    The route becomes one leg to ``waypoint`` and the loop flies to its end again, while
    everything else in its memory goes on: the path loop's reference keeps its position,
    velocity, acceleration, smoothing stages and integral (the leg starts where the
    reference is, so nothing steps; its heading turns from the reference's), the paper's
    loop its heading reference, the omni loop its disturbance estimate (its leg starts at
    the vehicle, and an attitude step beyond the shaper's angle is shaped as at any
    switch). A rotor failure known stays known. Rebuilding instead would start the
    reference from rest at every update of a moving setpoint, braking the vehicle each time.
    """
    if controller is None or memory is None:
        return controller, memory
    if isinstance(controller, PlanarController):
        guidance = memory.guidance
        if isinstance(guidance, path_loop.PathMemory):
            route = build_route(guidance.p_ref, (waypoint,))
            guidance = guidance._replace(vertex=1, done=False, hold_until_s=NOT_HOLDING,
                                         leg_yaw_start=guidance.yaw_ref)
        else:
            route = build_route(state.position_ned_m, (waypoint,))
            guidance = lelkov_loop.GuidanceMemory(1, guidance.yaw_ref, NOT_HOLDING, False)
        return dataclasses.replace(controller, route=route), memory._replace(guidance=guidance)
    if isinstance(controller, _omni_module().OmniController):
        return _retarget_omni(controller, memory, waypoint, state)
    return controller, memory


def _retarget_omni(controller, memory, waypoint: Waypoint, state: VehicleState):
    from hexlink.control.attitude_shaper import (
        plan_turn,
        shaped_attitude,
        shaper_limits,
        turn_active,
    )
    from hexlink.geometry import euler_to_quat, quat_to_euler

    t = state.time_s
    goal_in_force = memory.goal_quaternions[memory.vertex]
    if turn_active(memory.turn, t):
        attitude_in_force = shaped_attitude(memory.turn, t, controller.control_period_s)[0]
    else:
        attitude_in_force = goal_in_force
    yaw = waypoint.yaw_rad if waypoint.yaw_rad is not None else quat_to_euler(goal_in_force)[2]
    goal = euler_to_quat(waypoint.roll_rad, waypoint.pitch_rad, yaw)
    turn = memory.turn
    if goal != goal_in_force:
        turn = (plan_turn(attitude_in_force, goal, t, shaper_limits(controller.model, controller.gains))
                if controller.attitude_shaping and controller.smoothing_s is None else turn)
    new = dataclasses.replace(controller, route=build_route(state.position_ned_m, (waypoint,)),
                              roll_pitch_rad=((0.0, 0.0), (waypoint.roll_rad, waypoint.pitch_rad)))
    memory = memory._replace(
        goal_quaternions=(state.quaternion, goal), vertex=1, hold_until_s=NOT_HOLDING, done=False,
        switch_time_s=t, from_position_ned_m=controller.route.vertices[memory.vertex],
        from_quaternion=attitude_in_force, turn=turn)
    return new, memory


def report_failure(controller, memory, rotor: int, effectiveness: float, time_s: float):
    """``memory`` once the controller knows that rotor ``rotor`` keeps ``effectiveness`` of its
    thrust from ``time_s`` (an injected failure the companion passed on); unchanged when no
    controller flies or it has no fault-tolerant control."""
    if controller is None or memory is None or not hasattr(controller, "report_failure"):
        return memory
    return controller.report_failure(memory, rotor, effectiveness, time_s)


class ControlStep(NamedTuple):
    """One control step of a plan (:func:`control_step`)."""

    thrusts_n: list[float]
    memory: Any
    info: Any
    progress: FlightProgress | None
    flying: bool
    touchdown: ContactMemory = CONTACT_START


def control_step(controller, memory, plan: FlightPlan, state: VehicleState,
                 touchdown: ContactMemory = CONTACT_START, lift: Lift | None = None,
                 height_sigma_m: float = 0.0) -> ControlStep:
    """Run the controller on ``state`` if ``plan`` flies (armed, not idle), else zero thrust
    (N, motors 1..6), with the plan's progress (which waypoints are reached).

    ``touchdown`` and ``lift`` (:func:`hexlink.ground_contact.touchdown_lift` of the airframe;
    None: judged on the resting evidence alone): a descent onto the route's last vertex on the
    ground is arrived at ground contact (:func:`hexlink.ground_contact.touchdown_info`, the rule the in-process runner follows
    too), its rotors idle once it is maybe landed there; ``height_sigma_m`` (the navigation
    filter's vertical 1-sigma, 0 on the truth) widens the ground band; the step returns the
    contact memory for the next step."""
    if not (plan.armed and plan.kind != PlanKind.IDLE and controller is not None):
        return ControlStep([0.0] * 6, memory, None, None, False)
    thrusts, memory, info = controller.step(state, memory)
    touchdown, info, thrusts = touchdown_info(touchdown, controller.route, info, state, thrusts, lift,
                                              height_sigma_m)
    done = bool(info.done)
    reached = len(plan.waypoints) if done else max(0, info.target_index - 1)
    return ControlStep(thrusts, memory, info, FlightProgress(plan.epoch, reached, done), True, touchdown)
