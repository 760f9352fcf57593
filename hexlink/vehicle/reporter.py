"""What the vehicle says of itself: the scheduled streams, and HEARTBEAT, MISSION_CURRENT,
EXTENDED_SYS_STATE and (while it is streamed) CURRENT_MODE again whenever what they say
changes.

:class:`Reporter` builds telemetry (:mod:`hexlink.telemetry`) from a :class:`Status`, the
facade's snapshot of the vehicle, which it asks for when it needs one. It keeps the boot
clock (``time_boot_ms`` counts from the first call the vehicle got), the last thrusts
commanded (reported as PX4's normalised motor outputs and PWM, :mod:`hexlink.motor_outputs`),
the stream scheduler (rates as SET_MESSAGE_INTERVAL left them) and what each on-change
message said when it last went out. AUTOPILOT_VERSION, PROTOCOL_VERSION, AVAILABLE_MODES and
GPS_GLOBAL_ORIGIN are served on request only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from hexlink import telemetry
from hexlink.battery_link import BatteryReading, battery_status
from hexlink.mission.transfer import MissionTransfer
from hexlink.motor_outputs import MotorRange, normalised_outputs, pwm_outputs
from hexlink.navigation_telemetry import NAVIGATION_RATES_HZ
from hexlink.state import VehicleState
from hexlink.vehicle.modes import available_modes, current_mode

if TYPE_CHECKING:
    from hexlink.vehicle.navigation_health import NavigationHealth

__all__ = ["AUTOPILOT_VERSION", "ON_REQUEST", "Reporter", "Status", "landed_state"]

AUTOPILOT_VERSION = mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION
ON_REQUEST = frozenset({AUTOPILOT_VERSION, telemetry.MSG_PROTOCOL_VERSION,
                        telemetry.MSG_AVAILABLE_MODES, telemetry.MSG_GPS_GLOBAL_ORIGIN})
"""Served on request only, never streamed."""


_CHARGE_CRITICAL = mavlink2.MAV_BATTERY_CHARGE_STATE_CRITICAL


class Status(NamedTuple):
    """The vehicle as its telemetry reports it."""

    custom_mode: int
    armed: bool
    state_valid: bool
    state: VehicleState | None  # the last valid state; None while the state is invalid
    landed_state: int  # MAV_LANDED_STATE
    mission_state: int  # MISSION_STATE
    home: tuple[float, float, float]  # lat_deg, lon_deg, alt_amsl_m
    armable: bool  # arming would be accepted now
    rotor_failure_mode: str = ""  # a rotor failure's control mode (hexlink.control.fault_tolerance), "" none
    geofence: tuple[bool, bool] = (False, True)  # (present, healthy): hexlink.vehicle.fence_guard
    failsafe_state: int = 0  # MAV_STATE of a latched navigation failsafe (CRITICAL, EMERGENCY), 0 none
    battery: BatteryReading | None = None  # the battery in force (hexlink.vehicle.battery_monitor), None unknown
    battery_charge: int = 0  # its MAV_BATTERY_CHARGE_STATE
    home_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the home returns go to, about the origin


def landed_state(*, state_valid: bool, on_ground: bool, armed: bool, climbing: bool,
                 landing: bool) -> int:
    """MAV_LANDED_STATE: UNDEFINED without a valid state; on the ground, TAKEOFF while an
    armed vehicle is about to climb, else ON_GROUND; in the air, LANDING while a landing is
    flown, TAKEOFF while a takeoff is, else IN_AIR."""
    if not state_valid:
        return mavlink2.MAV_LANDED_STATE_UNDEFINED
    if on_ground:
        if armed and climbing:
            return mavlink2.MAV_LANDED_STATE_TAKEOFF
        return mavlink2.MAV_LANDED_STATE_ON_GROUND
    if landing:
        return mavlink2.MAV_LANDED_STATE_LANDING
    if climbing:
        return mavlink2.MAV_LANDED_STATE_TAKEOFF
    return mavlink2.MAV_LANDED_STATE_IN_AIR


def _system_status(status: Status) -> int:
    """MAV_STATE: STANDBY disarmed; armed, ACTIVE, or CRITICAL without a valid state or after
    a rotor failure (flying on, degraded, as PX4 reports a failsafe), EMERGENCY when the
    failure left the vehicle without control of its attitude; a navigation failsafe shows
    its own ``failsafe_state``."""
    if not status.armed:
        return mavlink2.MAV_STATE_STANDBY
    if (status.rotor_failure_mode == "uncontrollable"
            or status.failsafe_state == mavlink2.MAV_STATE_EMERGENCY):
        return mavlink2.MAV_STATE_EMERGENCY
    if status.rotor_failure_mode or not status.state_valid or status.failsafe_state:
        return mavlink2.MAV_STATE_CRITICAL
    return mavlink2.MAV_STATE_ACTIVE


class Reporter:
    """Telemetry messages from :class:`Status` snapshots (``status()`` gives one).

    Parameters
    ----------
    system_id : int
        Ours, for AUTOPILOT_VERSION.
    transfer : MissionTransfer
        Builds MISSION_CURRENT (its own replies carry the same message).
    status : callable
        The vehicle's :class:`Status` as it stands.
    motors : MotorRange
        The motors' thrust range, which normalises the thrusts.
    changes_status : callable, optional
        A cheaper snapshot for :meth:`changes`, which runs after every call the vehicle
        gets (every control step): right in the fields the on-change messages read
        (``custom_mode``, ``armed``, ``state_valid``, ``landed_state``, ``mission_state``,
        ``rotor_failure_mode``, ``failsafe_state``), the rest free; ``status`` if None.
    """

    def __init__(self, system_id: int, transfer: MissionTransfer,
                 status: Callable[[], Status], motors: MotorRange,
                 changes_status: Callable[[], Status] | None = None) -> None:
        self.scheduler = telemetry.TelemetryScheduler()
        self._system_id = system_id
        self._transfer = transfer
        self._status = status
        self._changes_status = status if changes_status is None else changes_status
        self._motors = motors
        self._t0_s: float | None = None
        self._now_s = 0.0
        self._thrusts_n: tuple[float, ...] | None = None
        self._last_mission_current: tuple[int, int, int] | None = None
        self._last_heartbeat: tuple[int, bool, int] | None = None
        self._last_landed: int | None = None
        self._last_mode: int | None = None
        self.navigation: NavigationHealth | None = None
        """The filter's view (estimate mode): its streams and SYS_STATUS's sensor bits."""

    @property
    def now_s(self) -> float:
        """The time of the call the vehicle is in."""
        return self._now_s

    def clock(self, now_s: float) -> None:
        """The time of the call the vehicle is in (the first one is boot)."""
        if self._t0_s is None:
            self._t0_s = now_s
        self._now_s = now_s

    def thrusts(self, thrusts_n: Sequence[float]) -> None:
        """The motor thrusts (N) just commanded; kept as they were if not numbers."""
        try:
            self._thrusts_n = tuple(map(float, thrusts_n))[:telemetry.MOTOR_COUNT]
        except (TypeError, ValueError):
            pass

    def serves(self, msg_id: int | None) -> bool:
        """True for a message REQUEST_MESSAGE may ask for: a stream or one of :data:`ON_REQUEST`."""
        return msg_id in self.scheduler.streams or msg_id in ON_REQUEST

    def changes(self) -> list[Any]:
        """MISSION_CURRENT, HEARTBEAT, EXTENDED_SYS_STATE and CURRENT_MODE if what they say
        changed since they last went out (all but the first only once they went out once:
        their first copies come with the first stream)."""
        status = self._changes_status()
        out = []
        if self._mission_current_key(status) != self._last_mission_current:
            out.append(self._mission_current(status))
        if (self._last_heartbeat is not None
                and self._heartbeat_key(status) != self._last_heartbeat):
            out.append(self._heartbeat(status))
        if self._last_landed is not None and status.landed_state != self._last_landed:
            out.append(self._extended_sys_state(status))
        if (self._last_mode is not None and status.custom_mode != self._last_mode
                and self.scheduler.interval_us(telemetry.MSG_CURRENT_MODE) > 0):
            out.append(self._current_mode(status))  # only while it is streamed
        return out

    def due(self, now_s: float) -> list[Any]:
        """The streams due at ``now_s``, those that have something to say."""
        out = []
        for msg_id in self.scheduler.due(now_s):
            msg = self.build(msg_id)
            if msg is not None:
                out.append(msg)
        return out

    def requested(self, msg_id: int, index: int = 0) -> list[Any]:
        """The answer to REQUEST_MESSAGE ``msg_id``: as :meth:`build`, except that the motor
        outputs say zero thrust before the first control step, and AVAILABLE_MODES is every
        mode for ``index`` 0 (its param2), else the one at ``index``. Empty when there is
        nothing to say yet (or no such mode)."""
        if msg_id == telemetry.MSG_AVAILABLE_MODES:
            return list(available_modes(index))
        msg = self.build(msg_id, zero_thrust=True)
        return [] if msg is None else [msg]

    def build(self, msg_id: int, *, zero_thrust: bool = False) -> Any:
        """One telemetry message by id, or None when there is nothing to say yet (motor
        outputs before the first control step, unless ``zero_thrust``)."""
        status = self._status()
        if msg_id == telemetry.MSG_HEARTBEAT:
            return self._heartbeat(status)
        navigation = self.navigation
        if msg_id == telemetry.MSG_SYS_STATUS:
            return telemetry.sys_status(
                status.state_valid, status.armable, fence_present=status.geofence[0],
                fence_healthy=status.geofence[1], battery=status.battery,
                battery_healthy=status.battery_charge < _CHARGE_CRITICAL,
                sensors=None if navigation is None else navigation.sensor_bits(self._now_s, status.state_valid))
        if msg_id == telemetry.MSG_BATTERY_STATUS:
            return None if status.battery is None else battery_status(status.battery, status.battery_charge)
        if msg_id == telemetry.MSG_EXTENDED_SYS_STATE:
            return self._extended_sys_state(status)
        if msg_id == telemetry.MSG_MISSION_CURRENT:
            return self._mission_current(status)
        if msg_id == telemetry.MSG_HOME_POSITION:
            return telemetry.home_position(status.home, self._boot_ms() * 1000, status.home_ned_m)
        if msg_id in (telemetry.MSG_ACTUATOR_OUTPUT_STATUS, telemetry.MSG_SERVO_OUTPUT_RAW):
            outputs = self._outputs(zero_thrust)
            if outputs is None:
                return None
            if msg_id == telemetry.MSG_SERVO_OUTPUT_RAW:
                return telemetry.servo_output_raw(
                    pwm_outputs(outputs, self._motors, status.armed), self._boot_ms() * 1000)
            return telemetry.actuator_output_status(outputs, self._boot_ms() * 1000)
        if msg_id == telemetry.MSG_CURRENT_MODE:
            return self._current_mode(status)
        if msg_id == AUTOPILOT_VERSION:
            return telemetry.autopilot_version(self._system_id)
        if msg_id == telemetry.MSG_PROTOCOL_VERSION:
            return telemetry.protocol_version()
        if msg_id == telemetry.MSG_GPS_GLOBAL_ORIGIN:
            return telemetry.gps_global_origin(status.home, self._boot_ms() * 1000)
        if navigation is not None and msg_id in NAVIGATION_RATES_HZ:
            return navigation.build(msg_id, self._boot_ms() * 1000)
        state = status.state
        if state is None:
            return None
        if msg_id == telemetry.MSG_VFR_HUD:
            return telemetry.vfr_hud(state, status.home, self._outputs(True))
        if msg_id == telemetry.MSG_ALTITUDE:
            return telemetry.altitude(state, status.home, self._boot_ms() * 1000)
        if msg_id == telemetry.MSG_GLOBAL_POSITION_INT:
            return telemetry.global_position_int(state, status.home, self._boot_ms())
        if msg_id == telemetry.MSG_LOCAL_POSITION_NED:
            return telemetry.local_position_ned(state, self._boot_ms())
        if msg_id == telemetry.MSG_ATTITUDE:
            return telemetry.attitude(state, self._boot_ms())
        if msg_id == telemetry.MSG_ATTITUDE_QUATERNION:
            return telemetry.attitude_quaternion(state, self._boot_ms())
        return None

    # -- the on-change messages ----------------------------------------------------------

    def _outputs(self, zero_thrust: bool) -> tuple[float, ...] | None:
        """The normalised motor outputs of the last thrusts (zeros, or None, before any)."""
        if self._thrusts_n is None:
            return (0.0,) * telemetry.MOTOR_COUNT if zero_thrust else None
        return normalised_outputs(self._thrusts_n, self._motors)

    def boot_ms(self) -> int:
        """Milliseconds since boot, as ``time_boot_ms`` fields count them."""
        return self._boot_ms()

    def _boot_ms(self) -> int:
        return max(0, round((self._now_s - (self._t0_s or 0.0)) * 1000.0))

    def _heartbeat_key(self, status: Status) -> tuple[int, bool, int]:
        return (status.custom_mode, status.armed, _system_status(status))

    def _mission_current_key(self, status: Status) -> tuple[int, int, int]:
        return (self._transfer.current_seq, len(self._transfer.mission), status.mission_state)

    def _heartbeat(self, status: Status) -> Any:
        self._last_heartbeat = self._heartbeat_key(status)
        return telemetry.heartbeat(status.custom_mode, status.armed, _system_status(status))

    def _mission_current(self, status: Status) -> Any:
        self._transfer.mission_state = status.mission_state
        self._last_mission_current = self._mission_current_key(status)
        return self._transfer.mission_current_message()

    def _current_mode(self, status: Status) -> Any:
        self._last_mode = status.custom_mode
        return current_mode(status.custom_mode)

    def _extended_sys_state(self, status: Status) -> Any:
        self._last_landed = status.landed_state
        return telemetry.extended_sys_state(status.landed_state)
