"""The vehicle's facade: :class:`Vehicle`, one object with the runner's API.

It owns the vehicle's parts (:mod:`hexlink.vehicle` lists them), routes every input to the
one that owns it, and drains what they said, followed by the on-change telemetry. The
rules the vehicle follows are in the package docstring (:mod:`hexlink.vehicle`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink import telemetry
from hexlink.airframe import AIRFRAME_NAMES
from hexlink.battery_link import BatteryReading
from hexlink.flight_plan import FlightPlan, FlightProgress
from hexlink.mission.feasibility import check_mission
from hexlink.mission.items import Mission, MissionError, MissionItem
from hexlink.mission.transfer import (
    MISSION_TYPE_FENCE,
    MISSION_TYPE_RALLY,
    AreaCommitted,
    CurrentRequested,
    MissionCleared,
    MissionCommitted,
    MissionTransfer,
    UploadFailed,
)
from hexlink.mission.validate import ItemProblem
from hexlink.motor_outputs import MotorRange, motor_range_of
from hexlink.params import ParamRefused, Params
from hexlink.signing import is_harmless, is_trusted
from hexlink.state import VehicleState
from hexlink.vehicle.battery_guard import BatteryGuard
from hexlink.vehicle.commander import Commander
from hexlink.vehicle.commands import CommandHandler
from hexlink.vehicle.failure_injection import FailureInjected
from hexlink.vehicle.fence_guard import FenceGuard
from hexlink.vehicle.follow_me import FOLLOW_MESSAGES, FollowMe
from hexlink.vehicle.guided import Guided
from hexlink.vehicle.land_detector import LandDetector
from hexlink.vehicle.link_loss import LinkLossMonitor
from hexlink.vehicle.log_transfer import LOG_MESSAGES, LogStore
from hexlink.vehicle.maintenance import Maintenance
from hexlink.vehicle.manual import MANUAL_MESSAGES, ManualControl
from hexlink.vehicle.mission_progress import MissionProgress
from hexlink.vehicle.modes import custom_mode_of
from hexlink.vehicle.navigation_health import NavigationHealth
from hexlink.vehicle.navigator import Navigator
from hexlink.vehicle.offboard import SETPOINT_MESSAGES, Offboard
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.reporter import Reporter, Status, landed_state
from hexlink.vehicle.runner_commands import RunnerCommands
from hexlink.vehicle.state_watch import StateWatch, is_usable

__all__ = ["DEFAULT_HOME", "HANDLED_MESSAGES", "Vehicle"]

DEFAULT_HOME = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich): latitude, longitude (deg), altitude AMSL (m)."""

_REFUSAL_NOTE_S = 5.0  # at most one "unsigned message dropped" STATUSTEXT this often

_MISSION_MESSAGES = frozenset({
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST",
})
_PARAM_MESSAGES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})

HANDLED_MESSAGES = _MISSION_MESSAGES | _PARAM_MESSAGES | frozenset({
    "HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "PING", "SET_HOME_POSITION"}) | (
    SETPOINT_MESSAGES | LOG_MESSAGES | MANUAL_MESSAGES | FOLLOW_MESSAGES)
"""Every message type :meth:`Vehicle.handle` acts on (a link may decode only these)."""


class Vehicle(RunnerCommands):
    """Modes, arming, mission progress, failsafes and telemetry of one vehicle (sans-IO).

    Parameters
    ----------
    airframe_kind : str
        ``"planar-hex"`` or ``"omni-hex"``; only the omni-hex flies attitude waypoints.
    home : (lat_deg, lon_deg, alt_amsl_m)
        The local NED origin, on the ground; :func:`load_mission` replaces it with the
        mission's home while disarmed.
    params : Params, optional
        Shared with the controller runner (see the package docstring); a new one if None.
    system_id, component_id : int
        Ours (MAVSDK only talks to 1/1 as an autopilot).
    link_loss_action : str, optional
        ``"continue"``, ``"hold"``, ``"return"`` or ``"land"``: sets ``NAV_DLL_ACT``.
        None leaves the parameter as it is (default "continue").
    require_signing : bool
        Refuse unsigned messages that would change anything (see the package docstring).
    motors : MotorRange, optional
        The motors' thrust range, which normalises the thrusts in the motor telemetry
        (ACTUATOR_OUTPUT_STATUS, SERVO_OUTPUT_RAW, VFR_HUD's throttle); the default
        airframe's of ``airframe_kind`` if None.
    hover_thrust_n : float, optional
        The collective thrust, N, that holds the airframe still
        (:func:`hexlink.ground_contact.hover_thrust_n`): the land detector then also takes
        ground contact for landed while the vehicle is flown onto the ground. None (default):
        by the height alone.

    Attributes
    ----------
    params : Params
    refused_unsigned : int
        Messages dropped because signing is required and they were not signed.
    """

    def __init__(
        self,
        airframe_kind: str,
        home: tuple[float, float, float] = DEFAULT_HOME,
        params: Params | None = None,
        system_id: int = 1,
        component_id: int = 1,
        link_loss_action: str | None = None,
        *,
        require_signing: bool = False,
        motors: MotorRange | None = None,
        hover_thrust_n: float | None = None,
    ) -> None:
        if airframe_kind not in AIRFRAME_NAMES:
            raise ValueError(
                f"unknown airframe kind {airframe_kind!r}; expected one of "
                f"{', '.join(AIRFRAME_NAMES)}")
        self.airframe_kind = airframe_kind
        self.system_id = system_id
        self.component_id = component_id
        self.require_signing = require_signing
        self.params = params if params is not None else Params(
            system_id=system_id, component_id=component_id, airframe_kind=airframe_kind)
        if link_loss_action is not None:
            self.params.set_link_loss_action(link_loss_action)
            self.params.pop_events()
        self.refused_unsigned = 0
        self._last_refusal_note_s = -math.inf
        self._gcs_s = 0.0  # the ground-station clock of the last call (tick)

        self._outbox = Outbox()
        self._transfer = MissionTransfer(system_id=system_id, component_id=component_id,
                                         feasibility=self._mission_problem)
        self._progress = MissionProgress()
        self._watch = StateWatch()
        self._rotor_failure_mode = ""  # the control mode after a rotor failure (on_rotor_failure)
        self._land = LandDetector(hover_thrust_n)
        self._link = LinkLossMonitor()
        self._navigator = Navigator(airframe_kind, home, self.params, self._transfer,
                                    self._progress, self._watch, self._land, self._outbox)
        self._commander = Commander(self.params, self._navigator, self._progress, self._watch,
                                    self._land, self._outbox)
        self._fence = FenceGuard(self.params, self._transfer, self._navigator, self._outbox)
        self.utc_offset_s: float | None = None
        """UTC = now_s + this (NAV_DELAY until a time of day); None: no UTC clock."""
        self._navigator.tracker.utc_s = lambda: (
            None if self.utc_offset_s is None else self._reporter.now_s + self.utc_offset_s)
        self._reporter = Reporter(system_id, self._transfer, self._status,
                                  motors if motors is not None else motor_range_of(airframe_kind),
                                  changes_status=self._changes_status)
        self._guided = Guided(Offboard(airframe_kind == "omni-hex", system_id, component_id, self._outbox),
                              self.params, self._navigator, self._commander, self._watch, self._land,
                              self._reporter, self._outbox, gcs_clock=lambda: self._gcs_s)
        self._commands = CommandHandler(system_id, component_id, self._commander,
                                        self._navigator, self._reporter, self.params,
                                        self._outbox, self._guided)
        self._navigation = NavigationHealth(self._commander, self._outbox, self._reporter.scheduler)
        self._reporter.navigation = self._navigation
        self._commander.preflight = self._navigation.arm_problem
        self._maintenance = Maintenance(system_id, component_id, self._commander, self._commands, self._watch,
                                        self._land, self._outbox, lambda: self._reporter.now_s)
        self._battery = BatteryGuard(self.params, self._commander, self._land, self._outbox)
        clocks = (lambda: self._reporter.now_s, lambda: self._gcs_s)
        omni = airframe_kind == "omni-hex"
        self._manual = ManualControl(system_id, self.params, self._commander, self._navigator, self._watch,
                                     self._land, self._outbox, clocks, omni=omni)
        self._follow = FollowMe(self.params, self._commander, self._navigator, self._watch, self._land,
                                self._outbox, clocks, omni=omni)

    # == read-only state ==================================================================

    @property
    def plan(self) -> FlightPlan:
        """What to fly; ``epoch`` increases whenever anything in it changes."""
        return self._navigator.plan

    @property
    def armed(self) -> bool:
        return self._commander.armed

    @property
    def mode(self) -> str:
        """The :class:`Mode` in force (shown in the next HEARTBEAT)."""
        return self._commander.mode

    @property
    def custom_mode(self) -> int:
        return custom_mode_of(self._commander.mode)

    @property
    def home(self) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of the local origin."""
        return self._navigator.home

    @property
    def mission(self) -> Mission:
        """The committed mission and the home it is flown about."""
        return Mission(self._transfer.mission, self._navigator.home, self._transfer.fence,
                       self._transfer.rally)

    @property
    def current_seq(self) -> int:
        return self._transfer.current_seq

    @property
    def mission_state(self) -> int:
        """MISSION_STATE_* as MISSION_CURRENT reports it."""
        return int(self._progress.state)

    @property
    def state_valid(self) -> bool:
        return self._watch.valid

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE as EXTENDED_SYS_STATE reports it."""
        return landed_state(
            state_valid=self._watch.valid, on_ground=self._land.on_ground,
            armed=self._commander.armed, climbing=self._navigator.climbing(),
            landing=self._navigator.landing_intended())

    @property
    def link_lost(self) -> bool:
        return self._link.lost

    @property
    def log_store(self) -> LogStore | None:
        """Where the log protocol finds its logs (:mod:`hexlink.vehicle.log_transfer`); None (default): none."""
        return self._maintenance.logs.store

    @log_store.setter
    def log_store(self, store: LogStore | None) -> None:
        self._maintenance.logs.store = store

    def pop_events(self) -> list[FailureInjected]:
        """What the vehicle accepted that its runner must act on, oldest first, forgotten
        here: a :class:`~hexlink.vehicle.failure_injection.FailureInjected` per rotor of each
        accepted MAV_CMD_INJECT_FAILURE (the companion passes them to the plant and the
        controller)."""
        return self._commands.pop_events()

    def arming_problem(self) -> str | None:
        """Why arming would be refused now (one sentence), or None."""
        return self._commander.arming_problem()

    # == the runner's entry points ========================================================

    def handle(self, msg: Any, now_s: float, *, gcs_s: float | None = None) -> list:
        """Answer one message from a ground station at sim time ``now_s`` and ground-station
        time ``gcs_s`` (:meth:`tick`); returns the messages to send."""
        self._reporter.clock(now_s)
        gcs = self._gcs_clock(now_s, gcs_s)
        if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == self.component_id:
            return self._drain()  # our own messages looped back
        kind = msg.get_type()
        trusted = not self.require_signing or is_trusted(msg)
        if not trusted and not is_harmless(msg):
            self._refuse_unsigned(msg, gcs)
            return self._drain()
        if kind == "HEARTBEAT":
            # Our own system's components are not a ground station.
            if trusted and msg.get_srcSystem() != self.system_id and self._link.heartbeat(gcs):
                self._outbox.say("GCS link regained", mavlink2.MAV_SEVERITY_NOTICE)
        elif kind in _MISSION_MESSAGES:
            # Its MISSION_CURRENT replies report the mission state in force.
            self._transfer.mission_state = self.mission_state
            self._outbox.extend(self._transfer.handle(msg, gcs))
            self._on_transfer_events()
        elif kind in _PARAM_MESSAGES:
            self._outbox.extend(self.params.handle(msg))
            self._on_param_events()
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._commands.on_command(msg, gcs)  # its retry window is the station's
        elif kind == "SET_MODE":
            self._commands.on_set_mode(msg)
        elif kind in SETPOINT_MESSAGES:
            self._guided.on_setpoint(msg, now_s, gcs)  # the stream's age is the station's
        elif kind in MANUAL_MESSAGES:
            self._manual.on_message(msg, gcs)  # the sticks' age is a person's: wall time
        elif kind in FOLLOW_MESSAGES:
            self._follow.on_message(msg, now_s, gcs)
        elif kind == "SET_HOME_POSITION":
            self._commands.on_set_home_position(msg)
        elif kind in LOG_MESSAGES:
            self._maintenance.on_log_message(msg)
        elif kind == "PING" and msg.target_system == 0:
            self._outbox.append(telemetry.ping_reply(msg))  # a request; others are answers
        return self._drain()

    def tick(self, now_s: float, *, gcs_s: float | None = None) -> list:
        """Telemetry that is due, transfer retries, staleness and link-loss checks.

        Two clocks (README, "Time"): ``now_s`` is sim time (the state's staleness, and the
        boot clock the telemetry is stamped with); ``gcs_s`` is the ground-station clock
        (wall seconds in the pair; ``now_s`` if None), on which a ground station's
        silence (COM_DL_LOSS_T), the stream intervals it asked for and the mission
        protocol's retries are timed, as the station times them itself."""
        self._reporter.clock(now_s)
        gcs = self._gcs_clock(now_s, gcs_s)
        self._outbox.note(self._watch.check(now_s))
        self._outbox.extend(self._transfer.tick(gcs))
        self._on_transfer_events()
        self._check_link(gcs)
        self._guided.tick(gcs)
        self._manual.tick(gcs)
        self._maintenance.tick()
        self._outbox.extend(self._reporter.due(gcs))
        return self._drain()

    def observe(
        self,
        state: VehicleState | None,
        thrusts_n: Sequence[float],
        progress: FlightProgress | None,
        now_s: float,
        *,
        gcs_s: float | None = None,
    ) -> list:
        """Take the result of one control step at sim time ``now_s`` (ground-station time
        ``gcs_s``, :meth:`tick`); returns event messages (progress, landed)."""
        self._reporter.clock(now_s)
        gcs = self._gcs_clock(now_s, gcs_s)
        if state is not None and is_usable(state):
            self._outbox.note(self._watch.accept(state, now_s))
            self._land.update(state, self._commander.armed, now_s, thrusts_n,
                              descending=self._navigator.descending_to_ground())
            breach_mode = self._fence.check(state.position_ned_m, mode=self._commander.mode,
                                            in_flight=self._commander.armed and not self._land.on_ground)
            if breach_mode is not None:
                self._commander.set_mode(breach_mode)
            self._guided.follow(now_s)
            self._manual.follow(now_s)
            self._follow.follow(now_s)
        else:
            self._outbox.note(self._watch.reject("the vehicle state is missing or not finite"))
        self._maintenance.observe(state if self._watch.valid else None, now_s)
        self._reporter.thrusts(thrusts_n)
        if progress is not None:
            self._commander.on_progress(progress)
        self._commander.check_auto_disarm(now_s, gcs)
        return self._drain()

    def observe_battery(self, reading: BatteryReading, now_s: float) -> list:
        """The plant's BATTERY_STATUS, for the failsafe (:mod:`hexlink.vehicle.battery_guard`); returns what to send."""
        self._reporter.clock(now_s)
        self._battery.observe(reading, now_s)
        return self._drain()

    def on_navigation(self, report: Any, now_s: float) -> list:
        """Take the navigation filter's report after a control step flown on the estimate
        (:class:`hexlink.estimation.stage.NavigationReport`; never called in truth mode):
        its health goes into the telemetry and the arming checks, and a failure verdict
        while armed lands the vehicle (:mod:`hexlink.vehicle.navigation_health`). Returns
        what to send (nothing, mostly: it runs at the control rate)."""
        self._reporter.clock(now_s)
        return self._drain() if self._navigation.update(report, now_s) else []

    # == direct control (the runner's own commands; replies go out with the next call) ====

    def load_mission(self, mission: Mission) -> None:
        """Commit ``mission`` as if uploaded (the atomic rule and the feasibility checks
        included); the home follows the mission's while disarmed. Raises
        :class:`MissionError` (one sentence) if it is refused, keeping mission and home."""
        old_home = self._navigator.home
        if not self._commander.armed:
            self._navigator.set_home(mission.home)
        # Straight into the store (no degE7 round trip): a file flies exactly its waypoints.
        # A ground station's upload that this cuts off is told so (OPERATION_CANCELLED).
        try:
            self._outbox.extend(self._transfer.replace_mission(mission.items))
            self._transfer.replace_area(MISSION_TYPE_FENCE, mission.fence)
            self._transfer.replace_area(MISSION_TYPE_RALLY, mission.rally)
        except MissionError:
            self._navigator.set_home(old_home)
            raise
        self._on_transfer_events()

    # == inside ===========================================================================

    @property
    def gcs_now_s(self) -> float:
        """The ground-station clock of the call the vehicle is in (s; :meth:`tick`)."""
        return self._gcs_s

    def _gcs_clock(self, now_s: float, gcs_s: float | None) -> float:
        """The ground-station clock of this call: ``gcs_s``, or ``now_s`` with one clock."""
        self._gcs_s = now_s if gcs_s is None else gcs_s
        return self._gcs_s

    def _mission_problem(self, items: Sequence[MissionItem]) -> ItemProblem | None:
        """Whether the vehicle can fly ``items``: about its home as it is now, with its
        parameters as they are now (the transfer asks at an upload's final ACK)."""
        return check_mission(items, self._navigator.home, self.params.feasibility_limits())

    def _status(self) -> Status:
        battery, charge = self._battery.status(self._reporter.now_s)
        return Status(
            custom_mode=self.custom_mode, armed=self._commander.armed,
            state_valid=self._watch.valid, state=self._watch.state,
            landed_state=self.landed_state, mission_state=self.mission_state,
            home=self._navigator.home, armable=self._commander.arming_problem() is None,
            rotor_failure_mode=self._rotor_failure_mode,
            geofence=(self._fence.present, self._fence.healthy),
            failsafe_state=self._navigation.failsafe_state, battery=battery, battery_charge=charge,
            home_ned_m=self._navigator.home_ned_m)

    def _changes_status(self) -> Status:
        """:meth:`_status` with only what the on-change messages say (mode, armed, the
        system status's inputs, landed and mission state): taken after every call, so the
        arming checks, the battery and the fence are left out (Status's defaults)."""
        # Positional, in Status's field order (every control step: keywords cost more).
        return Status(self.custom_mode, self._commander.armed, self._watch.valid, None, self.landed_state,
                      self.mission_state, self._navigator.home, False, self._rotor_failure_mode, (False, True),
                      self._navigation.failsafe_state)

    def _drain(self) -> list:
        """What the parts said in this call, then the on-change telemetry."""
        self._outbox.extend(self._reporter.changes())
        return self._outbox.drain()

    def _on_transfer_events(self) -> None:
        for event in self._transfer.pop_events():
            match event:
                case MissionCommitted(count=count):
                    self._commander.on_mission_committed(count)
                case MissionCleared():
                    self._commander.on_mission_cleared()
                case CurrentRequested(seq=seq):
                    self._commander.jump_to(seq)
                case AreaCommitted(mission_type=kind, count=count):
                    self._fence.on_committed(kind, count)
                case UploadFailed(reason=reason):
                    self._outbox.say(f"Mission upload failed: {reason}",
                                     mavlink2.MAV_SEVERITY_WARNING)

    def _on_param_events(self) -> None:
        for event in self.params.pop_events():
            if isinstance(event, ParamRefused):
                self._outbox.say(f"Parameter refused: {event.reason}",
                                 mavlink2.MAV_SEVERITY_WARNING)

    def _refuse_unsigned(self, msg: Any, now_s: float) -> None:
        self.refused_unsigned += 1
        if now_s - self._last_refusal_note_s >= _REFUSAL_NOTE_S or now_s < self._last_refusal_note_s:
            self._last_refusal_note_s = now_s
            # Short enough for one STATUSTEXT with the common message names.
            self._outbox.say(f"Unsigned {msg.get_type()} from {msg.get_srcSystem()}/"
                             f"{msg.get_srcComponent()} dropped", mavlink2.MAV_SEVERITY_WARNING)

    def _check_link(self, now_s: float) -> None:
        commander = self._commander
        response = self._link.check(
            now_s, timeout_s=self.params.link_loss_timeout_s,
            action=self.params.link_loss_action,
            in_flight=commander.armed and not self._land.on_ground, mode=commander.mode)
        if response is None:
            return
        self._outbox.say(response.text, response.severity)
        if response.mode is not None:
            commander.set_mode(response.mode)  # its refusal, if any, goes unsaid
