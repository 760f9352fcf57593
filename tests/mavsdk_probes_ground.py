"""The catalogue's probes on the ground, disarmed and still (tests/mavsdk_plugins.py): the
connection, Info, Param, Telemetry, Calibration, Failure, Geofence and the Action and
Offboard calls a script makes before it flies. In the order the session runs them.

PX4 SITL's answers are those of a PX4 multicopter SITL (gz x500 / jmavsim iris) without
RC and with its default parameters, through the same MAVSDK calls.
"""

from __future__ import annotations

import math

from mavsdk_probe import Probe, registrar
from mavsdk_session import PACING, TAKEOFF_M, answer, first, until

from hexlink import __version__
from hexlink.vehicle import DEFAULT_HOME

__all__ = ["GROUND", "LISTENED"]

GROUND: list[Probe] = []
probe = registrar(GROUND)
LISTENED: list[str] = []
"""The streams these probes read: the session subscribes to them from its start, so that a
probe finds what came (or that nothing did) without waiting for the next update."""

_LAT, _LON, _ALT = DEFAULT_HOME
_M_PER_DEG_LAT = 111_320.0
_BRIEF_S = 3.0  # how long a probe waits for a stream that PX4 sends at 1 Hz or more


def _at_home(lat: float, lon: float, tol_m: float = 0.5) -> bool:
    north = (lat - _LAT) * _M_PER_DEG_LAT
    east = (lon - _LON) * _M_PER_DEG_LAT * math.cos(math.radians(_LAT))
    return math.hypot(north, east) < tol_m


# -- Core (the System) --------------------------------------------------------------------

@probe("Core", "is_connected()", "True", does="HEARTBEAT at 1 Hz")
async def core_connected(s) -> str:
    return str(await s.drone.is_connected())


@probe("Core", "get_system_id()", "1", does="system 1 (PX4's MAV_SYS_ID; `--instance N`: N + 1)")
async def core_system_id(s) -> str:
    return str(await s.drone.get_system_id())


@probe("Core", "autopilot_type()", "PX4", does="HEARTBEAT's MAV_AUTOPILOT_PX4")
async def core_autopilot(s) -> str:
    return (await s.drone.autopilot_type()).name


@probe("Core", "vehicle_type()", "MULTICOPTER", does="HEARTBEAT's MAV_TYPE_HEXAROTOR")
async def core_vehicle(s) -> str:
    return (await s.drone.vehicle_type()).name


# -- Info ----------------------------------------------------------------------------------

async def _info(call) -> str:
    """Info's getters answer INFORMATION_NOT_RECEIVED_YET until what they read came."""
    async def received() -> bool:
        return await answer(call()) != "INFORMATION_NOT_RECEIVED_YET"

    await until("AUTOPILOT_VERSION", 10.0, received)
    return await answer(call())


@probe("Info", "get_version()", does="AUTOPILOT_VERSION on request: hexlink's own version, release")
async def info_version(s) -> str:
    result = await _info(s.info.get_version)
    version = await s.info.get_version()
    got = f"{version.flight_sw_major}.{version.flight_sw_minor}.{version.flight_sw_patch}"
    assert __version__.startswith(got), (got, __version__)
    return result


@probe("Info", "get_identification()", does="legacy_uid = the system id")
async def info_identification(s) -> str:
    result = await _info(s.info.get_identification)
    assert (await s.info.get_identification()).legacy_uid == 1
    return result


@probe("Info", "get_product()", does="vendor and product 0, \"undefined\" (PX4 SITL's too)")
async def info_product(s) -> str:
    result = await _info(s.info.get_product)
    product = await s.info.get_product()
    assert (product.vendor_id, product.product_id) == (0, 0)
    return result


def _heard(name: str):
    """A probe body: whether the stream ``name`` said anything since the session began,
    after at least _BRIEF_S of listening."""
    LISTENED.append(name)

    async def run(s) -> str:
        await s.listened(_BRIEF_S)
        return "arrives" if s.heard[name] else "nothing"

    return run


probe("Info", "subscribe_flight_information()", "nothing", does="REQUEST_FLIGHT_INFORMATION is UNSUPPORTED",
      px4="FlightInfo: FLIGHT_INFORMATION on request (boot time, flight UUID)")(
          _heard("info.subscribe_flight_information"))


# -- Param -----------------------------------------------------------------------------------

@probe("Param", "get_param_float('MIS_TAKEOFF_ALT')", "5.0", does="PX4's name, REAL32; PX4's default is 2.5")
async def param_get_float(s) -> str:
    return f"{await s.param.get_param_float('MIS_TAKEOFF_ALT'):.1f}"


@probe("Param", "set_param_float('NAV_ACC_RAD', 1.5)", does="read back 1.5, then the default restored")
async def param_set_float(s) -> str:
    before = await s.param.get_param_float("NAV_ACC_RAD")
    result = await answer(s.param.set_param_float("NAV_ACC_RAD", 1.5))
    assert await s.param.get_param_float("NAV_ACC_RAD") == 1.5
    await s.param.set_param_float("NAV_ACC_RAD", before)
    return result


@probe("Param", "get_param_int('NAV_DLL_ACT')", "WRONG_TYPE",
       does="every hexlink parameter is REAL32 (docs/mavlink.md, Parameters)",
       px4="SUCCESS: PX4's whole-number parameters are INT32")
async def param_get_int(s) -> str:
    return await answer(s.param.get_param_int("NAV_DLL_ACT"))


@probe("Param", "set_param_int('NAV_DLL_ACT', 0)", "WRONG_TYPE", does="nothing changed",
       px4="SUCCESS")
async def param_set_int(s) -> str:
    return await answer(s.param.set_param_int("NAV_DLL_ACT", 0))


@probe("Param", "get_all_params()", does="every parameter as a FloatParam (no IntParam); "
       "the airframe's gains and the vehicle settings",
       timeout_s=30.0)
async def param_all(s) -> str:
    result = await answer(s.param.get_all_params())
    params = await s.param.get_all_params()
    names = {p.name for p in params.float_params}
    assert not params.int_params and {"MIS_TAKEOFF_ALT", "NAV_DLL_ACT", "SYS_FAILURE_EN"} <= names, names
    return result


# -- Telemetry on the ground -------------------------------------------------------------------

def _stream(name: str, check=lambda _v: True, timeout_s: float = _BRIEF_S):
    """A probe body: an update of ``subscribe_<name>()`` that passes ``check`` arrived, within
    ``timeout_s`` of the session's start."""
    LISTENED.append(f"telemetry.subscribe_{name}")

    async def run(s) -> str:
        await s.heard_one(f"telemetry.subscribe_{name}", timeout_s, check)
        return "arrives"

    return run


def _telemetry(name: str, does: str, check=lambda _v: True, timeout_s: float = _BRIEF_S, **fields) -> None:
    probe("Telemetry", f"{name}()", "arrives", does=does, **fields)(_stream(name, check, timeout_s))


_telemetry("position", "GLOBAL_POSITION_INT at 5 Hz: at home, 0 m relative",
           lambda p: _at_home(p.latitude_deg, p.longitude_deg) and abs(p.relative_altitude_m) < 0.2)
_telemetry("home", "HOME_POSITION at 0.5 Hz: PX4's SITL home", lambda p: _at_home(p.latitude_deg, p.longitude_deg, 0.01)
           and abs(p.absolute_altitude_m - _ALT) < 0.01)
_telemetry("attitude_euler", "ATTITUDE at 10 Hz: level", lambda a: abs(a.roll_deg) < 1 and abs(a.pitch_deg) < 1)
_telemetry("attitude_quaternion", "ATTITUDE_QUATERNION at 10 Hz: unit norm",
           lambda q: abs(math.hypot(q.w, q.x, q.y, q.z) - 1.0) < 1e-4)
_telemetry("heading", "GLOBAL_POSITION_INT's heading", lambda h: 0.0 <= h.heading_deg <= 360.0)
_telemetry("velocity_ned", "GLOBAL_POSITION_INT's velocity: still",
           lambda v: math.hypot(v.north_m_s, v.east_m_s, v.down_m_s) < 0.05)
_telemetry("position_velocity_ned", "LOCAL_POSITION_NED at 5 Hz: at the origin",
           lambda pv: math.hypot(pv.position.north_m, pv.position.east_m) < 0.1)
_telemetry("battery", "BATTERY_STATUS at 0.5 Hz: the plant's 6S pack, full",
           lambda b: 24.0 < b.voltage_v < 25.3 and b.remaining_percent > 99.0)
_telemetry("altitude", "ALTITUDE at 1 Hz: AMSL and relative", lambda a: abs(a.altitude_amsl_m - _ALT) < 0.2)
_telemetry("fixedwing_metrics", "VFR_HUD at 4 Hz (a multicopter sends it too)", lambda m: m.groundspeed_m_s < 0.05)
_telemetry("actuator_output_status", "ACTUATOR_OUTPUT_STATUS at 10 Hz: six outputs, normalised",
           lambda a: a.active == 0b111111)
_telemetry("vtol_state", "EXTENDED_SYS_STATE: UNDEFINED (not a VTOL)", lambda v: v.name == "UNDEFINED")
_telemetry("landed_state", "EXTENDED_SYS_STATE: ON_GROUND", lambda v: v.name == "ON_GROUND")
_telemetry("in_air", "EXTENDED_SYS_STATE: False", lambda v: v is False)
_telemetry("armed", "HEARTBEAT's SAFETY_ARMED: False", lambda v: v is False)
_telemetry("flight_mode", "HEARTBEAT: HOLD (AUTO.LOITER), the boot mode", lambda v: v.name == "HOLD")


LISTENED.append("telemetry.subscribe_health")


@probe("Telemetry", "health()", "arrives", does="SYS_STATUS: every flag true once the state is valid")
async def telemetry_health(s) -> str:
    health = await s.heard_one("telemetry.subscribe_health", 15.0, lambda h: h.is_armable)
    flags = ("is_gyrometer_calibration_ok", "is_accelerometer_calibration_ok", "is_magnetometer_calibration_ok",
             "is_local_position_ok", "is_global_position_ok", "is_home_position_ok", "is_armable")
    assert all(getattr(health, f) for f in flags), [f for f in flags if not getattr(health, f)]
    return "arrives"


_telemetry("health_all_ok", "True", lambda ok: ok is True, timeout_s=15.0)


@probe("Telemetry", "rc_status()", "never available",
       does="no RC receiver in SYS_STATUS (PX4 SITL without a joystick says the same)")
async def telemetry_rc(s) -> str:
    rc = await s.telemetry.rc_status()
    return "available" if rc.was_available_once or rc.is_available else "never available"


probe("Telemetry", "gps_info()", "nothing", does="no GPS_RAW_INT with the truth state (`--state estimate` sends it)",
      px4="GpsInfo: FIX_3D, 10 satellites (GPS_RAW_INT at 1 Hz)")(_heard("telemetry.subscribe_gps_info"))
probe("Telemetry", "raw_gps()", "nothing", does="the same GPS_RAW_INT",
      px4="RawGps at 1 Hz")(_heard("telemetry.subscribe_raw_gps"))
probe("Telemetry", "unix_epoch_time()", "nothing", does="no SYSTEM_TIME",
      px4="SYSTEM_TIME at 1 Hz")(_heard("telemetry.subscribe_unix_epoch_time"))


@probe("Info", "get_speed_factor()", does="ATTITUDE's time_boot_ms (sim time) against MAVSDK's clock: "
       "the pair's real-time factor, at most the pacing's 10")
async def info_speed_factor(s) -> str:
    async def measured() -> bool:  # MAVSDK answers NaN until its measurements fill in
        return await answer(s.info.get_speed_factor()) == "SUCCESS" and math.isfinite(
            await s.info.get_speed_factor())

    await until("a finite speed factor", 10.0, measured)
    factor = await s.info.get_speed_factor()
    assert 0.0 < factor < 1.1 * float(PACING[-1]), factor  # lockstep: as fast as the machine allows
    return "SUCCESS"


@probe("Telemetry", "set_rate_position(2.0)", does="SET_MESSAGE_INTERVAL for GLOBAL_POSITION_INT; "
       "5 Hz restored after")
async def telemetry_rate_position(s) -> str:
    result = await answer(s.telemetry.set_rate_position(2.0))
    await s.telemetry.set_rate_position(5.0)
    return result


@probe("Telemetry", "set_rate_battery(1.0)", does="BATTERY_STATUS's interval")
async def telemetry_rate_battery(s) -> str:
    return await answer(s.telemetry.set_rate_battery(1.0))


@probe("Telemetry", "set_rate_odometry(10.0)", "COMMAND_DENIED", does="ODOMETRY is not a stream of the GCS link",
       px4="SUCCESS, then ODOMETRY at 10 Hz")
async def telemetry_rate_odometry(s) -> str:
    return await answer(s.telemetry.set_rate_odometry(10.0))


@probe("Telemetry", "set_rate_imu(10.0)", "COMMAND_DENIED",
       does="HIGHRES_IMU is a stream only with the navigation filter (`--state estimate`)",
       px4="SUCCESS, then HIGHRES_IMU at 10 Hz")
async def telemetry_rate_imu(s) -> str:
    return await answer(s.telemetry.set_rate_imu(10.0))


@probe("Telemetry", "get_gps_global_origin()", does="GPS_GLOBAL_ORIGIN on request: home, the local origin "
       "(PX4 SITL's EKF origin is there too)")
async def telemetry_origin(s) -> str:
    result = await answer(s.telemetry.get_gps_global_origin())
    origin = await s.telemetry.get_gps_global_origin()
    assert _at_home(origin.latitude_deg, origin.longitude_deg, 0.01) and abs(origin.altitude_m - _ALT) < 0.01
    return result


# -- Calibration -----------------------------------------------------------------------------

async def _calibrate(run) -> str:
    """Follow a calibration's progress stream to its end; its answer and the last progress."""
    progress = 0.0
    try:
        async for _result, step in run():
            if step.has_progress:
                progress = step.progress
    except Exception as exc:  # noqa: BLE001 - CalibrationError carries .result
        return getattr(exc.result, "name", str(exc))  # type: ignore[attr-defined]
    assert progress == 1.0, progress
    return "SUCCESS"


@probe("Calibration", "calibrate_gyro()", does="PREFLIGHT_CALIBRATION: 2 s still, `[cal]` progress to 100 %")
async def calibration_gyro(s) -> str:
    return await _calibrate(s.calibration.calibrate_gyro)


@probe("Calibration", "calibrate_accelerometer()", does="flown as the quick level one, and said so",
       px4="waits for the vehicle on each of its six sides, which a SITL vehicle at rest never is: "
       "no SUCCESS")
async def calibration_accel(s) -> str:
    return await _calibrate(s.calibration.calibrate_accelerometer)


@probe("Calibration", "calibrate_magnetometer()", "UNSUPPORTED", does="no magnetometer calibration",
       px4="waits for the vehicle to be turned about each axis, which a SITL vehicle at rest never is: "
       "no SUCCESS")
async def calibration_mag(s) -> str:
    return await _calibrate(s.calibration.calibrate_magnetometer)


@probe("Calibration", "calibrate_level_horizon()", does="2 s level, progress to 100 %")
async def calibration_level(s) -> str:
    return await _calibrate(s.calibration.calibrate_level_horizon)


@probe("Telemetry", "status_text()", "arrives", does="STATUSTEXT: the calibrations' `[cal] calibration done`")
async def telemetry_status_text(s) -> str:
    assert any(t.startswith("[cal] calibration done") for t in s.texts), s.texts[-5:]
    return "arrives"


# -- Failure ---------------------------------------------------------------------------------

def _failure(unit: str, kind: str, instance: int):
    async def run(s) -> str:
        from mavsdk.plugins.failure.failure import FailureType, FailureUnit

        return await answer(s.failure.inject(FailureUnit[unit], FailureType[kind], instance))

    return run


probe("Failure", "inject(SYSTEM_MOTOR, OFF, 6)", does="rotor 6 stops, with SYS_FAILURE_EN = 1 (hexlink's default; "
      "PX4's is 0, for which MAVSDK answers DISABLED on both)")(_failure("SYSTEM_MOTOR", "OFF", 6))
probe("Failure", "inject(SYSTEM_MOTOR, OK, 6)", does="rotor 6 restored",
      case="restore")(_failure("SYSTEM_MOTOR", "OK", 6))
probe("Failure", "inject(SENSOR_GPS, OFF, 0)", "UNSUPPORTED", does="hexlink fails rotors only", case="gps",
      px4="SUCCESS: the simulated GPS stops (SYS_FAILURE_EN = 1)")(_failure("SENSOR_GPS", "OFF", 0))


# -- Geofence --------------------------------------------------------------------------------

def _square(half_m: float):
    from mavsdk.plugins.geofence.geofence import FenceType, GeofenceData, Point, Polygon

    dlat = half_m / _M_PER_DEG_LAT
    dlon = dlat / math.cos(math.radians(_LAT))
    corners = [Point(_LAT - dlat, _LON - dlon), Point(_LAT + dlat, _LON - dlon),
               Point(_LAT + dlat, _LON + dlon), Point(_LAT - dlat, _LON + dlon)]
    return GeofenceData([Polygon(corners, FenceType.INCLUSION)], [])


@probe("Geofence", "upload_geofence(an inclusion square)", does="mission type FENCE, 100 m about home")
async def geofence_upload(s) -> str:
    return await answer(s.geofence.upload_geofence(_square(100.0)))


@probe("Geofence", "download_geofence()", does="the square's four corners back")
async def geofence_download(s) -> str:
    result = await answer(s.geofence.download_geofence())
    data = await s.geofence.download_geofence()
    assert len(data.polygons) == 1 and len(data.polygons[0].points) == 4, data
    return result


@probe("Geofence", "clear_geofence()", does="MISSION_CLEAR_ALL (FENCE): the fence is gone")
async def geofence_clear(s) -> str:
    result = await answer(s.geofence.clear_geofence())
    assert not (await s.geofence.download_geofence()).polygons
    return result


# -- Action and Offboard on the ground ---------------------------------------------------------

@probe("Action", "set_takeoff_altitude(3.0)", does="MIS_TAKEOFF_ALT")
async def action_set_takeoff_alt(s) -> str:
    return await answer(s.action.set_takeoff_altitude(TAKEOFF_M))


@probe("Action", "get_takeoff_altitude()", "3.0")
async def action_get_takeoff_alt(s) -> str:
    return f"{await s.action.get_takeoff_altitude():.1f}"


@probe("Action", "set_return_to_launch_altitude(4.0)", does="RTL_RETURN_ALT")
async def action_set_rtl_alt(s) -> str:
    return await answer(s.action.set_return_to_launch_altitude(4.0))


@probe("Action", "get_return_to_launch_altitude()", "4.0")
async def action_get_rtl_alt(s) -> str:
    return f"{await s.action.get_return_to_launch_altitude():.1f}"


@probe("Action", "transition_to_fixedwing()", "NO_VTOL_TRANSITION_SUPPORT", refused=True,
       does="EXTENDED_SYS_STATE's vtol_state UNDEFINED: MAVSDK refuses it itself")
async def action_to_fixedwing(s) -> str:
    return await answer(s.action.transition_to_fixedwing())


@probe("Action", "transition_to_multicopter()", "NO_VTOL_TRANSITION_SUPPORT", refused=True)
async def action_to_multicopter(s) -> str:
    return await answer(s.action.transition_to_multicopter())


@probe("Action", "arm()", does="armed, idle in HOLD", case="ground", timeout_s=25.0)
async def action_arm_ground(s) -> str:
    from sitl_helpers import arm_when_ready

    await arm_when_ready(s.action)
    await until("armed", 5.0, s.telemetry.armed)
    return "SUCCESS"


@probe("Action", "disarm()", does="disarmed on the ground")
async def action_disarm(s) -> str:
    result = await answer(s.action.disarm())

    async def disarmed() -> bool:
        return not await s.telemetry.armed()

    await until("disarmed", 5.0, disarmed)
    return result


@probe("Action", "arm_force()", does="MAVSDK 4.1 sends COMPONENT_ARM_DISARM param1 0 with 21196, a forced "
       "disarm: accepted, and the vehicle stays disarmed (on PX4 too)")
async def action_arm_force(s) -> str:
    result = await answer(s.action.arm_force())
    assert await first(s.telemetry.subscribe_armed(), 3.0, "armed") is False
    return result


@probe("Action", "kill()", does="armed first; then a forced disarm at once (PX4's kill, in the air too)",
       timeout_s=25.0)
async def action_kill(s) -> str:
    from sitl_helpers import arm_when_ready

    await arm_when_ready(s.action)
    await until("armed", 5.0, s.telemetry.armed)
    result = await answer(s.action.kill())

    async def disarmed() -> bool:
        return not await s.telemetry.armed()

    await until("disarmed", 5.0, disarmed)
    return result


@probe("Offboard", "start()", "NO_SETPOINT_SET", refused=True, case="no-setpoint",
       does="MAVSDK refuses it itself: a setpoint must come first")
async def offboard_start_bare(s) -> str:
    return await answer(s.offboard.start())


@probe("Offboard", "is_active()", "False", case="ground")
async def offboard_inactive(s) -> str:
    return str(await s.offboard.is_active())


@probe("Offboard", "set_attitude(level, 50 % thrust); start()", "COMMAND_DENIED",
       does="the planar hex ignores SET_ATTITUDE_TARGET and says so (its laws choose the attitude; "
       "the omni-hex flies it): no stream, no OFFBOARD",
       px4="SUCCESS: OFFBOARD, the attitude and thrust flown")
async def offboard_attitude(s) -> str:
    from mavsdk.plugins.offboard.offboard import Attitude

    start = len(s.texts)
    await s.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.5))
    await s.text_since(start, "SET_ATTITUDE_TARGET", 5.0)
    result = await answer(s.offboard.start())
    await answer(s.offboard.stop())  # ends MAVSDK's own stream of the attitude target
    return result
