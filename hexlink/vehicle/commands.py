"""COMMAND_LONG, COMMAND_INT and SET_MODE: the handler table, retries, ACKs and the answers
of requests for messages.

Every command addressed to the vehicle is answered in the same call: one COMMAND_ACK, then
the sentence that explains a refusal (or notes an acceptance) as STATUSTEXT, then the
messages asked for. A retry of an accepted action (same sender, command and parameters
within :data:`RETRY_WINDOW_S`, and for COMMAND_LONG ``confirmation`` > 0, which MAVSDK
counts up on its resends) is ACCEPTED again without being executed again; every handler
is idempotent besides. Requests (REQUEST_MESSAGE and friends) are always served again: a
retry means the answer was lost. The old SET_MODE message has no answer of its own (the
HEARTBEAT shows the mode).

MAV_CMD_INJECT_FAILURE is judged by :mod:`hexlink.vehicle.failure_injection`; what an
accepted one injects waits in :attr:`CommandHandler.events` for the facade to hand on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink import telemetry
from hexlink.geometry import geodetic_to_ned
from hexlink.params import Params
from hexlink.vehicle.commander import FORCE_MAGIC, MIN_TAKEOFF_M, Commander, Outcome
from hexlink.vehicle.failure_injection import FailureInjected, inject_failure
from hexlink.vehicle.guided import Guided
from hexlink.vehicle.modes import Mode, mode_of_custom, mode_of_px4, mode_of_standard
from hexlink.vehicle.navigator import Navigator
from hexlink.vehicle.outbox import Outbox
from hexlink.vehicle.reporter import Reporter

__all__ = ["RETRY_WINDOW_S", "CommandHandler"]

RETRY_WINDOW_S = 2.0
"""A repeat within this is a retry (MAVSDK: three resends 0.5 s apart)."""

_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
_DENIED = mavlink2.MAV_RESULT_DENIED
_TEMP_REJECTED = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
_UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED

_AMSL_FRAMES = frozenset({0, 5})
_RELATIVE_FRAMES = frozenset({3, 6, 10, 11})

# Commands with effects: a retry within the window gets the first answer again.
_ACTIONS = frozenset({
    mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, mavlink2.MAV_CMD_DO_SET_MODE,
    mavlink2.MAV_CMD_MISSION_START, mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT,
    mavlink2.MAV_CMD_NAV_TAKEOFF, mavlink2.MAV_CMD_NAV_LAND,
    mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
    mavlink2.MAV_CMD_INJECT_FAILURE, mavlink2.MAV_CMD_DO_SET_STANDARD_MODE,
    mavlink2.MAV_CMD_DO_REPOSITION, mavlink2.MAV_CMD_DO_CHANGE_SPEED, mavlink2.MAV_CMD_DO_ORBIT,
    mavlink2.MAV_CMD_DO_SET_HOME,
})

_Params7 = tuple[float, float, float, float, float, float, float]


class _Command(NamedTuple):
    """A COMMAND_LONG or COMMAND_INT, with params 5..7 as floats and the sender."""

    command: int
    params: _Params7
    frame: int | None  # COMMAND_INT's frame; None for COMMAND_LONG
    peer: tuple[int, int]


class _Recent(NamedTuple):
    """The last action a peer sent, to recognise its retries."""

    command: int
    key: tuple[float | None, ...]
    time_s: float
    result: int


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def _whole(value: float, default: int | None = None) -> int | None:
    """A float command parameter as an integer; ``default`` when NaN or not whole-ish."""
    if not _finite(value) or abs(value) > 2**31:
        return default
    return round(value)


def _param_key(params: Sequence[float]) -> tuple[float | None, ...]:
    # NaN != NaN: compare parameters with NaN as None so retries match.
    return tuple(None if not _finite(p) else float(p) for p in params)


class CommandHandler:
    """Answers commands with ACKs; the commander acts on them.

    Parameters
    ----------
    system_id, component_id : int
        Ours: commands for another system or component are left to it.
    commander, navigator, reporter, params, outbox
        The parts commands act on or read: arming and modes; the mission's items and the
        home (takeoff altitudes are AMSL); telemetry for the requests for messages;
        MIS_TAKEOFF_ALT and SYS_FAILURE_EN; where ACKs and sentences go.

    Attributes
    ----------
    events : list of FailureInjected
        What accepted injections injected, oldest first; drain with :meth:`pop_events`.
    """

    def __init__(self, system_id: int, component_id: int, commander: Commander,
                 navigator: Navigator, reporter: Reporter, params: Params,
                 outbox: Outbox, guided: Guided | None = None) -> None:
        self._system_id = system_id
        self._component_id = component_id
        self._commander = commander
        self._navigator = navigator
        self._reporter = reporter
        self._params = params
        self._outbox = outbox
        self._recent: dict[tuple[int, int], _Recent] = {}
        self._extra_actions: set[int] = set()
        self.events: list[FailureInjected] = []
        self._handlers: dict[int, Callable[[_Command], Outcome]] = {
            mavlink2.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink2.MAV_CMD_DO_SET_MODE: self._set_mode,
            mavlink2.MAV_CMD_DO_SET_STANDARD_MODE: self._set_standard_mode,
            mavlink2.MAV_CMD_MISSION_START: self._mission_start,
            mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            mavlink2.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mavlink2.MAV_CMD_NAV_LAND: self._land,
            mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._return,
            mavlink2.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._capabilities,
            mavlink2.MAV_CMD_GET_HOME_POSITION: self._get_home,
            mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION: self._protocol_version,
            mavlink2.MAV_CMD_INJECT_FAILURE: self._inject_failure,
            mavlink2.MAV_CMD_DO_SET_HOME: self._set_home,
        }
        if guided is not None:  # DO_REPOSITION, DO_CHANGE_SPEED, DO_ORBIT: hexlink.vehicle.guided
            self._handlers[mavlink2.MAV_CMD_DO_REPOSITION] = lambda cmd: guided.reposition(cmd.params, cmd.frame)
            self._handlers[mavlink2.MAV_CMD_DO_ORBIT] = lambda cmd: guided.orbit(cmd.params, cmd.frame)
            self._handlers[mavlink2.MAV_CMD_DO_CHANGE_SPEED] = lambda cmd: guided.change_speed(cmd.params)

    def add_handler(self, command: int, handler: Callable[[Any], Outcome], *, action: bool = True) -> None:
        """Answer ``command`` with ``handler(cmd)`` (``cmd.params``: the seven parameters as
        floats); ``action``: a retry within the window is ACCEPTED again, not executed again."""
        self._handlers[command] = handler
        if action:
            self._extra_actions.add(command)

    def on_command(self, msg: Any, now_s: float) -> None:
        """A COMMAND_LONG or COMMAND_INT: the ACK and what follows go to the outbox."""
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
        p1, p2, p3, p4, p5, p6, p7 = (float(p) for p in params)
        cmd = _Command(msg.command, (p1, p2, p3, p4, p5, p6, p7), frame, peer)
        key = _param_key(cmd.params)
        # A retry is the same accepted action again within the window: COMMAND_LONG says so
        # with confirmation > 0 (MAVSDK counts its resends); COMMAND_INT cannot, so time
        # alone decides. Refused commands are simply executed again: they changed nothing.
        maybe_retry = frame is not None or msg.confirmation > 0
        recent = self._recent.get(peer)
        is_action = cmd.command in _ACTIONS or cmd.command in self._extra_actions
        if (maybe_retry and is_action and recent is not None
                and (recent.command, recent.key) == (cmd.command, key)
                and recent.result == _ACCEPTED
                and 0.0 <= now_s - recent.time_s <= RETRY_WINDOW_S):
            self._outbox.append(self._ack(cmd, _ACCEPTED))
            return
        handler = self._handlers.get(cmd.command)
        outcome = handler(cmd) if handler is not None else Outcome(_UNSUPPORTED)
        if is_action:
            self._recent[peer] = _Recent(cmd.command, key, now_s, outcome.result)
        self._outbox.append(self._ack(cmd, outcome.result))
        if outcome.reason is not None:
            self._outbox.say(outcome.reason, mavlink2.MAV_SEVERITY_INFO
                             if outcome.result == _ACCEPTED else mavlink2.MAV_SEVERITY_WARNING)
        self._outbox.extend(outcome.extra)

    def pop_events(self) -> list[FailureInjected]:
        """The events so far, oldest first; forgotten here."""
        events, self.events = self.events, []
        return events

    def on_set_mode(self, msg: Any) -> None:
        """The old SET_MODE message: no answer of its own; a refusal is said."""
        if msg.target_system not in (0, self._system_id):
            return
        mode = mode_of_custom(msg.custom_mode)
        if mode is not None and msg.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            outcome = self._commander.set_mode(mode)
            if outcome.reason is not None:
                self._outbox.say(outcome.reason, mavlink2.MAV_SEVERITY_WARNING)

    def on_set_home_position(self, msg: Any) -> None:
        """SET_HOME_POSITION: the home returns go to, as DO_SET_HOME at its latitude and
        longitude (its altitude, x/y/z and approach are not used: the ground is flat at the
        origin's height). No answer of its own (HOME_POSITION shows it); a refusal is said."""
        if msg.target_system not in (0, self._system_id):
            return
        reason = self._move_home(msg.latitude / 1e7, msg.longitude / 1e7, "SET_HOME_POSITION")
        if reason is not None:
            self._outbox.say(reason, mavlink2.MAV_SEVERITY_WARNING)

    def _addressed_to_us(self, msg: Any) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self._system_id) and component in (0, self._component_id)

    def _ack(self, cmd: _Command, result: int) -> Any:
        return mavlink2.MAVLink_command_ack_message(
            cmd.command, result, 0, 0, cmd.peer[0], cmd.peer[1])

    # -- actions -------------------------------------------------------------------------

    def _arm_disarm(self, cmd: _Command) -> Outcome:
        action = cmd.params[0]
        force = _whole(cmd.params[1]) == FORCE_MAGIC
        if not _finite(action):
            return Outcome(_DENIED, "COMPONENT_ARM_DISARM needs param1 1 (arm) or 0 (disarm)")
        if action > 0.5:
            return self._commander.arm(force)
        return self._commander.disarm(force)

    def _set_mode(self, cmd: _Command) -> Outcome:
        base = _whole(cmd.params[0], 0) or 0
        if base & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            main, sub = _whole(cmd.params[1], -1), _whole(cmd.params[2], -1)
            assert main is not None and sub is not None
            mode = mode_of_px4(main, sub)
            if mode is None:
                return Outcome(_DENIED, f"Mode {main}.{sub} refused: hexlink flies AUTO "
                               "TAKEOFF, LOITER, MISSION, RTL, LAND, FOLLOW_TARGET, OFFBOARD, POSCTL "
                               "and ALTCTL only")
        elif base & mavlink2.MAV_MODE_FLAG_AUTO_ENABLED:
            mode = Mode.MISSION
        else:
            return Outcome(_DENIED, "Mode change refused: hexlink flies PX4 custom AUTO "
                           "modes only")
        return self._commander.set_mode(mode)

    def _set_standard_mode(self, cmd: _Command) -> Outcome:
        # MAVLink's standard modes protocol: a mode not flown is FAILED, as it says.
        standard = _whole(cmd.params[0], -1)
        mode = mode_of_standard(standard if standard is not None else -1)
        if mode is None:
            return Outcome(mavlink2.MAV_RESULT_FAILED, f"Standard mode {standard} refused: hexlink "
                           "flies TAKEOFF, MISSION, SAFE_RECOVERY (return), LAND, POSITION_HOLD "
                           "and ALTITUDE_HOLD")
        return self._commander.set_mode(mode)

    def _mission_start(self, cmd: _Command) -> Outcome:
        # param2, the last item, is not supported and ignored.
        first = _whole(cmd.params[0], 0)
        assert first is not None
        return self._commander.start_mission_from(first)

    def _set_mission_current(self, cmd: _Command) -> Outcome:
        count = self._navigator.item_count
        if count == 0:
            return Outcome(_DENIED, "DO_SET_MISSION_CURRENT refused: there is no mission")
        seq = _whole(cmd.params[0], -1)
        assert seq is not None
        if seq < 0:
            seq = self._navigator.current_seq  # -1: keep the item, maybe reset the mission
        if seq >= count:
            return Outcome(_DENIED, f"DO_SET_MISSION_CURRENT refused: there is no item {seq} "
                           f"in a mission of {count}")
        self._commander.jump_to(seq, reset=_whole(cmd.params[1]) == 1)
        return Outcome(_ACCEPTED)

    def _takeoff_altitude(self, cmd: _Command) -> float | str:
        """Takeoff altitude above home from NAV_TAKEOFF's param 7, or why it is refused."""
        z = cmd.params[6]
        if not _finite(z) or (cmd.frame is None and z == 0.0):
            return self._params.takeoff_altitude_m
        home_amsl_m = self._navigator.home[2]
        if cmd.frame is None or cmd.frame in _AMSL_FRAMES:
            altitude = z - home_amsl_m
            what = f"{z:.1f} m AMSL"
        elif cmd.frame in _RELATIVE_FRAMES:
            altitude, what = z, f"{z:.1f} m above home"
        elif cmd.frame == 1:  # local NED: z is down
            altitude, what = -z, f"down {z:.1f} m"
        elif cmd.frame == 4:  # local ENU
            altitude, what = z, f"up {z:.1f} m"
        else:
            return f"Takeoff refused: frame {cmd.frame} is not supported"
        if altitude < MIN_TAKEOFF_M:
            return (f"Takeoff refused: {what} is not above home ({home_amsl_m:.1f} m AMSL); "
                    "NAV_TAKEOFF param7 is AMSL in COMMAND_LONG")
        return altitude

    def _takeoff(self, cmd: _Command) -> Outcome:
        altitude = self._takeoff_altitude(cmd)
        if isinstance(altitude, str):
            refusal = self._commander.needs_flight("Takeoff")
            return refusal if refusal is not None else Outcome(_DENIED, altitude)
        return self._commander.takeoff(altitude)

    def _land(self, cmd: _Command) -> Outcome:
        return self._commander.set_mode(Mode.LAND)  # where the vehicle is: x/y are not used

    def _return(self, cmd: _Command) -> Outcome:
        return self._commander.set_mode(Mode.RTL)

    def _set_home(self, cmd: _Command) -> Outcome:
        """DO_SET_HOME: param1 1 here, else params 5-6 (COMMAND_INT: degE7); param7 not used."""
        if _whole(cmd.params[0]) == 1:
            self._navigator.move_home_here("Home moved here")
            return Outcome(_ACCEPTED)
        lat, lon = cmd.params[4], cmd.params[5]
        if cmd.frame is not None:
            lat, lon = lat / 1e7, lon / 1e7
        reason = self._move_home(lat, lon, "DO_SET_HOME")
        return Outcome(_ACCEPTED) if reason is None else Outcome(_DENIED, reason)

    def _move_home(self, lat: float, lon: float, what: str) -> str | None:
        """Move the home returns go to; why not (a sentence), or None."""
        if not (_finite(lat) and _finite(lon) and abs(lat) <= 90.0 and abs(lon) <= 180.0):
            return f"{what} refused: the latitude and longitude are not a point"
        north, east, _ = geodetic_to_ned(lat, lon, self._navigator.home[2], self._navigator.home)
        if not (math.isfinite(north) and math.isfinite(east)):
            return f"{what} refused: the point is not about home"
        limit = self._params.feasibility_limits().first_waypoint_max_m
        if limit > 0.0 and math.hypot(north, east) > limit:
            return (f"{what} refused: the point is {math.hypot(north, east):.0f} m from the origin, "
                    f"beyond MIS_DIST_1WP ({limit:g} m)")
        self._navigator.move_home(north, east, f"Home moved {math.hypot(north, east):.0f} m from the origin")
        return None

    def _inject_failure(self, cmd: _Command) -> Outcome:
        p1, p2, p3 = cmd.params[:3]
        outcome, events = inject_failure(self._params, _whole(p1), _whole(p2), _whole(p3))
        self.events += events
        return outcome

    # -- requests ------------------------------------------------------------------------

    def _request_message(self, cmd: _Command) -> Outcome:
        msg_id = _whole(cmd.params[0])
        if msg_id is None or not self._reporter.serves(msg_id):
            return Outcome(_UNSUPPORTED)
        if msg_id == telemetry.MSG_AVAILABLE_MODES:
            index = _whole(cmd.params[1], -1)
            msgs = self._reporter.requested(msg_id, index if index is not None else -1)
            if not msgs:
                return Outcome(_DENIED, f"AVAILABLE_MODES has no mode {index} (param2 0 asks for all)")
            return Outcome(_ACCEPTED, None, tuple(msgs))
        msgs = self._reporter.requested(msg_id)
        if not msgs:
            return Outcome(_TEMP_REJECTED)  # a state message before there is a state
        return Outcome(_ACCEPTED, None, tuple(msgs))

    def _set_message_interval(self, cmd: _Command) -> Outcome:
        msg_id = _whole(cmd.params[0])
        if msg_id is None or not self._reporter.scheduler.set_interval(msg_id, cmd.params[1]):
            return Outcome(_DENIED)
        return Outcome(_ACCEPTED)

    def _get_message_interval(self, cmd: _Command) -> Outcome:
        msg_id = _whole(cmd.params[0])
        if msg_id is None or not 0 <= msg_id <= 0xFFFF:
            return Outcome(_DENIED)
        interval = self._reporter.scheduler.interval_us(msg_id)
        return Outcome(_ACCEPTED, None, (telemetry.message_interval(msg_id, interval),))

    def _capabilities(self, cmd: _Command) -> Outcome:
        if _whole(cmd.params[0]) != 1:
            return Outcome(_ACCEPTED)  # param1 0: "do not send"
        return Outcome(_ACCEPTED, None, (telemetry.autopilot_version(self._system_id),))

    def _protocol_version(self, cmd: _Command) -> Outcome:
        return Outcome(_ACCEPTED, None, (telemetry.protocol_version(),))

    def _get_home(self, cmd: _Command) -> Outcome:
        return Outcome(_ACCEPTED, None, (self._reporter.build(telemetry.MSG_HOME_POSITION),))
