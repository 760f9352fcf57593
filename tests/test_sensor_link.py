"""HIL_SENSOR and HIL_GPS (hexlink.sensor_link) against a real pymavlink MAVLink object, both
ways: pymavlink's parser decodes what we pack, our readers read what pymavlink packs, with
float32's rounding; random fields (NaN and inf included) never make a reader raise, and a
message with a bad flagged value is counted and dropped.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as apm

from hexlink.atmosphere import pressure_altitude_m, pressure_hpa, temperature_c
from hexlink.measurements import BaroSample, GpsFix, ImuSample, MagSample
from hexlink.sensor_link import (
    BARO_FIELDS,
    HIL_GPS_LAYOUT,
    HIL_SENSOR_LAYOUT,
    IMU_FIELDS,
    MAG_FIELDS,
    SensorDrops,
    hil_gps_values,
    hil_sensor_values,
    pack_hil_gps,
    pack_hil_sensor,
    read_hil_gps,
    read_hil_sensor,
)

IMU = ImuSample(12.004, (0.123456789, -0.2, -9.80665), (0.01, -0.0201, 1.5e-7))
MAG = MagSample(12.004, (0.2152099, 0.0128612, 0.4324144))
BARO = BaroSample(12.004, 497.123456, pressure_hpa(497.123456))
FIX = GpsFix(11.884, 47.3977421234, 8.5455947654, 498.1234, (1.234, -0.567, -0.891), 1.24, 1.86, 3, 12)


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def decoded(data: bytes):
    """pymavlink's own parser on our bytes: one message, checksum checked."""
    mav = apm.MAVLink(None)
    msgs = mav.parse_buffer(bytearray(data))
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


def sender(system: int = 1, component: int = 1) -> apm.MAVLink:
    return apm.MAVLink(None, srcSystem=system, srcComponent=component)


def test_hil_sensor_decodes_in_pymavlink():
    mav = sender(1, 25)
    msg = decoded(pack_hil_sensor(mav, IMU, MAG, BARO))
    assert msg.get_type() == "HIL_SENSOR" and msg.get_srcComponent() == 25 and mav.seq == 1
    assert msg.time_usec == 12_004_000
    assert (msg.xacc, msg.yacc, msg.zacc) == tuple(map(f32, IMU.accel_mps2))
    assert (msg.xgyro, msg.ygyro, msg.zgyro) == tuple(map(f32, IMU.gyro_radps))
    assert (msg.xmag, msg.ymag, msg.zmag) == tuple(map(f32, MAG.field_gauss))
    assert msg.abs_pressure == f32(BARO.pressure_hpa) and msg.pressure_alt == f32(BARO.pressure_altitude_m)
    assert msg.temperature == f32(temperature_c(BARO.pressure_altitude_m))
    assert msg.fields_updated == IMU_FIELDS | MAG_FIELDS | BARO_FIELDS == 0x1BFF
    assert msg.diff_pressure == 0.0 and msg.id == 0


def test_a_step_without_mag_or_baro_flags_only_the_imu():
    msg = decoded(pack_hil_sensor(sender(), IMU))
    assert msg.fields_updated == IMU_FIELDS
    imu, mag, baro = read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(msg.get_msgbuf()))
    assert mag is None and baro is None and imu.accel_mps2 == tuple(map(f32, IMU.accel_mps2))


def test_our_reader_reads_what_pymavlink_packs():
    mav = sender()
    msg = mav.hil_sensor_encode(5_000_000, 0.5, -0.25, -9.8, 0.1, 0.2, -0.3, 0.21, 0.01, 0.43, 955.64, 0.0,
                                491.0, 11.8, IMU_FIELDS | MAG_FIELDS | BARO_FIELDS, 0)
    fields = HIL_SENSOR_LAYOUT.unpack(bytes(msg.pack(mav)))
    imu, mag, baro = read_hil_sensor(fields)
    assert imu == ImuSample(5.0, (0.5, -0.25, f32(-9.8)), (f32(0.1), f32(0.2), f32(-0.3)))
    assert mag == MagSample(5.0, (f32(0.21), f32(0.01), f32(0.43)))
    assert baro == BaroSample(5.0, 491.0, f32(955.64))


def test_round_trip_within_float32():
    fields = HIL_SENSOR_LAYOUT.unpack(pack_hil_sensor(sender(), IMU, MAG, BARO))
    imu, mag, baro = read_hil_sensor(fields)
    assert imu.time_s == IMU.time_s
    assert imu.accel_mps2 == tuple(map(f32, IMU.accel_mps2)) and imu.gyro_radps == tuple(map(f32, IMU.gyro_radps))
    assert mag.field_gauss == tuple(map(f32, MAG.field_gauss))
    assert baro.pressure_altitude_m == f32(BARO.pressure_altitude_m)
    assert baro.pressure_altitude_m == pytest.approx(BARO.pressure_altitude_m, abs=1e-4)  # float32 at 500 m


def test_a_baro_with_one_of_its_two_numbers_gets_the_other():
    values = list(hil_sensor_values(IMU, None, BARO))
    values[14] = IMU_FIELDS | apm.HIL_SENSOR_UPDATED_ABS_PRESSURE
    _, _, baro = read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(HIL_SENSOR_LAYOUT.pack(0, 1, 1, *values)))
    assert baro.pressure_altitude_m == pytest.approx(pressure_altitude_m(f32(BARO.pressure_hpa)), abs=1e-9)
    assert baro.pressure_altitude_m == pytest.approx(BARO.pressure_altitude_m, abs=0.01)
    values[14] = IMU_FIELDS | apm.HIL_SENSOR_UPDATED_PRESSURE_ALT
    _, _, baro = read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(HIL_SENSOR_LAYOUT.pack(0, 1, 1, *values)))
    assert baro.pressure_hpa == pytest.approx(BARO.pressure_hpa, abs=1e-3)


def test_hil_gps_decodes_in_pymavlink_and_reads_back():
    mav = sender(1, 25)
    msg = decoded(pack_hil_gps(mav, FIX))
    assert msg.get_type() == "HIL_GPS"
    assert msg.time_usec == 11_884_000  # the time of validity
    assert (msg.lat, msg.lon, msg.alt) == (473977421, 85455948, 498123)
    assert (msg.eph, msg.epv) == (124, 186)
    assert (msg.vn, msg.ve, msg.vd) == (123, -57, -89)
    assert msg.vel == round(math.hypot(1.234, -0.567) * 100)
    assert msg.cog == round(math.degrees(math.atan2(-0.567, 1.234)) * 100) % 36000
    assert (msg.fix_type, msg.satellites_visible, msg.id, msg.yaw) == (3, 12, 0, 0)
    back = read_hil_gps(HIL_GPS_LAYOUT.unpack(msg.get_msgbuf()))
    assert back == GpsFix(11.884, 47.3977421, 8.5455948, 498.123, (1.23, -0.57, -0.89), 1.24, 1.86, 3, 12)


def test_our_gps_reader_reads_what_pymavlink_packs():
    mav = sender()
    msg = mav.hil_gps_encode(7_000_000, 3, 473977420, 85455940, 488000, 150, 250, 100, 60, -80, 5, 0, 14)
    fix = read_hil_gps(HIL_GPS_LAYOUT.unpack(bytes(msg.pack(mav))))
    assert fix == GpsFix(7.0, 47.397742, 8.545594, 488.0, (0.6, -0.8, 0.05), 1.5, 2.5, 3, 14)


def test_bad_sensor_messages_are_counted_and_dropped():
    drops = SensorDrops()
    for index in (1, 4, 8, 10, 12):  # xacc, xgyro, ymag, abs_pressure, pressure_alt
        for bad in (math.nan, math.inf, -math.inf):
            values = list(hil_sensor_values(IMU, MAG, BARO))
            values[index] = bad
            assert read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(HIL_SENSOR_LAYOUT.pack(0, 1, 1, *values)), drops) is None
    assert drops.hil_sensor == 15
    # A NaN in a field that is not flagged is no measurement: the rest is read.
    values = list(hil_sensor_values(IMU))
    values[7] = math.nan
    assert read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(HIL_SENSOR_LAYOUT.pack(0, 1, 1, *values)), drops) is not None
    values = list(hil_sensor_values(IMU, None, BARO))
    values[10] = -5.0
    assert read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(HIL_SENSOR_LAYOUT.pack(0, 1, 1, *values)), drops) is None
    assert drops.hil_sensor == 16


def test_bad_gps_messages_are_counted_and_dropped():
    drops = SensorDrops()
    base = hil_gps_values(FIX)
    for index, bad in ((1, 900_000_001), (2, -1_800_000_001), (4, 0xFFFF), (5, 0xFFFF)):
        values = list(base)
        values[index] = bad
        assert read_hil_gps(HIL_GPS_LAYOUT.unpack(HIL_GPS_LAYOUT.pack(0, 1, 1, *values)), drops) is None
    assert drops.hil_gps == 4
    for field, value in (("latitude_deg", math.nan), ("altitude_m", math.inf), ("eph_m", math.nan)):
        fix = FIX._replace(**{field: value})
        assert read_hil_gps(HIL_GPS_LAYOUT.unpack(pack_hil_gps(sender(), fix)), drops) is None
    fix = FIX._replace(velocity_ned_mps=(math.nan, 0.0, 0.0))
    assert read_hil_gps(HIL_GPS_LAYOUT.unpack(pack_hil_gps(sender(), fix)), drops) is None
    assert drops.hil_gps == 8


def test_values_beyond_the_wire_are_clamped_not_raised():
    imu = ImuSample(1.0, (1e39, -1e300, 0.0), (math.nan, 0.0, 0.0))
    msg = decoded(pack_hil_sensor(sender(), imu))
    assert msg.xacc == math.inf and msg.yacc == -math.inf and math.isnan(msg.xgyro)
    fix = FIX._replace(velocity_ned_mps=(500.0, -500.0, 0.0), eph_m=1e6, satellites=400, fix_type=-1)
    msg = decoded(pack_hil_gps(sender(), fix))
    assert (msg.vn, msg.ve, msg.eph, msg.satellites_visible, msg.fix_type) == (32767, -32768, 0xFFFF, 255, 0)


def test_a_signing_sender_signs():
    mav = sender()
    mav.signing.secret_key = bytes(range(32))
    mav.signing.sign_outgoing = True
    data = pack_hil_sensor(mav, IMU)
    assert data[2] & 0x01  # the signed flag
    receiver = apm.MAVLink(None)
    receiver.signing.secret_key = bytes(range(32))
    msgs = receiver.parse_buffer(bytearray(data))
    assert msgs and msgs[0].get_signed()


floats = st.floats(allow_nan=True, allow_infinity=True, width=32)


@settings(max_examples=300, deadline=None)
@given(values=st.tuples(st.integers(0, 2**64 - 1), *([floats] * 13), st.integers(0, 2**32 - 1),
                        st.integers(0, 255)))
def test_any_hil_sensor_reads_without_raising(values):
    drops = SensorDrops()
    out = read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(HIL_SENSOR_LAYOUT.pack(0, 1, 1, *values)), drops)
    if out is None:
        assert drops.hil_sensor == 1
        return
    for sample in out:
        if sample is None:
            continue
        numbers = [v for v in sample[1:] for v in (v if isinstance(v, tuple) else (v,))]
        assert all(math.isfinite(v) for v in numbers)  # nothing not finite reaches the filter
    flags = values[14]
    assert (out[0] is not None) == (flags & IMU_FIELDS == IMU_FIELDS)
    assert (out[1] is not None) == (flags & MAG_FIELDS == MAG_FIELDS)


@settings(max_examples=300, deadline=None)
@given(values=st.tuples(st.integers(0, 2**64 - 1), st.integers(-2**31, 2**31 - 1), st.integers(-2**31, 2**31 - 1),
                        st.integers(-2**31, 2**31 - 1), st.integers(0, 0xFFFF), st.integers(0, 0xFFFF),
                        st.integers(0, 0xFFFF), st.integers(-2**15, 2**15 - 1), st.integers(-2**15, 2**15 - 1),
                        st.integers(-2**15, 2**15 - 1), st.integers(0, 0xFFFF), st.integers(0, 255),
                        st.integers(0, 255), st.integers(0, 255), st.integers(0, 0xFFFF)))
def test_any_hil_gps_reads_without_raising(values):
    drops = SensorDrops()
    fix = read_hil_gps(HIL_GPS_LAYOUT.unpack(HIL_GPS_LAYOUT.pack(0, 1, 1, *values)), drops)
    if fix is None:
        assert drops.hil_gps == 1
    else:
        assert -90.0 <= fix.latitude_deg <= 90.0 and -180.0 <= fix.longitude_deg <= 180.0
        assert fix.eph_m < 655.35 and fix.epv_m < 655.35


big = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=200, deadline=None)
# A time whose microseconds overflow a float (found by this property once).
@example(t=1.8e302, accel=(0.0,) * 3, gyro=(0.0,) * 3, mag=(0.0,) * 3, altitude=0.0, lat=0.0, lon=0.0, alt=0.0,
         velocity=(0.0,) * 3, eph=0.0, fix_type=0)
# A fix without an altitude (NaN): its position travels as unknown, the altitude as 0 (found
# by this property too: the altitude's int32 raised).
@example(t=1.0, accel=(0.0,) * 3, gyro=(0.0,) * 3, mag=(0.0,) * 3, altitude=0.0, lat=0.0, lon=0.0, alt=math.nan,
         velocity=(0.0,) * 3, eph=0.0, fix_type=3)
@given(t=big, accel=st.tuples(big, big, big), gyro=st.tuples(big, big, big), mag=st.tuples(big, big, big),
       altitude=big, lat=big, lon=big, alt=big, velocity=st.tuples(big, big, big), eph=big, fix_type=st.integers(-5, 300))
def test_packers_take_anything(t, accel, gyro, mag, altitude, lat, lon, alt, velocity, eph, fix_type):
    baro = BaroSample(t, altitude, altitude)
    data = pack_hil_sensor(sender(), ImuSample(t, accel, gyro), MagSample(t, mag), baro)
    read_hil_sensor(HIL_SENSOR_LAYOUT.unpack(data))
    fix = GpsFix(t, lat, lon, alt, velocity, eph, eph, fix_type, fix_type)
    assert decoded(pack_hil_gps(sender(), fix)).get_type() == "HIL_GPS"
