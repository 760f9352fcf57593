"""The vehicle's parameters: controller gains, mission and system settings, served over MAVLink.

Every parameter is a float sent as ``MAV_PARAM_TYPE_REAL32``, including the few that only
take whole numbers (an action code, an on/off switch). One type sidesteps the two ways
autopilots pack integers into ``PARAM_VALUE.param_value`` (PX4 bytewise, ArduPilot C
cast), which ground stations guess from the autopilot type and get wrong for a newcomer.

Names are at most 16 characters (``param_id``). Where PX4 has a parameter that means the
same thing, hexlink uses PX4's name so that ground stations find it where they look
(MAVSDK's ``set_takeoff_altitude`` writes ``MIS_TAKEOFF_ALT``, QGroundControl's safety page
shows ``NAV_DLL_ACT``). Where PX4 has none, the name is hexlink's, in PX4's group:
``MIS_MIN_ALT`` and ``MIS_MAX_ALT`` (PX4's only altitude ceiling is its geofence's
``GF_MAX_VER_DIST``, left free for a geofence). ``SYS_FAILURE_EN`` is PX4's, with another
default (1: failure injection accepted; :mod:`hexlink.vehicle.failure_injection`); MAVSDK's
failure plugin reads it as an integer and, finding a REAL32, injects anyway. The controller
gains get hexlink names by loop (``LOC_`` locomotion loop, seed 000 eqs. 8-33; ``LEL_`` seed
000's trajectory loop, eqs. 6-7; ``PATH_`` our path-following loop; ``LYA_`` seed 001's
eq. 29 for the omni-hex airframe, one parameter per axis of its diagonal gains; ``GEO_`` the
omni-hex's geometric baseline, as natural frequencies and damping ratios that the law scales
by the airframe's mass and inertia); the ``px4`` baseline's are PX4's own (``MPC_XY_P``,
``MC_ROLLRATE_P``, ...). A baseline's gains are served only while it flies
(:meth:`Params.serve_controller`). Angles are in degrees, as ground
stations show them; the gain builders convert to the radians the controllers use.

:class:`Params` is sans-IO like the mission transfer: ``handle(msg)`` answers
PARAM_REQUEST_LIST, PARAM_REQUEST_READ (by name or index) and PARAM_SET with PARAM_VALUE,
and what the vehicle must hear of is appended to :attr:`Params.events` as a typed event
(:class:`ParamChanged`, :class:`ParamRefused`).

A PARAM_SET whose value is NaN, infinite, out of range or fractional for a whole-number
parameter changes nothing; the PARAM_VALUE that answers it carries the value in force,
which is how the protocol says "refused". Every accepted change increments
:attr:`Params.version`: whoever runs the controller compares it with the version it built
from and rebuilds with :meth:`Params.locomotion_gains`, :meth:`Params.lelkov_gains`,
:meth:`Params.path_gains`, :meth:`Params.lyapunov_gains`, :meth:`Params.px4_gains` and
:meth:`Params.geometric_gains`.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from hexlink.control.backstepping import LocomotionGains
from hexlink.control.geometric import GeometricGains
from hexlink.control.lyapunov import LyapunovGains
from hexlink.control.path import PathGains
from hexlink.control.px4_gains import Px4Gains
from hexlink.control.trajectory import LelkovGains
from hexlink.mission.feasibility import FeasibilityLimits
from hexlink.navigation import NavSettings
from hexlink.param_tables.gains import BASELINE_GAIN_SPECS, GAIN_CLASSES, PAPER_GAIN_SPECS
from hexlink.param_tables.spec import ParamSpec
from hexlink.param_tables.vehicle import VEHICLE_SPECS

__all__ = [
    "AIRFRAME_GAIN_GROUPS",
    "CONTROLLER_GAIN_GROUPS",
    "LINK_LOSS_ACTIONS",
    "PARAM_SPECS",
    "ParamChanged",
    "ParamEvent",
    "ParamRefused",
    "ParamSpec",
    "Params",
    "float32",
]

LINK_LOSS_ACTIONS = ("continue", "hold", "return", "land")
"""NAV_DLL_ACT values 0..3, in PX4's numbering (0 disabled, 1 hold, 2 return, 3 land)."""

_PARAM_ID_LEN = 16
_REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32



@dataclass(frozen=True)
class ParamChanged:
    """Parameter ``name`` took ``value`` (in its unit): a change, not a repeat of the value."""

    name: str
    value: float


@dataclass(frozen=True)
class ParamRefused:
    """A set or read of ``name`` was refused; ``reason`` says why in one sentence. ``name``
    is ``"#N"`` for a read of index N that does not exist."""

    name: str
    reason: str


ParamEvent = ParamChanged | ParamRefused
"""What :attr:`Params.events` holds."""


# A gain that its dataclass no longer has is left out (tests/test_params.py checks that the
# table and the dataclasses agree both ways, so drift is caught there, not in flight).
PARAM_SPECS: tuple[ParamSpec, ...] = tuple(
    spec for spec in (*PAPER_GAIN_SPECS, *VEHICLE_SPECS, *BASELINE_GAIN_SPECS)
    if spec.field is None
    or spec.field in {f.name for f in dataclasses.fields(GAIN_CLASSES[spec.group])}
)
_SPEC_BY_NAME = {spec.name: spec for spec in PARAM_SPECS}
assert len(_SPEC_BY_NAME) == len(PARAM_SPECS), "duplicate parameter names"
assert all(len(spec.name) <= _PARAM_ID_LEN for spec in PARAM_SPECS), "param_id too long"


# The gain groups each airframe's controllers read: a vehicle serves those and the mission
# settings, as PX4 lists only the parameters of the modules it runs.
AIRFRAME_GAIN_GROUPS = {"planar-hex": ("locomotion", "lelkov", "path"), "omni-hex": ("lyapunov",)}
# Gain groups served only while their controller flies (Params.serve_controller): the
# baselines' own parameters stay out of every other vehicle's list (and of the logs it
# records). ``stabilize`` reads the lelkov gains (hexlink.control.stabilize), served anyway.
CONTROLLER_GAIN_GROUPS = {"px4": ("px4",), "geometric": ("geometric",)}
_COMMON_GROUPS = ("mission", "system")  # served whatever the airframe


def float32(value: float) -> float:
    """``value`` rounded to the nearest float32, as PARAM_VALUE carries it."""
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:  # beyond float32: out of every range anyway
        return math.copysign(math.inf, value)


def _param_name(raw: Any) -> str:
    # pymavlink hands char[16] over as str (bytes for hand-built messages); a 16-character
    # name has no terminating NUL.
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


class Params:
    """The parameter store and its MAVLink protocol, sans-IO.

    Parameters
    ----------
    overrides : mapping of str to float, optional
        Starting values by name (a bad name or value raises ``ValueError``).
    system_id, component_id : int
        Ours: requests addressed to another system or component are ignored.
    airframe_kind : str, optional
        Serve only the gains of this airframe's controllers (:data:`AIRFRAME_GAIN_GROUPS`)
        and the mission and system settings; None serves every parameter (log replay,
        tests). The gain builders work either way (a group not served keeps its defaults).

    Attributes
    ----------
    version : int
        Incremented by every accepted change (starts at 0).
    events : list of ParamEvent
        :class:`ParamChanged` and :class:`ParamRefused`, oldest first; drain with
        :meth:`pop_events`.
    """

    def __init__(
        self,
        overrides: Mapping[str, float] | None = None,
        system_id: int = 1,
        component_id: int = 1,
        airframe_kind: str | None = None,
    ) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self.version = 0
        self.events: list[ParamEvent] = []
        if airframe_kind is not None and airframe_kind not in AIRFRAME_GAIN_GROUPS:
            raise ValueError(f"unknown airframe kind {airframe_kind!r}; expected one of "
                             f"{', '.join(AIRFRAME_GAIN_GROUPS)}")
        groups = None if airframe_kind is None else {*AIRFRAME_GAIN_GROUPS[airframe_kind], *_COMMON_GROUPS}
        self._groups = groups
        self._select()
        self._values = {spec.name: spec.default for spec in PARAM_SPECS}
        for name, value in (overrides or {}).items():
            reason = self.set(name, value)
            if reason is not None:
                raise ValueError(reason)
        self.version = 0
        self.events.clear()
        self._handlers = {
            "PARAM_REQUEST_LIST": self._on_request_list,
            "PARAM_REQUEST_READ": self._on_request_read,
            "PARAM_SET": self._on_set,
        }

    def _select(self) -> None:
        groups = self._groups
        self._specs = tuple(spec for spec in PARAM_SPECS if groups is None or spec.group in groups)
        self._served = {spec.name: spec for spec in self._specs}

    def serve_controller(self, controller: str) -> None:
        """Serve the gains of ``controller`` too (:data:`CONTROLLER_GAIN_GROUPS`; nothing for a
        controller whose gains are served already). A store that serves everything
        (``airframe_kind`` None) is unchanged. Call it before the list is first sent."""
        extra = CONTROLLER_GAIN_GROUPS.get(controller, ())
        if self._groups is None or not extra:
            return
        self._groups = {*self._groups, *extra}
        self._select()

    # -- values --------------------------------------------------------------------------

    @property
    def names(self) -> tuple[str, ...]:
        """Every parameter served, in index order."""
        return tuple(spec.name for spec in self._specs)

    def spec(self, name: str) -> ParamSpec:
        """The :class:`ParamSpec` of ``name`` (``KeyError`` if there is none)."""
        return _SPEC_BY_NAME[name]

    def get(self, name: str) -> float:
        """The value in force, in the parameter's unit."""
        return self._values[name]

    def set(self, name: str, value: float) -> str | None:
        """Set one parameter; None on success, else why not (one sentence).

        Setting the value already in force succeeds without changing :attr:`version`.
        """
        spec = self._served.get(name)
        if spec is None:
            reason = f"there is no parameter {name!r}"
            self.events.append(ParamRefused(name, reason))
            return reason
        try:
            value = float(value)
        except (TypeError, ValueError):
            value = math.nan
        problem = spec.problem(value)
        if problem is not None:
            self.events.append(ParamRefused(name, problem))
            return problem
        if value != self._values[name]:
            self._values[name] = value
            self.version += 1
            self.events.append(ParamChanged(name, value))
        return None

    def pop_events(self) -> list[ParamEvent]:
        """Return the events so far, oldest first, and forget them."""
        events, self.events = self.events, []
        return events

    # -- what the controllers and the vehicle read ---------------------------------------

    def _gains(self, cls: type, group: str) -> Any:
        values: dict[str, Any] = {}
        axes: dict[str, list[float]] = {}  # per-axis fields, filled from the defaults
        for spec in PARAM_SPECS:
            if spec.group != group or spec.field is None:
                continue
            value = self._values[spec.name]
            if spec.index is not None:
                axes.setdefault(spec.field, list(getattr(cls(), spec.field)))[spec.index] = value
            elif spec.zero_is_none and value == 0.0:
                values[spec.field] = None
            elif spec.degrees:
                values[spec.field] = math.radians(value)
            elif spec.integer:
                values[spec.field] = type(getattr(cls(), spec.field))(value)
            else:
                values[spec.field] = value
        values.update({name: tuple(vector) for name, vector in axes.items()})
        return dataclasses.replace(cls(), **values)

    def locomotion_gains(self) -> LocomotionGains:
        """The locomotion loop's gains in force (seed 000, eqs. 8-33)."""
        return self._gains(LocomotionGains, "locomotion")

    def lelkov_gains(self) -> LelkovGains:
        """The seed 000 trajectory loop's gains in force (eqs. 6-7)."""
        return self._gains(LelkovGains, "lelkov")

    def path_gains(self) -> PathGains:
        """The path-following loop's gains in force."""
        return self._gains(PathGains, "path")

    def lyapunov_gains(self) -> LyapunovGains:
        """Seed 001's eq. 29 gains in force (the omni-hex controllers)."""
        return self._gains(LyapunovGains, "lyapunov")

    def px4_gains(self) -> Px4Gains:
        """The px4 baseline's parameters in force (PX4's names). Its vertical speed limits
        are the vehicle's MPC_Z_VEL_MAX_UP / _DN, one parameter each, as on PX4, where the
        position controller and the planned legs read the same two."""
        return dataclasses.replace(self._gains(Px4Gains, "px4"), z_vel_max_up=self._values["MPC_Z_VEL_MAX_UP"],
                                   z_vel_max_dn=self._values["MPC_Z_VEL_MAX_DN"])

    def geometric_gains(self) -> GeometricGains:
        """The omni-hex geometric baseline's gains in force (hexlink.control.geometric)."""
        return self._gains(GeometricGains, "geometric")

    @property
    def acceptance_radius_m(self) -> float:
        """NAV_ACC_RAD: radius (m) for waypoints that give none."""
        return self._values["NAV_ACC_RAD"]

    @property
    def takeoff_altitude_m(self) -> float:
        """MIS_TAKEOFF_ALT: metres above home."""
        return self._values["MIS_TAKEOFF_ALT"]

    @property
    def return_altitude_m(self) -> float:
        """RTL_RETURN_ALT: lowest altitude (m above home) of the flight home."""
        return self._values["RTL_RETURN_ALT"]

    @property
    def land_speed_mps(self) -> float:
        """MPC_LAND_SPEED: speed (m/s) of a landing's final descent."""
        return self._values["MPC_LAND_SPEED"]

    def nav_settings(self) -> NavSettings:
        """The mission settings in force, as :mod:`hexlink.navigation` reads them."""
        return NavSettings(self.acceptance_radius_m, self.land_speed_mps, self.return_altitude_m,
                           self._values["MPC_Z_VEL_MAX_UP"], self._values["MPC_Z_VEL_MAX_DN"])

    def feasibility_limits(self) -> FeasibilityLimits:
        """What a mission is checked against (:func:`hexlink.mission.feasibility.check_mission`):
        MIS_MIN_ALT, MIS_MAX_ALT, MIS_DIST_1WP, MIS_DIST_WPS and NAV_ACC_RAD in force."""
        values = self._values
        return FeasibilityLimits(
            min_altitude_m=values["MIS_MIN_ALT"], max_altitude_m=values["MIS_MAX_ALT"],
            first_waypoint_max_m=values["MIS_DIST_1WP"], leg_max_m=values["MIS_DIST_WPS"],
            acceptance_radius_m=self.acceptance_radius_m)

    @property
    def link_loss_action(self) -> str:
        """NAV_DLL_ACT as a word: one of :data:`LINK_LOSS_ACTIONS`."""
        return LINK_LOSS_ACTIONS[int(self._values["NAV_DLL_ACT"])]

    @property
    def link_loss_timeout_s(self) -> float:
        """COM_DL_LOSS_T: seconds without a GCS HEARTBEAT that count as link loss."""
        return self._values["COM_DL_LOSS_T"]

    @property
    def disarm_after_landing_s(self) -> float:
        """COM_DISARM_LAND: seconds on the ground after a landing before disarming."""
        return self._values["COM_DISARM_LAND"]

    @property
    def disarm_preflight_s(self) -> float:
        """COM_DISARM_PRFLT: seconds armed on the ground without a launch before disarming
        (<= 0: never)."""
        return self._values["COM_DISARM_PRFLT"]

    @property
    def offboard_loss_timeout_s(self) -> float:
        """COM_OF_LOSS_T: seconds without a setpoint that count as offboard loss."""
        return self._values["COM_OF_LOSS_T"]

    @property
    def offboard_loss_action(self) -> float:
        """COM_OBL_RC_ACT, as its code (:func:`hexlink.vehicle.offboard.loss_mode` reads it)."""
        return self._values["COM_OBL_RC_ACT"]

    @property
    def failure_injection_enabled(self) -> bool:
        """SYS_FAILURE_EN: whether MAV_CMD_INJECT_FAILURE is accepted."""
        return self._values["SYS_FAILURE_EN"] != 0.0

    def set_link_loss_action(self, action: str) -> None:
        """Set NAV_DLL_ACT by word (``ValueError`` for an unknown one)."""
        if action not in LINK_LOSS_ACTIONS:
            raise ValueError(
                f"unknown link loss action {action!r}; choose {', '.join(LINK_LOSS_ACTIONS)}")
        self.set("NAV_DLL_ACT", float(LINK_LOSS_ACTIONS.index(action)))

    # -- protocol ------------------------------------------------------------------------

    def value_message(self, name: str) -> mavlink2.MAVLink_message:
        """PARAM_VALUE of ``name`` as it stands."""
        return self.value_at(self.names.index(name))

    def value_at(self, index: int) -> mavlink2.MAVLink_message:
        """PARAM_VALUE of the parameter at ``index`` (0 .. count - 1) as it stands: what a
        list sender that paces the list (:mod:`hexlink.companion.pacing`) sends one by one."""
        name = self._specs[index].name
        return mavlink2.MAVLink_param_value_message(
            name.encode("ascii"), float32(self._values[name]), _REAL32, len(self._specs), index
        )

    @property
    def count(self) -> int:
        """How many parameters are served (PARAM_VALUE's ``param_count``)."""
        return len(self._specs)

    def wants_list(self, msg: mavlink2.MAVLink_message) -> bool:
        """True for a PARAM_REQUEST_LIST addressed to us: a list sender may take it instead
        of :meth:`handle` (which answers with the whole list at once)."""
        return msg.get_type() == "PARAM_REQUEST_LIST" and self._addressed_to_us(msg)

    def handle(self, msg: mavlink2.MAVLink_message) -> list[mavlink2.MAVLink_message]:
        """Answer a PARAM_* message addressed to us; returns the PARAM_VALUE replies.

        Unknown names and indices get no reply, as the parameter protocol says (the
        reason is an event for the vehicle's STATUSTEXT).
        """
        handler = self._handlers.get(msg.get_type())
        if handler is None or not self._addressed_to_us(msg):
            return []
        return handler(msg)

    def _addressed_to_us(self, msg: mavlink2.MAVLink_message) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.system_id) and component in (0, self.component_id)

    def _on_request_list(self, msg: Any) -> list:
        # All at once, for callers without a link (tests, in-process use): the companion
        # paces the list itself (wants_list, value_at), and a ground station that misses
        # one reads it again by index.
        return [self.value_at(index) for index in range(len(self._specs))]

    def _on_request_read(self, msg: Any) -> list:
        index = msg.param_index
        if index >= 0:
            if index >= len(self._specs):
                self.events.append(ParamRefused(f"#{index}", f"there is no parameter {index}"))
                return []
            return [self.value_message(self._specs[index].name)]
        name = _param_name(msg.param_id)
        if name not in self._served:
            self.events.append(ParamRefused(name, f"there is no parameter {name!r}"))
            return []
        return [self.value_message(name)]

    def _on_set(self, msg: Any) -> list:
        name = _param_name(msg.param_id)
        if name not in self._served:
            self.events.append(ParamRefused(name, f"there is no parameter {name!r}"))
            return []
        # The value arrives as float32 and is stored as such, so reading it back returns
        # exactly what was sent.
        self.set(name, float(msg.param_value))
        return [self.value_message(name)]
