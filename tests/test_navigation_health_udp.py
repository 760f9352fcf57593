"""The vehicle's navigation health as a real ground station sees it: a pymavlink peer over
UDP on 127.0.0.1 (tests/udp_vehicle_server.py), the vehicle told a synthetic
NavigationReport after every observed state. Waits are on conditions with deadlines."""

from __future__ import annotations

import itertools
import time

import pytest
from navigation_reports import ALIGNED, UNALIGNED, failed, report, status
from sitl_helpers import wait_until
from udp_vehicle_server import UdpVehicleServer, state_at

from hexlink import navigation_telemetry as navtm
from hexlink.vehicle import Mode, Vehicle, custom_mode_of

mavutil = pytest.importorskip("pymavlink.mavutil")
m = mavutil.mavlink

NOT_ALIGNED = "attitude not yet aligned: keep the vehicle still and level for 1 s"
NAV_BITS = (m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL | m.MAV_SYS_STATUS_SENSOR_3D_MAG
            | m.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | m.MAV_SYS_STATUS_SENSOR_GPS | m.MAV_SYS_STATUS_AHRS)
ESTIMATE_BITS = m.MAV_SYS_STATUS_SENSOR_GPS | m.MAV_SYS_STATUS_AHRS | m.MAV_SYS_STATUS_PREARM_CHECK


class NavigatedVehicle:
    """A vehicle whose every observed control step is followed by ``make(now_s)``'s report,
    as the companion's estimate mode does. A wrapper, not a subclass: the compiled build's
    :class:`Vehicle` is a native class, which an interpreted class cannot extend."""

    def __init__(self, kind: str) -> None:
        object.__setattr__(self, "vehicle", Vehicle(kind))
        object.__setattr__(self, "make", lambda t: report(t, status(UNALIGNED), (NOT_ALIGNED,)))

    def observe(self, state, thrusts_n, progress, now_s):
        out = self.vehicle.observe(state, thrusts_n, progress, now_s)
        return out + self.vehicle.on_navigation(self.make(now_s), now_s)

    def __getattr__(self, name):
        return getattr(self.vehicle, name)

    def __setattr__(self, name, value) -> None:
        if name == "make":
            object.__setattr__(self, name, value)
        else:
            setattr(self.vehicle, name, value)


class Gcs:
    """pymavlink's ``udpout`` connection (255/190), a HEARTBEAT every 0.5 s while it reads."""

    def __init__(self, to: str) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:{to}", source_system=255, source_component=190,
                                               dialect="common")
        self.seen: list = []
        self._next_heartbeat = 0.0

    def receive(self, predicate, timeout_s: float, what: str):
        found: list = []

        def one() -> bool:
            if time.monotonic() >= self._next_heartbeat:
                self._next_heartbeat = time.monotonic() + 0.5
                self.conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            while msg is not None:
                self.seen.append(msg)
                if predicate(msg):
                    found.append(msg)
                    return True
                msg = self.conn.recv_match(blocking=False)
            return False

        wait_until(one, timeout_s, what, poll_s=0.0)
        return found[0]

    def of(self, kind: str, timeout_s: float = 5.0, where=lambda msg: True):
        return self.receive(lambda msg: msg.get_type() == kind and where(msg), timeout_s, kind)

    def several(self, kind: str, count: int, timeout_s: float) -> list:
        got: list = []
        self.receive(lambda msg: msg.get_type() == kind and got.append(msg) is None and len(got) >= count,
                     timeout_s, f"{count} {kind}")
        return got

    def command(self, command: int, *params: float) -> int:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(1, 1, command, 0, *p)
        return self.of("COMMAND_ACK", where=lambda msg: msg.command == command).result

    def sentence(self, predicate, timeout_s: float = 5.0) -> str:
        """The first STATUSTEXT (chunks joined) for which ``predicate`` holds."""
        chunks: dict[int, list[str]] = {}
        done: list[str] = []

        def whole(msg) -> bool:
            if msg.get_type() != "STATUSTEXT":
                return False
            if msg.id == 0:
                text = msg.text
            else:
                chunks.setdefault(msg.id, []).append(msg.text)
                if len(msg.text) == 50:
                    return False
                text = "".join(chunks.pop(msg.id))
            if predicate(text):
                done.append(text)
                return True
            return False

        self.receive(whole, timeout_s, "a STATUSTEXT")
        return done[0]


@pytest.fixture
def served():
    vehicle = NavigatedVehicle("planar-hex")
    with UdpVehicleServer(vehicle) as server:
        gcs = Gcs(server.to)
        try:
            yield server, gcs
        finally:
            gcs.conn.close()


def _set(server, make) -> None:
    with server.lock:
        server.vehicle.make = make


def test_a_ground_station_sees_the_filter_align_then_may_arm(served):
    server, gcs = served
    before = gcs.of("SYS_STATUS", where=lambda msg: msg.onboard_control_sensors_present & NAV_BITS == NAV_BITS)
    assert before.onboard_control_sensors_health & NAV_BITS & ~ESTIMATE_BITS == NAV_BITS & ~ESTIMATE_BITS
    assert not before.onboard_control_sensors_health & ESTIMATE_BITS
    assert gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1) == m.MAV_RESULT_TEMPORARILY_REJECTED
    assert gcs.sentence(lambda text: text.startswith("Preflight")) == f"Preflight Fail: {NOT_ALIGNED}"
    _set(server, lambda t: report(t))
    after = gcs.of("SYS_STATUS", where=lambda msg: msg.onboard_control_sensors_health & ESTIMATE_BITS)
    assert after.onboard_control_sensors_health & (NAV_BITS | ESTIMATE_BITS) == NAV_BITS | ESTIMATE_BITS
    assert gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1) == m.MAV_RESULT_ACCEPTED


def test_estimator_status_gps_raw_int_and_highres_imu_fields_and_rates(served):
    server, gcs = served
    _set(server, lambda t: report(t))
    est = gcs.of("ESTIMATOR_STATUS", where=lambda msg: msg.flags == ALIGNED)
    assert (round(est.vel_ratio, 6), round(est.pos_horiz_ratio, 6), round(est.mag_ratio, 6)) == (0.11, 0.22, 0.05)
    assert (round(est.pos_horiz_accuracy, 6), round(est.pos_vert_accuracy, 6)) == (0.6, 0.9)
    gps = gcs.of("GPS_RAW_INT")
    assert (gps.fix_type, gps.lat, gps.lon, gps.alt, gps.eph, gps.epv, gps.vel, gps.satellites_visible) == (
        3, 473977421, 85455942, 490250, 80, 120, 500, 14)
    for msg_id, interval_s in ((navtm.MSG_HIGHRES_IMU, 0.1), (navtm.MSG_GPS_RAW_INT, 0.2),
                               (navtm.MSG_ESTIMATOR_STATUS, 0.25)):
        assert gcs.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_s * 1e6) == m.MAV_RESULT_ACCEPTED
        kind = {navtm.MSG_HIGHRES_IMU: "HIGHRES_IMU", navtm.MSG_GPS_RAW_INT: "GPS_RAW_INT",
                navtm.MSG_ESTIMATOR_STATUS: "ESTIMATOR_STATUS"}[msg_id]
        gcs.of(kind)  # the new rate has begun
        got = gcs.several(kind, 6, 10.0)
        # The vehicle's own clock (time_usec) spaces them, whatever the socket did.
        gaps = [(b.time_usec - a.time_usec) * 1e-6 for a, b in itertools.pairwise(got)]
        assert abs(sum(gaps) / len(gaps) - interval_s) < 0.02, (kind, gaps)
    imu = gcs.of("HIGHRES_IMU")
    assert (round(imu.xacc, 5), round(imu.zacc, 5), round(imu.zgyro, 5)) == (0.1, -9.81, 0.03)
    assert (round(imu.abs_pressure, 3), round(imu.pressure_alt, 3)) == (955.3, 488.5)
    assert imu.fields_updated & 0b11_1111 == 0b11_1111


def test_a_failure_verdict_in_flight_lands_and_says_why(served):
    server, gcs = served
    _set(server, lambda t: report(t))
    gcs.of("SYS_STATUS", where=lambda msg: msg.onboard_control_sensors_health & m.MAV_SYS_STATUS_PREARM_CHECK)
    assert gcs.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1) == m.MAV_RESULT_ACCEPTED
    nan = float("nan")
    assert gcs.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan) == m.MAV_RESULT_ACCEPTED
    with server.lock:
        server.state = state_at((0.0, 0.0, -5.0))
    gcs.of("EXTENDED_SYS_STATE", where=lambda msg: msg.landed_state != m.MAV_LANDED_STATE_ON_GROUND)
    _set(server, lambda t: report(t, failed()))
    said = gcs.sentence(lambda text: text.startswith("Navigation failure"))
    assert said == "Navigation failure: no GPS fused for 5.1 s, longer than the dead-reckoning limit of 5 s, landing"
    beat = gcs.of("HEARTBEAT", where=lambda msg: msg.get_srcSystem() == 1 and msg.custom_mode == custom_mode_of(Mode.LAND))
    assert beat.system_status == m.MAV_STATE_CRITICAL
    assert beat.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED


def test_mavsdks_health_follows_the_filter():
    """MAVSDK's telemetry.health(): global position and armable wait for the filter
    (SYS_STATUS's GPS and PREARM bits), the sensors' calibration flags do not. (Its local
    position is OK on any LOCAL_POSITION_NED, as with PX4, which sends it before EKF2 has a
    position, and then follows the GPS bit at each SYS_STATUS: not a figure to test.)"""
    pytest.importorskip("mavsdk", reason="MAVSDK (pip install mavsdk>=4) is not installed")
    import asyncio

    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async def health_when(telemetry, condition, what: str, timeout_s: float = 15.0):
        deadline = time.monotonic() + timeout_s
        while True:
            health = await telemetry.health()
            if condition(health):
                return health
            assert time.monotonic() < deadline, f"timed out waiting for MAVSDK's health: {what}"
            await asyncio.sleep(0.05)

    async def session(server) -> None:
        async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as sdk:
            await sdk.add_any_connection(f"udpout://127.0.0.1:{server.address[1]}")
            drone = await sdk.first_autopilot(timeout_s=10.0)
            assert drone is not None, "MAVSDK found no autopilot"
            telemetry = TelemetryAsync(drone)
            health = await health_when(telemetry, lambda h: h.is_gyrometer_calibration_ok, "a SYS_STATUS")
            assert health.is_accelerometer_calibration_ok and health.is_magnetometer_calibration_ok
            assert not (health.is_global_position_ok or health.is_armable)
            _set(server, lambda t: report(t))
            await health_when(telemetry, lambda h: h.is_global_position_ok, "global position")
            await health_when(telemetry, lambda h: h.is_armable and h.is_home_position_ok, "armable")
            _set(server, lambda t: report(t, status(ALIGNED & ~m.ESTIMATOR_POS_HORIZ_ABS), gps=None))
            await health_when(telemetry, lambda h: not h.is_global_position_ok, "global position lost")

    vehicle = NavigatedVehicle("planar-hex")
    with UdpVehicleServer(vehicle) as server:
        asyncio.run(asyncio.wait_for(session(server), 60.0))
