"""The vehicle: modes, arming, mission progress and failsafes, as a sans-IO state machine.

:class:`Vehicle` implements :class:`~hexlink.flight_plan.VehicleProtocol`. It takes the
ground stations' messages (``handle``), the time (``tick``) and what the controller did
(``observe``), returns the MAVLink messages to send, and says what to fly as a
:class:`~hexlink.flight_plan.FlightPlan` (``plan``). It never touches a socket or a clock.

How a runner (the companion) drives it
--------------------------------------
- Every message from the GCS link: ``replies = vehicle.handle(msg, now_s)``; send each
  reply to the peer the message came from (replies carry their target ids) or to all.
- About 50 Hz or faster (at least twice the fastest stream, 10 Hz): ``vehicle.tick(now_s)``
  returns telemetry and protocol retries; send them to every peer.
- After every control step: ``vehicle.observe(state, thrusts_n, progress, now_s)`` with the
  plant state (None while the plant is silent), the six thrusts commanded (N) and the
  :class:`~hexlink.flight_plan.FlightProgress` of the plan being flown (None before the
  first step of a plan); send what it returns to every peer.
- Whenever ``vehicle.plan.epoch`` changes: build a new route from the current position
  through ``plan.waypoints`` and report progress against the new epoch. Kind ``IDLE``
  means zero thrust whatever ``plan.armed`` says (armed and idle is "armed on the ground,
  waiting"); ``plan.armed`` False means zero thrust whatever the kind.
- Whenever ``vehicle.params.version`` changes: rebuild the controller with
  ``params.locomotion_gains()``, ``params.lelkov_gains()`` and ``params.path_gains()``,
  keeping its route and memory (gains take effect in flight). Acceptance radius, takeoff
  and return altitudes and the landing speed go into the waypoints and apply from the next
  plan; a plan is never rebuilt for a parameter change, because a new route starts its
  reference from rest and would brake the vehicle.

Decisions the specification left open (MAVLINK.md, DESIGN.md)
---------------------------------------------------------------
- Modes are PX4's AUTO sub modes only; the vehicle boots in AUTO.LOITER ("Hold"), which
  on the ground means "armed, motors idle, waiting". Other main modes are DENIED.
- Arming: refused (TEMPORARILY_REJECTED) without a valid state, and (DENIED) in
  AUTO.MISSION without a flyable mission. Arming in AUTO.MISSION flies the mission at
  once (PX4 does the same); in AUTO.LOITER it waits on the ground. Disarming in the air
  is DENIED. ``param2 = 21196`` forces either. Result codes: TEMPORARILY_REJECTED when
  waiting can fix it (no state yet), DENIED when the operator must act.
- Takeoff, land and return need the vehicle armed. NAV_TAKEOFF's param 7 is AMSL in
  COMMAND_LONG (PX4, MAVLink); NaN or 0 take ``MIS_TAKEOFF_ALT``; an altitude below home
  plus 0.5 m is refused with a sentence saying that param 7 is AMSL. NAV_LAND lands where
  the vehicle is (its latitude/longitude are not used).
- Start: DO_SET_MODE AUTO.MISSION resumes at the current item (MAVSDK's pause/resume),
  or restarts from item 0 after a completed mission; MISSION_START starts at ``param1``
  (its ``param2``, the last item, is not supported and ignored); ``start_mission()``
  starts at item 0.
- Mission progress: MISSION_ITEM_REACHED for every item in order, DO_ items included
  when the vehicle passes them (right after the navigation item before them, or at the
  start); MISSION_CURRENT on every change and at 1 Hz. After the last item the mission is
  COMPLETE and the vehicle holds at the last waypoint in AUTO.LOITER, or, when the mission
  ends on the ground (last item NAV_LAND or NAV_RETURN_TO_LAUNCH, or a waypoint at ground
  level), lands there, stays in AUTO.MISSION and disarms once landed.
- NAV_LAND items are flown as PX4 does: level to above the landing point, then straight
  down; return (mode and item) climbs to ``RTL_RETURN_ALT`` if lower, flies home level and
  comes straight down. Every final descent runs its last 2 m at ``MPC_LAND_SPEED``.
- The atomic mission rule: a new mission replaces the old one only at the upload's final
  ACK. If the vehicle is flying a mission then, it switches to the new one at item 0 and
  says so in a STATUSTEXT (or holds, saying why, if the new one cannot be flown); in any
  other mode the new mission waits, NOT_STARTED. A clear while flying a mission holds.
- A committed mission that this airframe cannot fly (attitude waypoints on the planar
  hex) stays stored, is reported by STATUSTEXT, and is refused at start and arming.
- Landed state: on the ground when within 0.15 m of the ground plane (down = 0, the flat
  ground at home) and slower than 0.3 m/s, for 0.3 s (at once at start-up); TAKEOFF and
  LANDING while a takeoff or a final descent is being flown. Auto-disarm
  ``COM_DISARM_LAND`` s after a landing (only after the vehicle has flown, or while a
  landing is commanded), never before take-off.
- GCS link loss: a GCS is any peer whose HEARTBEAT has a system id other than ours; after
  ``COM_DL_LOSS_T`` s without one (once one was seen), ``NAV_DLL_ACT`` decides: continue
  (default), hold, return or land; never overriding a landing already under way. The
  mode is not restored when the link comes back (PX4 neither).
- Commands are answered in the same call. A retry of an accepted action (same sender,
  command and parameters within 2 s, and for COMMAND_LONG ``confirmation`` > 0, which
  MAVSDK counts up on its resends) is ACCEPTED again without being executed again; every
  handler is idempotent besides (arming when armed, a mode already in force). Requests
  (REQUEST_MESSAGE and friends) are always served again: a retry means the answer was
  lost.
- Signing (``require_signing``): unsigned or wrongly signed messages that could change
  anything are dropped and counted in :attr:`Vehicle.refused_unsigned` (a STATUSTEXT at
  most every 5 s says so); harmless reads are answered (:func:`hexlink.signing.is_harmless`).
  Only signed HEARTBEATs count for link-loss detection, or a stranger could hold off the
  failsafe.
- The state is invalid while ``observe`` gets None (or NaN), or when it has not been
  called for 0.5 s: SYS_STATUS health clears, HEARTBEAT shows CRITICAL when armed, one
  STATUSTEXT says so; the plan is kept (there is nothing better to fly without a state).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink import telemetry
from hexlink.airframe import AIRFRAME_NAMES
from hexlink.flight_plan import IDLE_PLAN, FlightPlan, FlightProgress, PlanKind, Waypoint
from hexlink.mission.items import MAV_CMD_NAV_TAKEOFF, Mission, MissionError
from hexlink.mission.transfer import (
    CurrentRequested,
    MissionCleared,
    MissionCommitted,
    MissionTransfer,
    UploadFailed,
)
from hexlink.navigation import (
    NavSettings,
    ends_on_ground,
    hold_plan,
    land_plan,
    mission_plan,
    mission_to_waypoints,
    return_plan,
    takeoff_plan,
)
from hexlink.params import ParamRefused, Params
from hexlink.signing import is_harmless, is_trusted
from hexlink.state import VehicleState

__all__ = [
    "DEFAULT_HOME",
    "FORCE_MAGIC",
    "HANDLED_MESSAGES",
    "Mode",
    "Vehicle",
    "custom_mode_of",
    "mode_of_custom",
]

DEFAULT_HOME = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich): latitude, longitude (deg), altitude AMSL (m)."""

FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that skips the safety checks

_PX4_MAIN_AUTO = 4
_GROUND_TOLERANCE_M = 0.15  # within this of down = 0 counts as on the ground
_GROUND_SPEED_MPS = 0.3  # and slower than this
_GROUND_DEBOUNCE_S = 0.3
_STATE_TIMEOUT_S = 0.5
_RETRY_WINDOW_S = 2.0  # MAVSDK: three resends 0.5 s apart
_REFUSAL_NOTE_S = 5.0
_MIN_TAKEOFF_M = 0.5
_MAX_TAKEOFF_M = 500.0

_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
_DENIED = mavlink2.MAV_RESULT_DENIED
_TEMP_REJECTED = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
_UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED

_INFO = mavlink2.MAV_SEVERITY_INFO
_NOTICE = mavlink2.MAV_SEVERITY_NOTICE
_WARNING = mavlink2.MAV_SEVERITY_WARNING
_CRITICAL = mavlink2.MAV_SEVERITY_CRITICAL

_NO_MISSION = mavlink2.MISSION_STATE_NO_MISSION
_NOT_STARTED = mavlink2.MISSION_STATE_NOT_STARTED
_ACTIVE = mavlink2.MISSION_STATE_ACTIVE
_PAUSED = mavlink2.MISSION_STATE_PAUSED
_COMPLETE = mavlink2.MISSION_STATE_COMPLETE

_AMSL_FRAMES = frozenset({0, 5})
_RELATIVE_FRAMES = frozenset({3, 6, 10, 11})

_AUTOPILOT_VERSION = mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION

_MISSION_MESSAGES = frozenset({
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST", "MISSION_REQUEST_PARTIAL_LIST",
})
_PARAM_MESSAGES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})

HANDLED_MESSAGES = _MISSION_MESSAGES | _PARAM_MESSAGES | frozenset({
    "HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "SET_MODE"})
"""Every message type :meth:`Vehicle.handle` acts on (a link may decode only these)."""


class Mode:
    """The PX4 AUTO sub modes hexlink flies, by the names MAVProxy and QGC show."""

    TAKEOFF = "AUTO.TAKEOFF"
    LOITER = "AUTO.LOITER"  # MAVSDK "Hold"
    MISSION = "AUTO.MISSION"
    RTL = "AUTO.RTL"
    LAND = "AUTO.LAND"


_SUB_MODE = {Mode.TAKEOFF: 2, Mode.LOITER: 3, Mode.MISSION: 4, Mode.RTL: 5, Mode.LAND: 6}
_MODE_OF_SUB = {sub: mode for mode, sub in _SUB_MODE.items()}


def custom_mode_of(mode: str) -> int:
    """HEARTBEAT ``custom_mode`` of a :class:`Mode`: PX4's ``main << 16 | sub << 24``."""
    return _PX4_MAIN_AUTO << 16 | _SUB_MODE[mode] << 24


def mode_of_custom(custom_mode: int) -> str | None:
    """The :class:`Mode` of a PX4 ``custom_mode``, or None for one hexlink does not fly."""
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    return _MODE_OF_SUB.get(sub) if main == _PX4_MAIN_AUTO else None


class _Command(NamedTuple):
    """A COMMAND_LONG or COMMAND_INT, with params 5..7 as floats and the sender."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None  # COMMAND_INT's frame; None for COMMAND_LONG
    peer: tuple[int, int]


class _Outcome(NamedTuple):
    result: int
    reason: str | None = None  # a STATUSTEXT to send with the ACK
    extra: tuple = ()  # messages that follow the ACK (requested messages)


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def _whole(value: float, default: int | None = None) -> int | None:
    """A float command parameter as an integer; ``default`` when NaN or not whole-ish."""
    if not _finite(value) or abs(value) > 2**31:
        return default
    return round(value)


def _state_is_valid(state: VehicleState | None) -> bool:
    if state is None:
        return False
    try:
        values = (*state.position_ned_m, *state.velocity_ned_mps, *state.quaternion,
                  *state.body_rates_radps)
    except (TypeError, AttributeError):
        return False
    return len(values) == 13 and all(_finite(v) for v in values)


def _param_key(params: Sequence[float]) -> tuple:
    # NaN != NaN: compare parameters with NaN as None so retries match.
    return tuple(None if not _finite(p) else float(p) for p in params)


# -- the vehicle ---------------------------------------------------------------------------


class Vehicle:
    """Modes, arming, mission progress, failsafes and telemetry of one vehicle (sans-IO).

    Parameters
    ----------
    airframe_kind : str
        ``"planar-hex"`` or ``"omni-hex"``; only the omni-hex flies attitude waypoints.
    home : (lat_deg, lon_deg, alt_amsl_m)
        The local NED origin, on the ground; :func:`load_mission` replaces it with the
        mission's home while disarmed.
    params : Params, optional
        Shared with the controller runner (see the module docstring); a new one if None.
    system_id, component_id : int
        Ours (MAVSDK only talks to 1/1 as an autopilot).
    link_loss_action : str, optional
        ``"continue"``, ``"hold"``, ``"return"`` or ``"land"``: sets ``NAV_DLL_ACT``.
        None leaves the parameter as it is (default "continue").
    require_signing : bool
        Refuse unsigned messages that would change anything (see the module docstring).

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
        self._home = tuple(float(v) for v in home)
        self._transfer = MissionTransfer(system_id=system_id, component_id=component_id)
        self._scheduler = telemetry.TelemetryScheduler()

        self._armed = False
        self._mode = Mode.LOITER
        self._plan: FlightPlan = IDLE_PLAN
        self._takeoff_altitude_m = self.params.takeoff_altitude_m

        self._t0: float | None = None
        self._now = 0.0
        self._state: VehicleState | None = None
        self._state_valid = False
        self._state_time = -math.inf
        self._state_ever = False
        self._position: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._thrusts: tuple[float, ...] | None = None

        self._on_ground = True  # the vehicle starts landed at home
        self._ground_since: float | None = None
        self._has_flown = False
        self._disarm_since: float | None = None

        self._waypoints: tuple[Waypoint, ...] = ()
        self._nav_seqs: frozenset[int] = frozenset()
        self._mission_problem: str | None = "there is no mission; upload one first"
        self._mission_state: int | None = None
        self._reached = 0  # waypoints of the current plan reached, as the runner said
        self._processed = 0  # of those, the ones turned into MISSION_ITEM_REACHED

        self._gcs_seen = False
        self._last_gcs_heartbeat_s = -math.inf
        self._link_lost = False
        self._last_refusal_note_s = -math.inf
        self._recent: dict[tuple[int, int], tuple[int, tuple, float, int]] = {}

        self._outbox: list = []
        self._chunk_id = 0
        self._last_sent_mission_current: tuple | None = None
        self._last_sent_heartbeat: tuple | None = None
        self._last_sent_landed: int | None = None

        self._commands: dict[int, Callable[[_Command, float], _Outcome]] = {
            mavlink2.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink2.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink2.MAV_CMD_MISSION_START: self._cmd_mission_start,
            mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT: self._cmd_set_mission_current,
            mavlink2.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            mavlink2.MAV_CMD_NAV_LAND: self._cmd_land,
            mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._cmd_return,
            mavlink2.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
            mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_capabilities,
            mavlink2.MAV_CMD_GET_HOME_POSITION: self._cmd_get_home,
        }
        # Commands with effects: a retry within the window gets the first answer again.
        self._actions = frozenset({
            mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, mavlink2.MAV_CMD_DO_SET_MODE,
            mavlink2.MAV_CMD_MISSION_START, mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT,
            mavlink2.MAV_CMD_NAV_TAKEOFF, mavlink2.MAV_CMD_NAV_LAND,
            mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
        })

    # == read-only state ==================================================================

    @property
    def plan(self) -> FlightPlan:
        """What to fly; ``epoch`` increases whenever anything in it changes."""
        return self._plan

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> str:
        """The :class:`Mode` in force (shown in the next HEARTBEAT)."""
        return self._mode

    @property
    def custom_mode(self) -> int:
        return custom_mode_of(self._mode)

    @property
    def home(self) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of the local origin."""
        return self._home

    @property
    def mission(self) -> Mission:
        """The committed mission and the home it is flown about."""
        return Mission(self._transfer.mission, self._home)

    @property
    def current_seq(self) -> int:
        return self._transfer.current_seq

    @property
    def mission_state(self) -> int:
        """MISSION_STATE_* as MISSION_CURRENT reports it."""
        return self._mission_current_key()[2]

    @property
    def state_valid(self) -> bool:
        return self._state_valid

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE as EXTENDED_SYS_STATE reports it."""
        if not self._state_valid:
            return mavlink2.MAV_LANDED_STATE_UNDEFINED
        target = self._target_waypoint()
        climbing = self._plan.kind == PlanKind.TAKEOFF or (
            self._plan.kind == PlanKind.MISSION and target is not None
            and target.command == MAV_CMD_NAV_TAKEOFF)
        if self._on_ground:
            if self._armed and climbing:
                return mavlink2.MAV_LANDED_STATE_TAKEOFF
            return mavlink2.MAV_LANDED_STATE_ON_GROUND
        if self._landing_intended():
            return mavlink2.MAV_LANDED_STATE_LANDING
        if climbing:
            return mavlink2.MAV_LANDED_STATE_TAKEOFF
        return mavlink2.MAV_LANDED_STATE_IN_AIR

    @property
    def link_lost(self) -> bool:
        return self._link_lost

    def arming_problem(self) -> str | None:
        """Why arming would be refused now (one sentence), or None."""
        if not self._state_valid:
            return "no valid vehicle state (is the plant running?)"
        if self._mode == Mode.MISSION and self._mission_problem is not None:
            return f"AUTO.MISSION cannot start: {self._mission_problem}"
        return None

    # == the runner's entry points ========================================================

    def handle(self, msg: Any, now_s: float) -> list:
        """Answer one message from a ground station; returns the messages to send."""
        self._clock(now_s)
        if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == self.component_id:
            return self._drain()  # our own messages looped back
        kind = msg.get_type()
        trusted = not self.require_signing or is_trusted(msg)
        if not trusted and not is_harmless(msg):
            self._refuse_unsigned(msg, now_s)
            return self._drain()
        if kind == "HEARTBEAT":
            if trusted:
                self._on_gcs_heartbeat(msg, now_s)
        elif kind in _MISSION_MESSAGES:
            self._outbox += self._transfer.handle(msg, now_s)
            self._on_transfer_events(now_s)
        elif kind in _PARAM_MESSAGES:
            self._outbox += self.params.handle(msg)
            self._on_param_events()
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._on_command(msg, now_s)
        elif kind == "SET_MODE":
            self._on_set_mode_message(msg, now_s)
        return self._drain()

    def tick(self, now_s: float) -> list:
        """Telemetry that is due, transfer retries, staleness and link-loss checks."""
        self._clock(now_s)
        if self._state_valid and now_s - self._state_time > _STATE_TIMEOUT_S:
            self._lose_state("no vehicle state for 0.5 s")
        self._outbox += self._transfer.tick(now_s)
        self._on_transfer_events(now_s)
        self._check_link(now_s)
        for msg_id in self._scheduler.due(now_s):
            msg = self._build(msg_id)
            if msg is not None:
                self._outbox.append(msg)
        return self._drain()

    def observe(
        self,
        state: VehicleState | None,
        thrusts_n: Sequence[float],
        progress: FlightProgress | None,
        now_s: float,
    ) -> list:
        """Take the result of one control step; returns event messages (progress, landed)."""
        self._clock(now_s)
        if _state_is_valid(state):
            assert state is not None
            self._state = state
            self._state_time = now_s
            self._position = tuple(float(v) for v in state.position_ned_m)
            if not self._state_valid:
                self._state_valid = True
                if self._state_ever:
                    self._say("Vehicle state regained", _NOTICE)
                self._state_ever = True
            self._detect_ground(state, now_s)
        elif self._state_valid:
            self._lose_state("the vehicle state is missing or not finite")
        try:
            self._thrusts = tuple(float(t) for t in thrusts_n)[:telemetry.MOTOR_COUNT]
        except (TypeError, ValueError):
            pass
        if progress is not None:
            self._on_progress(progress, now_s)
        self._check_auto_disarm(now_s)
        return self._drain()

    # == direct control (the runner's own commands; replies go out with the next tick) ====

    def load_mission(self, mission: Mission) -> None:
        """Commit ``mission`` as if uploaded (the atomic rule included); the home follows
        the mission's while disarmed. Raises :class:`MissionError` if it is refused."""
        old_home = self._home
        if not self._armed:
            self._set_home(mission.home)
        # Straight into the store (no degE7 round trip): a file flies exactly its waypoints.
        # A ground station's upload that this cuts off is told so (OPERATION_CANCELLED).
        try:
            self._outbox += self._transfer.replace_mission(mission.items)
        except MissionError:
            self._set_home(old_home)
            raise
        self._on_transfer_events(self._now)

    def arm(self, now_s: float) -> str | None:
        """Arm; None on success, else the reason it was refused (one sentence)."""
        self._clock(now_s)
        return self._arm(now_s, force=False).reason

    def disarm(self, now_s: float, force: bool = False) -> str | None:
        """Disarm; refused in the air unless ``force``."""
        self._clock(now_s)
        return self._disarm(now_s, force=force).reason

    def start_mission(self, now_s: float) -> str | None:
        """Switch to AUTO.MISSION from the first item; None or the refusal reason."""
        self._clock(now_s)
        return self._start_mission_from(0, now_s).reason

    def hold(self, now_s: float) -> str | None:
        """AUTO.LOITER (pause)."""
        self._clock(now_s)
        return self._set_mode(Mode.LOITER, now_s).reason

    def land(self, now_s: float) -> str | None:
        """AUTO.LAND, straight down where the vehicle is."""
        self._clock(now_s)
        return self._set_mode(Mode.LAND, now_s).reason

    def return_to_launch(self, now_s: float) -> str | None:
        """AUTO.RTL."""
        self._clock(now_s)
        return self._set_mode(Mode.RTL, now_s).reason

    def takeoff(self, now_s: float, altitude_m: float | None = None) -> str | None:
        """AUTO.TAKEOFF to ``altitude_m`` above home (``MIS_TAKEOFF_ALT`` if None)."""
        self._clock(now_s)
        altitude = self.params.takeoff_altitude_m if altitude_m is None else altitude_m
        return self._takeoff(altitude, now_s).reason

    # == output ===========================================================================

    def _clock(self, now_s: float) -> None:
        if self._t0 is None:
            self._t0 = now_s
        self._now = now_s

    def _boot_ms(self) -> int:
        return max(0, round((self._now - (self._t0 or 0.0)) * 1000.0))

    def _say(self, text: str, severity: int = _INFO) -> None:
        if len(text) > telemetry.STATUSTEXT_CHUNK:
            self._chunk_id = self._chunk_id % 0xFFFF + 1
        self._outbox += telemetry.statustext(text, severity, self._chunk_id)

    def _system_status(self) -> int:
        if not self._armed:
            return mavlink2.MAV_STATE_STANDBY
        return mavlink2.MAV_STATE_ACTIVE if self._state_valid else mavlink2.MAV_STATE_CRITICAL

    def _heartbeat_key(self) -> tuple:
        return (self.custom_mode, self._armed, self._system_status())

    def _mission_current_key(self) -> tuple:
        state = self._mission_state
        count = len(self._transfer.mission)
        if state is None:
            state = _NOT_STARTED if count else _NO_MISSION
        return (self._transfer.current_seq, count, state)

    def _heartbeat(self) -> Any:
        self._last_sent_heartbeat = self._heartbeat_key()
        return telemetry.heartbeat(self.custom_mode, self._armed, self._system_status())

    def _mission_current(self) -> Any:
        self._transfer.mission_state = self._mission_state
        self._last_sent_mission_current = self._mission_current_key()
        return self._transfer.mission_current_message()

    def _extended_sys_state(self) -> Any:
        landed = self.landed_state
        self._last_sent_landed = landed
        return telemetry.extended_sys_state(landed)

    def _drain(self) -> list:
        """The outbox, then MISSION_CURRENT, HEARTBEAT and EXTENDED_SYS_STATE if what they
        say changed since they last went out (the last two only once they went out once:
        their first copies come with the first tick)."""
        self._transfer.mission_state = self._mission_state
        if self._mission_current_key() != self._last_sent_mission_current:
            self._outbox.append(self._mission_current())
        if (self._last_sent_heartbeat is not None
                and self._heartbeat_key() != self._last_sent_heartbeat):
            self._outbox.append(self._heartbeat())
        if self._last_sent_landed is not None and self.landed_state != self._last_sent_landed:
            self._outbox.append(self._extended_sys_state())
        out, self._outbox = self._outbox, []
        return out

    def _build(self, msg_id: int) -> Any:
        """One telemetry message by id, or None when there is nothing to say yet."""
        state = self._state if self._state_valid else None
        if msg_id == telemetry.MSG_HEARTBEAT:
            return self._heartbeat()
        if msg_id == telemetry.MSG_SYS_STATUS:
            return telemetry.sys_status(self._state_valid, self.arming_problem() is None)
        if msg_id == telemetry.MSG_EXTENDED_SYS_STATE:
            return self._extended_sys_state()
        if msg_id == telemetry.MSG_MISSION_CURRENT:
            return self._mission_current()
        if msg_id == telemetry.MSG_HOME_POSITION:
            return telemetry.home_position(self._home, self._boot_ms() * 1000)
        if msg_id == telemetry.MSG_ACTUATOR_OUTPUT_STATUS:
            if self._thrusts is None:
                return None
            return telemetry.actuator_output_status(self._thrusts, self._boot_ms() * 1000)
        if msg_id == _AUTOPILOT_VERSION:
            return telemetry.autopilot_version(self.system_id)
        if state is None:
            return None
        if msg_id == telemetry.MSG_GLOBAL_POSITION_INT:
            return telemetry.global_position_int(state, self._home, self._boot_ms())
        if msg_id == telemetry.MSG_LOCAL_POSITION_NED:
            return telemetry.local_position_ned(state, self._boot_ms())
        if msg_id == telemetry.MSG_ATTITUDE:
            return telemetry.attitude(state, self._boot_ms())
        if msg_id == telemetry.MSG_ATTITUDE_QUATERNION:
            return telemetry.attitude_quaternion(state, self._boot_ms())
        return None

    # == plans ============================================================================

    def _set_plan(self, kind: str, waypoints: Sequence[Waypoint] = (), *,
                  restart: bool = False) -> None:
        """Replace the plan (new epoch) unless it would be the same; ``restart`` forces a
        new epoch, for "fly this from the start" even when the waypoints are the same."""
        waypoints = tuple(waypoints)
        plan = self._plan
        if (not restart and plan.kind == kind and plan.armed == self._armed
                and plan.waypoints == waypoints):
            return
        self._plan = FlightPlan(plan.epoch + 1, kind, self._armed, waypoints)
        self._reached = 0
        self._processed = 0

    def _target_waypoint(self) -> Waypoint | None:
        waypoints = self._plan.waypoints
        if not waypoints:
            return None
        return waypoints[min(self._reached, len(waypoints) - 1)]

    def _landing_intended(self) -> bool:
        if self._plan.kind == PlanKind.LAND:
            return True
        target = self._target_waypoint()
        return (self._plan.kind in (PlanKind.RETURN, PlanKind.MISSION) and target is not None
                and target.landing)

    def _nav(self) -> NavSettings:
        return self.params.nav_settings()

    def _fly_mode(self, now_s: float) -> None:
        """Set the plan for the mode in force, armed (the vehicle's position as start)."""
        if not self._armed:
            self._set_plan(PlanKind.IDLE)
            return
        if self._mode == Mode.MISSION:
            self._fly_mission(now_s)
        elif self._mode == Mode.LOITER:
            if self._on_ground:
                self._set_plan(PlanKind.IDLE)
            else:
                self._set_plan(PlanKind.HOLD, hold_plan(self._position, self._nav()))
        elif self._mode == Mode.TAKEOFF:
            self._set_plan(PlanKind.TAKEOFF, takeoff_plan(
                self._position, self._takeoff_altitude_m, self._nav()))
        elif self._mode == Mode.RTL:
            self._set_plan(PlanKind.RETURN, return_plan(
                self._position, self._nav()))
        elif self._mode == Mode.LAND:
            self._set_plan(PlanKind.LAND, land_plan(
                self._position, self._nav()))

    def _change_mode(self, mode: str) -> None:
        if self._mode == Mode.MISSION and mode != Mode.MISSION and self._mission_state == _ACTIVE:
            self._mission_state = _PAUSED
        self._mode = mode

    # == mission ==========================================================================

    def _load_waypoints(self) -> None:
        items = self._transfer.mission
        self._waypoints = ()
        self._nav_seqs = frozenset()
        if not items:
            self._mission_problem = "there is no mission; upload one first"
            return
        try:
            waypoints = mission_to_waypoints(
                Mission(items, self._home), attitude_items=self.airframe_kind == "omni-hex")
        except MissionError as exc:
            self._mission_problem = str(exc)
            return
        self._mission_problem = None
        self._waypoints = tuple(waypoints)
        self._nav_seqs = frozenset(wp.seq for wp in waypoints)

    def _set_home(self, home: tuple[float, float, float]) -> None:
        home = tuple(float(v) for v in home)
        if home != self._home:
            self._home = home
            self._load_waypoints()

    def _set_current(self, seq: int) -> None:
        self._transfer.set_current(seq)

    def _pass_do_items(self) -> bool:
        """Report DO_ items at the current seq as reached and move on; True if the mission
        has a navigation item left to fly."""
        count = len(self._transfer.mission)
        seq = self._transfer.current_seq
        while seq < count and seq not in self._nav_seqs:
            self._outbox.append(mavlink2.MAVLink_mission_item_reached_message(seq))
            seq += 1
        if seq < count:
            self._set_current(seq)
            return True
        self._set_current(count - 1)
        return False

    def _fly_mission(self, now_s: float) -> None:
        """Fly the mission from the current item (armed, AUTO.MISSION, flyable mission)."""
        if self._mission_state == _COMPLETE:
            self._set_current(0)
            self._mission_state = _NOT_STARTED
        if not self._pass_do_items():
            self._mission_state = _ACTIVE
            self._finish_mission(now_s)
            return
        self._mission_state = _ACTIVE
        self._set_plan(PlanKind.MISSION, mission_plan(
            self._waypoints, self._transfer.current_seq, self._position, self._nav()), restart=True)

    def _item_reached(self, seq: int) -> None:
        """Navigation item ``seq`` is done: report it and the DO_ items after it."""
        self._outbox.append(mavlink2.MAVLink_mission_item_reached_message(seq))
        count = len(self._transfer.mission)
        if seq + 1 < count:
            self._set_current(seq + 1)
            self._pass_do_items()

    def _finish_mission(self, now_s: float) -> None:
        self._mission_state = _COMPLETE
        if ends_on_ground(self._waypoints):
            self._say("Mission complete: landing")
            self._set_plan(PlanKind.LAND, land_plan(
                self._position, self._nav()))
            return
        last = self._waypoints[-1].position_ned_m if self._waypoints else self._position
        self._say("Mission complete: holding at the last waypoint")
        self._mode = Mode.LOITER
        self._set_plan(PlanKind.HOLD, hold_plan(last, self._nav()))

    def _start_mission_from(self, first: int, now_s: float) -> _Outcome:
        if self._mission_problem is not None:
            return _Outcome(_DENIED, f"Mission start refused: {self._mission_problem}")
        if not 0 <= first < len(self._transfer.mission):
            return _Outcome(_DENIED, f"Mission start refused: there is no item {first}")
        self._set_current(first)
        if self._mission_state in (_COMPLETE, _PAUSED, _ACTIVE):
            self._mission_state = _NOT_STARTED
        self._change_mode(Mode.MISSION)
        if self._armed:
            self._fly_mission(now_s)
        return _Outcome(_ACCEPTED)

    def _jump_to(self, seq: int, now_s: float) -> None:
        """A new current item was asked for (DO_SET_MISSION_CURRENT, MISSION_SET_CURRENT)."""
        self._set_current(seq)
        if self._mode == Mode.MISSION and self._armed and self._mission_problem is None:
            if self._mission_state == _COMPLETE:
                self._mission_state = _NOT_STARTED
            self._fly_mission(now_s)
        elif self._mission_state == _COMPLETE:
            self._mission_state = _PAUSED

    def _on_transfer_events(self, now_s: float) -> None:
        for event in self._transfer.pop_events():
            match event:
                case MissionCommitted(count=count):
                    self._on_commit(count, now_s)
                case MissionCleared():
                    self._on_clear(now_s)
                case CurrentRequested(seq=seq):
                    self._jump_to(seq, now_s)
                case UploadFailed(reason=reason):
                    self._say(f"Mission upload failed: {reason}", _WARNING)

    def _flying_mission(self) -> bool:
        return self._armed and self._mode == Mode.MISSION and self._mission_state == _ACTIVE

    def _on_commit(self, count: int, now_s: float) -> None:
        flying = self._flying_mission()
        self._load_waypoints()
        self._mission_state = None
        if self._mission_problem is not None:
            self._say(f"Mission of {count} items stored but not flyable: {self._mission_problem}",
                      _WARNING)
            if flying:
                self._say("New mission cannot be flown: holding", _WARNING)
                self._change_mode(Mode.LOITER)
                self._fly_mode(now_s)
            return
        if flying:
            self._say(f"New mission of {count} items: flying it from item 0", _NOTICE)
            self._fly_mission(now_s)
        else:
            self._say(f"Mission of {count} items received")

    def _on_clear(self, now_s: float) -> None:
        flying = self._flying_mission()
        self._load_waypoints()
        self._mission_state = None
        if flying:
            self._say("Mission cleared: holding", _NOTICE)
            self._mode = Mode.LOITER
            self._fly_mode(now_s)

    def _on_progress(self, progress: FlightProgress, now_s: float) -> None:
        plan = self._plan
        if progress.epoch != plan.epoch or not plan.armed:
            return
        count = len(plan.waypoints)
        reached = count if progress.done else max(0, min(int(progress.reached), count))
        self._reached = max(self._reached, reached)
        if plan.kind == PlanKind.MISSION:
            while self._processed < self._reached:
                i = self._processed
                self._processed += 1
                seq = plan.waypoints[i].seq
                if i + 1 < count and plan.waypoints[i + 1].seq == seq:
                    continue  # the item's last waypoint is not reached yet
                self._item_reached(seq)
            if progress.done and self._mission_state == _ACTIVE:
                self._finish_mission(now_s)
        elif plan.kind == PlanKind.TAKEOFF and progress.done:
            self._say("Takeoff complete: holding")
            self._mode = Mode.LOITER
            self._set_plan(PlanKind.HOLD, hold_plan(
                plan.waypoints[-1].position_ned_m, self._nav()))

    # == arming and modes =================================================================

    def _arm(self, now_s: float, force: bool) -> _Outcome:
        if self._armed:
            return _Outcome(_ACCEPTED)
        if not force:
            if not self._state_valid:
                return _Outcome(_TEMP_REJECTED,
                                "Arming refused: no valid vehicle state (is the plant running?)")
            if self._mode == Mode.MISSION and self._mission_problem is not None:
                return _Outcome(_DENIED, "Arming refused: AUTO.MISSION cannot start: "
                                f"{self._mission_problem}")
        self._armed = True
        self._has_flown = not self._on_ground
        self._disarm_since = None
        self._say("Armed (forced)" if force else "Armed", _NOTICE if force else _INFO)
        if self._mode == Mode.MISSION and self._mission_problem is not None:
            self._mode = Mode.LOITER  # forced: never fly a mission that cannot be flown
        self._fly_mode(now_s)
        return _Outcome(_ACCEPTED)

    def _disarm(self, now_s: float, force: bool, text: str = "Disarmed") -> _Outcome:
        if not self._armed:
            return _Outcome(_ACCEPTED)
        if not force and self._state_valid and not self._on_ground:
            return _Outcome(_DENIED, "Disarming refused: the vehicle is in the air; land "
                            f"first, or force with param2 = {FORCE_MAGIC}")
        self._armed = False
        if self._mission_state == _ACTIVE:
            self._mission_state = _PAUSED
        if self._mode in (Mode.TAKEOFF, Mode.LAND, Mode.RTL):
            self._mode = Mode.LOITER  # these end with the flight
        self._disarm_since = None
        self._say(f"{text} (forced)" if force else text, _NOTICE if force else _INFO)
        self._set_plan(PlanKind.IDLE)
        return _Outcome(_ACCEPTED)

    def _set_mode(self, mode: str, now_s: float) -> _Outcome:
        if mode == self._mode:
            return _Outcome(_ACCEPTED)  # idempotent: retries and repeats change nothing
        if mode == Mode.MISSION:
            if self._mission_problem is not None:
                return _Outcome(_DENIED, f"AUTO.MISSION refused: {self._mission_problem}")
            self._change_mode(mode)
            if self._armed:
                self._fly_mission(now_s)
            return _Outcome(_ACCEPTED)
        if mode == Mode.TAKEOFF:
            return self._takeoff(self.params.takeoff_altitude_m, now_s)
        if mode in (Mode.RTL, Mode.LAND):
            refusal = self._needs_flight(mode)
            if refusal is not None:
                return refusal
        self._change_mode(mode)
        self._fly_mode(now_s)
        return _Outcome(_ACCEPTED)

    def _needs_flight(self, what: str) -> _Outcome | None:
        if not self._armed:
            return _Outcome(_DENIED, f"{what} refused: the vehicle is disarmed; arm first")
        if not self._state_valid:
            return _Outcome(_TEMP_REJECTED, f"{what} refused: no valid vehicle state")
        return None

    def _takeoff(self, altitude_m: float, now_s: float) -> _Outcome:
        refusal = self._needs_flight("Takeoff")
        if refusal is not None:
            return refusal
        if not _MIN_TAKEOFF_M <= altitude_m <= _MAX_TAKEOFF_M:
            return _Outcome(_DENIED, f"Takeoff refused: {altitude_m:.1f} m above home is "
                            f"outside {_MIN_TAKEOFF_M:g}..{_MAX_TAKEOFF_M:g} m")
        if self._mode == Mode.TAKEOFF and altitude_m == self._takeoff_altitude_m:
            return _Outcome(_ACCEPTED)
        self._takeoff_altitude_m = altitude_m
        self._change_mode(Mode.TAKEOFF)
        self._fly_mode(now_s)
        return _Outcome(_ACCEPTED)

    # == commands =========================================================================

    def _addressed_to_us(self, msg: Any) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.system_id) and component in (0, self.component_id)

    def _on_command(self, msg: Any, now_s: float) -> None:
        if not self._addressed_to_us(msg):
            return  # for another vehicle or component: it answers, not us
        if msg.get_type() == "COMMAND_LONG":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                      msg.param7)
            frame = None
        else:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x),
                      float(msg.y), msg.z)
            frame = msg.frame
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        cmd = _Command(msg.command, tuple(float(p) for p in params), frame, peer)
        key = _param_key(cmd.params)
        # A retry is the same accepted action again within the window: COMMAND_LONG says so
        # with confirmation > 0 (MAVSDK counts its resends); COMMAND_INT cannot, so time
        # alone decides. Refused commands are simply executed again: they changed nothing.
        maybe_retry = frame is not None or msg.confirmation > 0
        recent = self._recent.get(peer)
        if (maybe_retry and cmd.command in self._actions and recent is not None
                and recent[:2] == (cmd.command, key) and recent[3] == _ACCEPTED
                and 0.0 <= now_s - recent[2] <= _RETRY_WINDOW_S):
            self._outbox.append(self._ack(cmd, _ACCEPTED))
            return
        handler = self._commands.get(cmd.command)
        outcome = handler(cmd, now_s) if handler is not None else _Outcome(_UNSUPPORTED)
        if cmd.command in self._actions:
            self._recent[peer] = (cmd.command, key, now_s, outcome.result)
        self._outbox.append(self._ack(cmd, outcome.result))
        if outcome.reason is not None:
            self._say(outcome.reason, _INFO if outcome.result == _ACCEPTED else _WARNING)
        self._outbox += list(outcome.extra)

    def _ack(self, cmd: _Command, result: int) -> Any:
        return mavlink2.MAVLink_command_ack_message(
            cmd.command, result, 0, 0, cmd.peer[0], cmd.peer[1])

    def _cmd_arm_disarm(self, cmd: _Command, now_s: float) -> _Outcome:
        action = cmd.params[0]
        force = _whole(cmd.params[1]) == FORCE_MAGIC
        if not _finite(action):
            return _Outcome(_DENIED, "COMPONENT_ARM_DISARM needs param1 1 (arm) or 0 (disarm)")
        if action > 0.5:
            return self._arm(now_s, force)
        return self._disarm(now_s, force)

    def _cmd_set_mode(self, cmd: _Command, now_s: float) -> _Outcome:
        base = _whole(cmd.params[0], 0) or 0
        if base & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            main, sub = _whole(cmd.params[1], -1), _whole(cmd.params[2], -1)
            mode = _MODE_OF_SUB.get(sub) if main == _PX4_MAIN_AUTO else None
            if mode is None:
                return _Outcome(_DENIED, f"Mode {main}.{sub} refused: hexlink flies AUTO "
                                "TAKEOFF, LOITER, MISSION, RTL and LAND only")
        elif base & mavlink2.MAV_MODE_FLAG_AUTO_ENABLED:
            mode = Mode.MISSION
        else:
            return _Outcome(_DENIED, "Mode change refused: hexlink flies PX4 custom AUTO "
                            "modes only")
        return self._set_mode(mode, now_s)

    def _on_set_mode_message(self, msg: Any, now_s: float) -> None:
        # The old SET_MODE message has no answer of its own: the HEARTBEAT shows the mode.
        if msg.target_system not in (0, self.system_id):
            return
        mode = mode_of_custom(msg.custom_mode)
        if mode is not None and msg.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            outcome = self._set_mode(mode, now_s)
            if outcome.reason is not None:
                self._say(outcome.reason, _WARNING)

    def _cmd_mission_start(self, cmd: _Command, now_s: float) -> _Outcome:
        first = _whole(cmd.params[0], 0)
        assert first is not None
        return self._start_mission_from(first, now_s)

    def _cmd_set_mission_current(self, cmd: _Command, now_s: float) -> _Outcome:
        count = len(self._transfer.mission)
        if count == 0:
            return _Outcome(_DENIED, "DO_SET_MISSION_CURRENT refused: there is no mission")
        seq = _whole(cmd.params[0], -1)
        assert seq is not None
        if seq < 0:
            seq = self._transfer.current_seq  # -1: keep the item, maybe reset the mission
        if seq >= count:
            return _Outcome(_DENIED, f"DO_SET_MISSION_CURRENT refused: there is no item {seq} "
                            f"in a mission of {count}")
        if _whole(cmd.params[1]) == 1 and self._mission_state == _COMPLETE:
            self._mission_state = _PAUSED
        self._jump_to(seq, now_s)
        return _Outcome(_ACCEPTED)

    def _takeoff_altitude(self, cmd: _Command) -> float | str:
        """Takeoff altitude above home from NAV_TAKEOFF's param 7, or why it is refused."""
        z = cmd.params[6]
        if not _finite(z) or (cmd.frame is None and z == 0.0):
            return self.params.takeoff_altitude_m
        if cmd.frame is None or cmd.frame in _AMSL_FRAMES:
            altitude = z - self._home[2]
            what = f"{z:.1f} m AMSL"
        elif cmd.frame in _RELATIVE_FRAMES:
            altitude, what = z, f"{z:.1f} m above home"
        elif cmd.frame == 1:  # local NED: z is down
            altitude, what = -z, f"down {z:.1f} m"
        elif cmd.frame == 4:  # local ENU
            altitude, what = z, f"up {z:.1f} m"
        else:
            return f"Takeoff refused: frame {cmd.frame} is not supported"
        if altitude < _MIN_TAKEOFF_M:
            return (f"Takeoff refused: {what} is not above home ({self._home[2]:.1f} m AMSL); "
                    "NAV_TAKEOFF param7 is AMSL in COMMAND_LONG")
        return altitude

    def _cmd_takeoff(self, cmd: _Command, now_s: float) -> _Outcome:
        altitude = self._takeoff_altitude(cmd)
        if isinstance(altitude, str):
            refusal = self._needs_flight("Takeoff")
            return refusal if refusal is not None else _Outcome(_DENIED, altitude)
        return self._takeoff(altitude, now_s)

    def _cmd_land(self, cmd: _Command, now_s: float) -> _Outcome:
        return self._set_mode(Mode.LAND, now_s)

    def _cmd_return(self, cmd: _Command, now_s: float) -> _Outcome:
        return self._set_mode(Mode.RTL, now_s)

    def _cmd_request_message(self, cmd: _Command, now_s: float) -> _Outcome:
        msg_id = _whole(cmd.params[0])
        if msg_id not in self._scheduler.streams and msg_id != _AUTOPILOT_VERSION:
            return _Outcome(_UNSUPPORTED)
        assert msg_id is not None
        if msg_id == telemetry.MSG_ACTUATOR_OUTPUT_STATUS and self._thrusts is None:
            msg = telemetry.actuator_output_status([0.0] * telemetry.MOTOR_COUNT,
                                                   self._boot_ms() * 1000)
        else:
            msg = self._build(msg_id)
        if msg is None:
            return _Outcome(_TEMP_REJECTED)  # a state message before there is a state
        return _Outcome(_ACCEPTED, None, (msg,))

    def _cmd_set_message_interval(self, cmd: _Command, now_s: float) -> _Outcome:
        msg_id = _whole(cmd.params[0])
        if msg_id is None or not self._scheduler.set_interval(msg_id, cmd.params[1]):
            return _Outcome(_DENIED)
        return _Outcome(_ACCEPTED)

    def _cmd_get_message_interval(self, cmd: _Command, now_s: float) -> _Outcome:
        msg_id = _whole(cmd.params[0])
        if msg_id is None or not 0 <= msg_id <= 0xFFFF:
            return _Outcome(_DENIED)
        interval = self._scheduler.interval_us(msg_id)
        return _Outcome(_ACCEPTED, None, (telemetry.message_interval(msg_id, interval),))

    def _cmd_capabilities(self, cmd: _Command, now_s: float) -> _Outcome:
        if _whole(cmd.params[0]) != 1:
            return _Outcome(_ACCEPTED)  # param1 0: "do not send"
        return _Outcome(_ACCEPTED, None, (telemetry.autopilot_version(self.system_id),))

    def _cmd_get_home(self, cmd: _Command, now_s: float) -> _Outcome:
        return _Outcome(_ACCEPTED, None, (self._build(telemetry.MSG_HOME_POSITION),))

    # == parameters, signing, link ========================================================

    def _on_param_events(self) -> None:
        for event in self.params.pop_events():
            if isinstance(event, ParamRefused):
                self._say(f"Parameter refused: {event.reason}", _WARNING)

    def _refuse_unsigned(self, msg: Any, now_s: float) -> None:
        self.refused_unsigned += 1
        if now_s - self._last_refusal_note_s >= _REFUSAL_NOTE_S or now_s < self._last_refusal_note_s:
            self._last_refusal_note_s = now_s
            # Short enough for one STATUSTEXT with the common message names.
            self._say(f"Unsigned {msg.get_type()} from {msg.get_srcSystem()}/"
                      f"{msg.get_srcComponent()} dropped", _WARNING)

    def _on_gcs_heartbeat(self, msg: Any, now_s: float) -> None:
        if msg.get_srcSystem() == self.system_id:
            return  # our own system's components are not a ground station
        self._gcs_seen = True
        self._last_gcs_heartbeat_s = now_s
        if self._link_lost:
            self._link_lost = False
            self._say("GCS link regained", _NOTICE)

    def _check_link(self, now_s: float) -> None:
        if not self._gcs_seen or self._link_lost:
            return
        silence = now_s - self._last_gcs_heartbeat_s
        if silence <= self.params.link_loss_timeout_s:
            return
        self._link_lost = True
        action = self.params.link_loss_action
        in_flight = self._armed and not self._on_ground
        if not in_flight or action == "continue":
            self._say(f"GCS link lost for {silence:.0f} s: continuing", _WARNING)
            return
        target = {"hold": Mode.LOITER, "return": Mode.RTL, "land": Mode.LAND}[action]
        if self._mode == Mode.LAND or (self._mode == Mode.RTL and target != Mode.LAND):
            self._say(f"GCS link lost for {silence:.0f} s: already {self._mode}", _WARNING)
            return
        self._say(f"GCS link lost for {silence:.0f} s: {target} (NAV_DLL_ACT {action})",
                  _CRITICAL)
        self._set_mode(target, now_s)

    # == state, ground, auto-disarm =======================================================

    def _lose_state(self, why: str) -> None:
        self._state_valid = False
        self._say(f"Vehicle state lost: {why}", _CRITICAL)

    def _detect_ground(self, state: VehicleState, now_s: float) -> None:
        down = state.position_ned_m[2]
        speed = math.sqrt(sum(v * v for v in state.velocity_ned_mps))
        if down > -_GROUND_TOLERANCE_M and speed < _GROUND_SPEED_MPS:
            if self._ground_since is None:
                self._ground_since = now_s
            if not self._on_ground and now_s - self._ground_since >= _GROUND_DEBOUNCE_S:
                self._on_ground = True
        else:
            self._ground_since = None
            self._on_ground = False
            if self._armed:
                self._has_flown = True

    def _check_auto_disarm(self, now_s: float) -> None:
        wants = (self._armed and self._state_valid and self._on_ground and (
            self._landing_intended()
            or (self._has_flown and self._plan.kind in (PlanKind.IDLE, PlanKind.HOLD))))
        if not wants:
            self._disarm_since = None
            return
        if self._disarm_since is None:
            self._disarm_since = now_s
        if now_s - self._disarm_since >= self.params.disarm_after_landing_s:
            self._disarm(now_s, force=False, text="Landed: disarmed")


