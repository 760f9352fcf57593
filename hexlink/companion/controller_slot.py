"""The controller the companion flies: one per plan epoch, its gains from the parameters (sans-IO).

* A new ``plan.epoch`` rebuilds the controller (:func:`hexlink.controllers.make_controller`)
  on a route from where the vehicle is through ``plan.waypoints``; a disarmed or idle plan
  has none (motors off). The log gets the preamble and a plan marker (what replay rebuilds
  from), after the state that caused the rebuild and before the answer to it.
* An OFFBOARD plan after an OFFBOARD plan moves the target only: the controller is
  retargeted, its memory kept (:func:`hexlink.controllers.retarget`); the log gets the same
  marker, and replay retargets by the same rule.
* Parameters take effect in flight: when ``params.version`` changes, the controller is
  rebuilt with the new gains (:func:`hexlink.controllers.with_params`) on the same route and
  memory, so the flight goes on without a jolt; a gains marker goes to the log. A plan is
  never rebuilt for a parameter (a new route starts its reference from rest).
* A descent onto the route's last vertex on the ground is arrived at ground contact
  (:func:`hexlink.controllers.control_step` with the airframe's lift, its weight,
  :mod:`hexlink.ground_contact`), as in-process: the step's progress says the plan is done.
* A rotor failure learnt goes into the controller's memory
  (:func:`hexlink.controllers.report_failure`); a controller rebuilt later takes it over
  (:func:`hexlink.controllers.plan_memory`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hexlink.airframe import Airframe
from hexlink.companion.flight_log import FlightLog, PreambleFacts
from hexlink.controllers import (
    control_step,
    make_controller,
    plan_memory,
    report_failure,
    retarget,
    with_params,
)
from hexlink.flight_plan import FlightPlan, FlightProgress, PlanKind
from hexlink.ground_contact import CONTACT_START, touchdown_lift
from hexlink.log_preamble import params_marker_messages, plan_marker_messages
from hexlink.params import Params
from hexlink.state import VehicleState

__all__ = ["ControllerSlot"]


class ControllerSlot:
    """The controller and its memory for the plan epoch it was built for (module docstring).

    Parameters
    ----------
    airframe : the controller's model of the airframe.
    controller_name : one of :func:`hexlink.controllers.controller_names` for the airframe.
    control_period_s : s, the controller's fixed period.
    flight_log : where the rebuilds' preamble and markers go.
    preamble : what the log's preamble says now (called at each rebuild).

    Attributes
    ----------
    controller : a controller of :mod:`hexlink.controllers`, or None (motors off).
    rebuilds : controllers built for a new plan epoch.
    gains_changes : controllers rebuilt for new gains.
    """

    def __init__(self, airframe: Airframe, controller_name: str, control_period_s: float, flight_log: FlightLog,
                 preamble: Callable[[], PreambleFacts]):
        self.airframe = airframe
        self.controller_name = controller_name
        self.control_period_s = control_period_s
        self.flight_log = flight_log
        self.preamble = preamble
        self.controller: Any = None
        self.memory: Any = None
        self.built_epoch: int | None = None
        self.built_kind: str | None = None  # the kind of the plan built for (OFFBOARD retargets)
        self.params_version: int | None = None  # params.version the gains are from
        self.rebuilds = 0
        self.gains_changes = 0
        # A descent onto a ground waypoint ends at ground contact (hexlink.ground_contact).
        self._lift = touchdown_lift(airframe)
        self._touchdown = CONTACT_START

    def forget_plan(self) -> None:
        """Rebuild at the next step, whatever the plan (the plant restarted)."""
        self.built_epoch = None
        self.built_kind = None

    def follow(self, plan: FlightPlan, state: VehicleState, params: Params | None) -> None:
        """Before a step on ``state``: rebuild for a new plan epoch, take new gains."""
        if plan.epoch != self.built_epoch:
            self._rebuild(plan, state, params)
        if params is not None and params.version != self.params_version:
            # Gains changed in flight: same route and memory, new gains.
            self.params_version = params.version
            if self.controller is not None:
                self.controller = with_params(self.controller, params)
                self.gains_changes += 1
                self.flight_log.write_messages(params_marker_messages(params))
                self.flight_log.forget_preamble()

    def report_failure(self, rotor: int, effectiveness: float, time_s: float) -> None:
        """Rotor ``rotor`` (1..6) keeps ``effectiveness`` of its thrust from ``time_s``."""
        self.memory = report_failure(self.controller, self.memory, rotor, effectiveness, time_s)

    def step(self, plan: FlightPlan, state: VehicleState,
             height_sigma_m: float = 0.0) -> tuple[Any, Any, FlightProgress | None, bool]:
        """One control step: (thrusts N, the step's info, progress, flying); ``height_sigma_m``:
        the navigation filter's vertical 1-sigma (0 on the truth), for the ground band."""
        thrusts, self.memory, info, progress, flying, self._touchdown = control_step(
            self.controller, self.memory, plan, state, self._touchdown, self._lift, height_sigma_m)
        return thrusts, info, progress, flying

    def _rebuild(self, plan: FlightPlan, state: VehicleState, params: Params | None) -> None:
        self.built_epoch = plan.epoch
        previous_kind, self.built_kind = self.built_kind, plan.kind
        self.rebuilds += 1
        # Replay rebuilds the same controller from these: logged after the state that
        # caused the rebuild and before the answer to it.
        self.flight_log.write_preamble(self.preamble())
        self.flight_log.write_messages(plan_marker_messages(plan, state.position_ned_m))
        if self._retargets(plan, previous_kind):
            self.controller, self.memory = retarget(self.controller, self.memory, plan.waypoints[0], state)
            return
        if not plan.armed or plan.kind == PlanKind.IDLE:
            self.controller = self.memory = None
            return
        self.controller = make_controller(self.airframe, self.controller_name, state.position_ned_m,
                                          plan.waypoints, self.control_period_s, params)
        self.params_version = None if params is None else params.version
        self.memory = plan_memory(self.controller, state, self.memory)

    def _retargets(self, plan: FlightPlan, previous_kind: str | None) -> bool:
        """An OFFBOARD plan right after another, with a controller flying: a target moved."""
        return (plan.kind == PlanKind.OFFBOARD and previous_kind == PlanKind.OFFBOARD and plan.armed
                and len(plan.waypoints) == 1 and self.controller is not None)
