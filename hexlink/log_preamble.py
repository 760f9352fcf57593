"""What a hexlink flight log must hold to stand alone, written as ordinary MAVLink.

A ``.tlog`` of both links (docs/plant-link.md#logs) has the plant's states and the controller's
answers, but not what the controller *was*: airframe, control law, rate, gains, route.
These messages put that in the log so that :mod:`hexlink.replay` can rebuild the very same
controller, and so that any MAVLink tool (``mavlogdump.py``, ``hexlink report``,
QGroundControl's log replay) sees the same facts in messages it already knows.

The preamble (:func:`preamble_messages`), written when the log opens, and again at a
rebuild if the mission, home or parameters changed since the last one::

    STATUSTEXT  hexlink airframe=planar-hex controller=path rate_hz=250 period_s=0.004
                params=50 mission_items=2 home=47.397742,8.545594,488.0 version=0.1.0
                [motor_tau_s=0.05]      (the model's rotor lag; only when not 0)
                [state=estimate nav_mag=... nav_baro_noise_m=...]   (flown on the filter)
    PARAM_VALUE x params        every parameter in force (hexlink.params), REAL32
    MISSION_COUNT, MISSION_ITEM_INT x mission_items
                                global items in their INT frames (6: lat/lon * 1e7)
    HOME_POSITION               degE7, mm; local origin, x = y = z = 0
    STATUSTEXT  hexlink preamble end

Markers, written whenever the controller is rebuilt, after the plant state it was rebuilt
at and before the answer to that state (:mod:`hexlink.replay` applies every marker logged
since the previous answer before its next step):

* :func:`plan_marker_messages` at each new route (a plan epoch, a plant restart, and also
  for an idle or disarmed plan, which means "no controller")::

      STATUSTEXT  hexlink plan epoch=3 kind=mission armed=1 start=0.0,0.0,-0.0 waypoints=2
      STATUSTEXT  hexlink wp 1/2 ned=4.0,0.0,-2.0 yaw=none hold=0.0 radius=none roll=0.0
                  pitch=0.0 speed=none cmd=16 seq=0          (one per waypoint)

  ``start`` is where the route starts (the state the controller was rebuilt at); the
  waypoints are the plan's own, so vehicle-made plans (hold, return, land) replay too.
* :func:`params_marker_messages` when the gains change in flight (route and memory kept)::

      PARAM_VALUE x every parameter
      STATUSTEXT  hexlink params version=7

Grammar: a line is ``hexlink`` then a keyword or ``key=value`` tokens separated by single
spaces. Floats are ``repr`` (they read back bit for bit), tuples join with commas, ``none``
is None, text is percent-quoted. Lines longer than STATUSTEXT's 50 characters go out as
MAVLink 2 chunks (``id`` non-zero, ``chunk_seq`` 0, 1, ...; a short or empty chunk ends
the text), as :func:`hexlink.telemetry.statustext` makes them.

Exactness: PARAM_VALUE carries float32. A value equal to float32 of its default is read as
the default itself (float64), which is what the vehicle holds unless a ground station set
it; values set over MAVLink are float32 already. So gains read back exactly, and the
companion's own constructor (:func:`hexlink.controllers.make_controller` with these params)
gives the same controller from the log as in flight.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple, cast
from urllib.parse import quote, unquote

from pymavlink.dialects.v20 import common as mavlink2

from hexlink import __version__, telemetry
from hexlink.flight_plan import Waypoint
from hexlink.mission.item_messages import item_from_message, item_to_message
from hexlink.mission.items import Mission
from hexlink.params import PARAM_SPECS, Params, float32
from hexlink.tlog import TlogError

if TYPE_CHECKING:
    from hexlink.flight_plan import FlightPlan

__all__ = [
    "PREAMBLE_PREFIX",
    "GainsMarker",
    "LogDecoder",
    "LogSetup",
    "NotAHexlinkLog",
    "PlanMarker",
    "PreambleEnd",
    "params_from_values",
    "params_marker_messages",
    "parse_preamble",
    "plan_marker_messages",
    "preamble_messages",
]

PREAMBLE_PREFIX = "hexlink "
_SEVERITY = mavlink2.MAV_SEVERITY_DEBUG  # machine-readable lines, not for a pilot's eyes
_CHUNK = telemetry.STATUSTEXT_CHUNK
_BROADCAST = (0, 0)  # mission items in a log are addressed to nobody in particular
_QUOTE_SAFE = "/._-~+:"
_SPEC_BY_NAME = {spec.name: spec for spec in PARAM_SPECS}


class NotAHexlinkLog(TlogError):
    """A readable log without a hexlink preamble (another autopilot's, or an old one)."""


# --------------------------------------------------------------------------------------
# Values in lines


def _fmt(value: Any) -> str:
    """One token value: repr for floats, commas for tuples, ``none``, quoted text."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, (int, float)):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, (tuple, list)):
        return ",".join(_fmt(float(v)) for v in value)
    return quote(str(value), safe=_QUOTE_SAFE)


def _line(head: str, **tokens: Any) -> str:
    return " ".join([PREAMBLE_PREFIX + head] + [f"{k}={_fmt(v)}" for k, v in tokens.items()])


def _optional_float(text: str) -> float | None:
    return None if text == "none" else float(text)


def _vector(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(","))


def _statustext(text: str) -> list[mavlink2.MAVLink_message]:
    # A chunk id from the text itself: the same line always packs to the same bytes, so
    # logs made twice from the same flight are identical.
    chunk_id = (zlib.crc32(text.encode("ascii")) & 0xFFFF) or 1
    return telemetry.statustext(text, _SEVERITY, chunk_id)


# --------------------------------------------------------------------------------------
# Writing


def _mission_messages(mission: Mission | None) -> list[mavlink2.MAVLink_message]:
    items = mission.items if mission is not None else ()
    out = [mavlink2.MAVLink_mission_count_message(*_BROADCAST, len(items), 0)]
    out += [item_to_message(item, seq, target=_BROADCAST) for seq, item in enumerate(items)]
    return out


def _param_messages(params: Params) -> list[mavlink2.MAVLink_message]:
    return [params.value_message(name) for name in params.names]


def preamble_messages(
    airframe_name: str,
    controller_name: str,
    params: Params | None,
    mission: Mission | None,
    home: tuple[float, float, float] | None,
    control_period_s: float,
    motor_tau_s: float = 0.0,
    navigation: Mapping[str, str] | None = None,
) -> list[mavlink2.MAVLink_message]:
    """The messages that make a log stand alone (module docstring), in the order to write.

    Parameters
    ----------
    airframe_name : as given to the companion (``planar-hex``, ``omni-hex`` or a .toml path).
    controller_name : ``path``, ``lelkov``, ``lyapunov``, ``lyapunov-di`` or ``geometric``.
    params : the parameters in force (None: the defaults).
    mission : the mission the vehicle holds (None or no items: MISSION_COUNT 0).
    home : (lat_deg, lon_deg, alt_amsl_m) of local NED (0, 0, 0), or None.
    control_period_s : s, the controller's fixed period.
    motor_tau_s : s, the rotor time constant of the companion's airframe model (the
        controllers' feed-forward uses it). Written as ``motor_tau_s=`` only when it is not 0,
        so a log of ideal rotors reads as the logs made before rotor dynamics, and a setup
        line without it means ideal rotors (:attr:`LogSetup.motor_tau_s`).
    navigation : the tokens of an estimate-mode companion's filter (``state=estimate`` and
        the settings that differ from EKF2's, :func:`hexlink.estimation.stage.preamble_tokens`),
        none for a companion that flies on the truth.

    Returns
    -------
    list of pymavlink messages, never packed: ``TlogWriter.write(msg, time_us)`` packs them.
    """
    params = params if params is not None else Params()
    items = mission.items if mission is not None else ()
    setup = _line("airframe=" + _fmt(airframe_name), controller=controller_name,
                  rate_hz=_fmt_rate(control_period_s), period_s=float(control_period_s),
                  params=len(params.names), mission_items=len(items),
                  home=None if home is None else tuple(home), version=__version__)
    if motor_tau_s != 0.0:
        setup += " motor_tau_s=" + _fmt(float(motor_tau_s))
    for key, value in (navigation or {}).items():
        setup += f" {key}={value}"
    out = _statustext(setup)
    out += _param_messages(params)
    out += _mission_messages(mission)
    if home is not None:
        out.append(telemetry.home_position(cast("tuple[float, float, float]", tuple(home)), 0))
    out += _statustext(PREAMBLE_PREFIX + "preamble end")
    return out


def _fmt_rate(period_s: float) -> str:
    return f"{1.0 / period_s:g}"


def _waypoint_line(index: int, count: int, wp: Waypoint) -> str:
    # ``land`` only where it is set, so that logs of plans without a landing read as before.
    landing = {"land": 1} if wp.landing else {}
    return _line(f"wp {index}/{count}", ned=tuple(wp.position_ned_m), yaw=wp.yaw_rad,
                 hold=float(wp.hold_s), radius=_maybe_float(wp.acceptance_radius_m),
                 roll=float(wp.roll_rad), pitch=float(wp.pitch_rad),
                 speed=_maybe_float(wp.speed_mps), cmd=int(wp.command), seq=int(wp.seq),
                 **landing)


def _maybe_float(value: float | None) -> float | None:
    return None if value is None else float(value)


def plan_marker_messages(plan: FlightPlan,
                         start_ned_m: Sequence[float]) -> list[mavlink2.MAVLink_message]:
    """The marker of a controller rebuilt for ``plan`` from ``start_ned_m`` (NED m).

    Write it when the route is rebuilt (new ``plan.epoch``, plant restart), after the
    state it was rebuilt at and before the answer to that state.
    """
    waypoints = tuple(plan.waypoints)
    head = _line("plan", epoch=int(plan.epoch), kind=str(plan.kind), armed=bool(plan.armed),
                 start=tuple(float(c) for c in start_ned_m), waypoints=len(waypoints))
    out = _statustext(head)
    for index, wp in enumerate(waypoints, start=1):
        out += _statustext(_waypoint_line(index, len(waypoints), wp))
    return out


def params_marker_messages(params: Params) -> list[mavlink2.MAVLink_message]:
    """Every PARAM_VALUE, then the marker of gains changed in flight (route, memory kept)."""
    return _param_messages(params) + _statustext(_line("params", version=int(params.version)))


# --------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class LogSetup:
    """What the preamble says (and the parameters in force where it was taken).

    Attributes
    ----------
    airframe : str, name or path as given to the companion.
    controller : str, the control law.
    control_period_s : float, s.
    params : Params built from the PARAM_VALUEs (see the module docstring on exactness).
    mission : Mission from MISSION_COUNT/MISSION_ITEM_INT (lat/lon to 1e-7 deg), about
        ``home`` (or (0, 0, 0) without one).
    home : (lat_deg, lon_deg, alt_amsl_m) exactly as written, or None.
    version : str, hexlink version that wrote the log.
    options : mapping of the setup line's other tokens (str -> str), for newer writers.
    notes : sentences on what could not be restored (unknown or refused parameters).
    """

    airframe: str
    controller: str
    control_period_s: float
    params: Params = field(compare=False, repr=False)
    mission: Mission = field(default_factory=Mission)
    home: tuple[float, float, float] | None = None
    version: str = ""
    options: Mapping[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.control_period_s

    @property
    def motor_tau_s(self) -> float:
        """The rotor time constant of the companion's model, s (``motor_tau_s=`` of the
        setup line; 0, ideal rotors, when the line has none)."""
        return float(self.options.get("motor_tau_s", "0"))


class PlanMarker(NamedTuple):
    """A route rebuild: ``plan`` fields, the route start and waypoints, the setup then."""

    epoch: int
    kind: str
    armed: bool
    start_ned_m: tuple[float, float, float]
    waypoints: tuple[Waypoint, ...]
    setup: LogSetup | None


class GainsMarker(NamedTuple):
    """Gains changed in flight (params ``version``); ``setup.params`` holds the new ones."""

    version: int
    setup: LogSetup | None


class PreambleEnd(NamedTuple):
    """A complete preamble was read; ``setup`` is what it says."""

    setup: LogSetup


def params_from_values(values: Mapping[str, float]) -> tuple[Params, tuple[str, ...]]:
    """A Params holding ``values`` (name -> PARAM_VALUE's float32), and notes on the rest.

    A value equal to float32 of its default is the default (see the module docstring).
    """
    params = Params()
    notes = []
    for name, value in values.items():
        spec = _SPEC_BY_NAME.get(name)
        if spec is None:
            notes.append(f"parameter {name} is unknown to this hexlink and was ignored")
            continue
        if value == float32(spec.default):
            continue
        reason = params.set(name, value)
        if reason is not None:
            notes.append(reason)
    params.pop_events()
    return params, tuple(notes)


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


def _tokens(words: Iterable[str]) -> dict[str, str]:
    out = {}
    for word in words:
        key, sep, value = word.partition("=")
        if sep:
            out[key] = unquote(value)
    return out


class _TextAssembler:
    """STATUSTEXT chunks -> whole texts (MAVLink 2: ``id`` groups, a short chunk ends)."""

    def __init__(self) -> None:
        self._open: dict[tuple[int, int, int], list[str]] = {}

    def feed(self, msg) -> str | None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
        text = text.split("\x00", 1)[0]
        chunk_id = getattr(msg, "id", 0) or 0
        if chunk_id == 0:
            return text
        key = (msg.get_srcSystem(), msg.get_srcComponent(), chunk_id)
        if getattr(msg, "chunk_seq", 0) == 0:
            self._open[key] = []  # a new text under this id: drop any unfinished one
        parts = self._open.get(key)
        if parts is None:
            return None  # its first chunk was not seen
        parts.append(text)
        if len(text) < _CHUNK:
            del self._open[key]
            return "".join(parts)
        return None


def _waypoint(tokens: Mapping[str, str]) -> Waypoint:
    return Waypoint(
        position_ned_m=cast("tuple[float, float, float]", _vector(tokens["ned"])),
        yaw_rad=_optional_float(tokens.get("yaw", "none")),
        hold_s=float(tokens.get("hold", "0.0")),
        acceptance_radius_m=_optional_float(tokens.get("radius", "none")),
        roll_rad=float(tokens.get("roll", "0.0")),
        pitch_rad=float(tokens.get("pitch", "0.0")),
        speed_mps=_optional_float(tokens.get("speed", "none")),
        command=int(tokens.get("cmd", "16")),
        seq=int(tokens.get("seq", "0")),
        landing=tokens.get("land", "0") == "1",
    )


class LogDecoder:
    """Feed every message of a log, in file order; :meth:`feed` returns the hexlink events
    (:class:`PreambleEnd`, :class:`PlanMarker`, :class:`GainsMarker`) each one completes.

    PARAM_VALUEs count wherever they appear (each carries a value in force); mission items
    and HOME_POSITION count only inside a preamble (ground stations move missions too).

    Attributes
    ----------
    setup : LogSetup or None, that of the last complete preamble.
    setup_lines : int, setup lines seen (a preamble begun).
    """

    def __init__(self) -> None:
        self.setup: LogSetup | None = None
        self.setup_lines = 0
        self._texts = _TextAssembler()
        self._values: dict[str, float] = {}
        self._block: dict[str, Any] | None = None  # the preamble being read
        self._plan: dict[str, Any] | None = None  # a plan marker waiting for its waypoints
        self._handlers = {
            "STATUSTEXT": self._on_statustext,
            "PARAM_VALUE": self._on_param_value,
            "MISSION_COUNT": self._on_mission_count,
            "MISSION_ITEM_INT": self._on_mission_item,
            "HOME_POSITION": self._on_home,
        }

    message_types = ("STATUSTEXT", "PARAM_VALUE", "MISSION_COUNT", "MISSION_ITEM_INT",
                     "HOME_POSITION")
    """The message types :meth:`feed` reads (others are ignored)."""

    def feed(self, msg) -> list:
        handler = self._handlers.get(msg.get_type())
        return [] if handler is None else handler(msg)

    # -- messages ------------------------------------------------------------------------

    def _on_param_value(self, msg) -> list:
        self._values[_param_name(msg.param_id)] = float(msg.param_value)
        return []

    def _on_mission_count(self, msg) -> list:
        if self._block is not None and getattr(msg, "mission_type", 0) == 0:
            self._block["count"], self._block["items"] = msg.count, {}
        return []

    def _on_mission_item(self, msg) -> list:
        block = self._block
        if block is not None and getattr(msg, "mission_type", 0) == 0 and msg.seq < block["count"]:
            block["items"][msg.seq] = item_from_message(msg)
        return []

    def _on_home(self, msg) -> list:
        if self._block is not None:
            self._block["home_msg"] = (msg.latitude / 1e7, msg.longitude / 1e7,
                                       msg.altitude / 1000.0)
        return []

    def _on_statustext(self, msg) -> list:
        text = self._texts.feed(msg)
        if text is None or not text.startswith(PREAMBLE_PREFIX):
            return []
        words = text[len(PREAMBLE_PREFIX):].split(" ")
        head = words[0]
        try:
            if head.startswith("airframe="):
                return self._on_setup_line(_tokens(words))
            if head == "preamble" and words[1:] == ["end"]:
                return self._on_preamble_end()
            if head == "plan":
                return self._on_plan(_tokens(words[1:]))
            if head == "wp":
                return self._on_waypoint(words[1], _tokens(words[2:]))
            if head == "params":
                return self._on_params(_tokens(words[1:]))
        except (KeyError, ValueError, IndexError) as exc:
            raise TlogError(f"a hexlink log line cannot be read ({exc!r}): {text!r}") from None
        return []

    # -- lines ---------------------------------------------------------------------------

    def _on_setup_line(self, tokens: dict[str, str]) -> list:
        self.setup_lines += 1
        self._block = {"tokens": tokens, "count": 0, "items": {}, "home_msg": None}
        return []

    def _on_preamble_end(self) -> list:
        block, self._block = self._block, None
        if block is None:
            return []
        self.setup = self._setup_from(block)
        return [PreambleEnd(self.setup)]

    def _setup_from(self, block: dict[str, Any]) -> LogSetup:
        tokens = dict(block["tokens"])
        period = tokens.pop("period_s", None)
        rate = tokens.pop("rate_hz", None)
        control_period_s = float(period) if period is not None else 1.0 / float(rate)
        home_text = tokens.pop("home", "none")
        home = None if home_text == "none" else _vector(home_text)
        if home is None and block["home_msg"] is not None:
            home = block["home_msg"]
        items = block["items"]
        mission_items = tuple(items[s] for s in sorted(items))
        params, notes = params_from_values(self._values)
        expected = int(tokens.get("mission_items", len(mission_items)))
        if len(mission_items) != expected:
            held = len(mission_items)
            notes += (f"the preamble lists {expected} mission items but holds {held}",)
        return LogSetup(
            airframe=tokens.pop("airframe"),
            controller=tokens.pop("controller"),
            control_period_s=control_period_s,
            params=params,
            mission=Mission(mission_items, cast("tuple[float, float, float]", home or (0.0, 0.0, 0.0))),
            home=cast("tuple[float, float, float] | None", home),
            version=tokens.pop("version", ""),
            options=MappingProxyType(tokens),
            notes=notes,
        )

    def _current_setup(self) -> LogSetup | None:
        """The last preamble's setup with the parameters in force now."""
        if self.setup is None:
            return None
        params, notes = params_from_values(self._values)
        return dataclasses.replace(self.setup, params=params, notes=notes)

    def _on_plan(self, tokens: dict[str, str]) -> list:
        self._plan = {
            "epoch": int(tokens["epoch"]),
            "kind": tokens["kind"],
            "armed": tokens["armed"] == "1",
            "start": _vector(tokens["start"]),
            "count": int(tokens["waypoints"]),
            "waypoints": [],
        }
        return self._plan_if_complete()

    def _on_waypoint(self, position: str, tokens: dict[str, str]) -> list:
        plan = self._plan
        if plan is None:
            return []
        index, _, count = position.partition("/")
        if int(count) != plan["count"] or int(index) != len(plan["waypoints"]) + 1:
            raise ValueError(f"waypoint {position} out of order")
        plan["waypoints"].append(_waypoint(tokens))
        return self._plan_if_complete()

    def _plan_if_complete(self) -> list:
        plan = self._plan
        if plan is None or len(plan["waypoints"]) < plan["count"]:
            return []
        self._plan = None
        start = tuple(plan["start"])
        if len(start) != 3 or not all(map(math.isfinite, start)):
            raise ValueError(f"plan start {start!r} is not a finite NED position")
        return [PlanMarker(plan["epoch"], plan["kind"], plan["armed"], start,
                           tuple(plan["waypoints"]), self._current_setup())]

    def _on_params(self, tokens: dict[str, str]) -> list:
        return [GainsMarker(int(tokens["version"]), self._current_setup())]


def parse_preamble(records: Iterable, name: str = "the log") -> LogSetup:
    """The setup of the first complete preamble in ``records``.

    Parameters
    ----------
    records : iterable of ``(time_us, msg)`` (``read_tlog``'s LogRecords) in file order.
    name : how sentences name the log.

    Raises
    ------
    NotAHexlinkLog
        No preamble at all (one sentence).
    TlogError
        A preamble that starts but does not end, or a line that cannot be read.
    """
    decoder = LogDecoder()
    for _, msg in records:
        for event in decoder.feed(msg):
            if isinstance(event, PreambleEnd):
                return event.setup
    if decoder.setup_lines:
        raise TlogError(f"{name} has a hexlink preamble that never ends (a cut-off log?)")
    raise NotAHexlinkLog(
        f"{name} is not a hexlink flight log: it has no hexlink preamble (STATUSTEXT "
        "'hexlink airframe=...'), which replay needs to rebuild the controller "
        "(hexlink report still reads it)")
