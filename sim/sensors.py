"""The plant's sensor models: what a flight controller would measure of the true state.

:class:`SensorSuite` steps with the plant, once per control step: given the true
:class:`~hexlink.state.VehicleState` and the true specific force (body FRD, m/s^2,
:meth:`sim.plant_model.PlantModel.specific_force_body`) it returns the
:class:`SensorReadings` of that step: an IMU sample every step (or at the IMU's own rate),
a magnetometer and a barometer sample when one is due, and a GPS fix when one arrives. The
numbers come from a :class:`hexlink.sensor_spec.SensorSpec` (docs/sensors.md):

* accelerometer and gyroscope, per axis: ``truth + bias + white``; the white noise of a
  sample over ``dt`` has standard deviation ``density / sqrt(dt)``, the bias starts at a
  turn-on value (drawn once) and walks by ``walk * sqrt(dt)`` per sample (the continuous
  model of Sola, "Quaternion kinematics for the error-state Kalman filter", 2017, sec.
  5.3.3 / appendix E, and of Kalibr's IMU noise model);
* magnetometer: the earth's field (the spec's declination, inclination and strength) rotated
  into the body, plus a constant offset per axis (drawn once) and white noise, gauss;
* barometer: pressure altitude ``home altitude - down + drift + white``, the drift a
  first-order Gauss-Markov process from 0, and the standard-atmosphere pressure of that
  altitude (:mod:`hexlink.atmosphere`);
* GPS: NED truth + a first-order Gauss-Markov error per axis (stationary from the first fix)
  + white noise, converted to latitude, longitude and altitude AMSL about ``home`` on the
  WGS-84 ellipsoid (the conversion of :func:`hexlink.geometry.ned_to_geodetic`, written out
  in plain floats: pymap3d's costs 0.4 ms a call); velocity truth + white noise. A fix is valid
  at the step it was taken (its ``time_s``) and delivered ``latency_s`` later: at time t the
  suite hands over the fix valid at t - latency. Gauss-Markov processes are discretised
  exactly: ``e' = a e + sigma sqrt(1 - a^2) n``, ``a = exp(-dt / tau)``.

Times are counted in whole microseconds of the state's time, so rates that divide the
control rate (50 Hz, 5 Hz of 250 Hz) and latencies that are whole control periods (120 ms)
are exact; others fall on the first control step at or after they are due.

Seeded: every draw comes from numpy Generators the suite owns, one stream per sensor
(``default_rng([seed, k])``), so a seed flies the same sensors, and changing one sensor's
rate does not change another's noise. The hot path is plain floats over blocks of normals
drawn ahead; an ideal sensor (all its noise zero) draws nothing and returns the truth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hexlink.atmosphere import pressure_hpa
from hexlink.geometry import LocalGeodetic
from hexlink.measurements import BaroSample, GpsFix, ImuSample, MagSample
from hexlink.sensor_spec import SensorSpec, SensorSpecError
from hexlink.state import VehicleState
from sim.imu_interval import interval_means

__all__ = ["DEFAULT_HOME", "SensorReadings", "SensorSuite"]

DEFAULT_HOME = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (lat deg, lon deg, alt m AMSL), as ``sim.plant.DEFAULT_HOME``;
the bundled specs' magnetic field is the WMM's there."""

_BLOCK = 4096  # normals drawn at a time, per stream
_IMU, _MAG, _BARO, _GPS, _TURN_ON = range(5)


class SensorReadings(NamedTuple):
    """What the sensors gave at one control step; None where nothing was due."""

    imu: ImuSample | None
    mag: MagSample | None
    baro: BaroSample | None
    gps: GpsFix | None


class _Normals:
    """Standard normal draws of one stream, a block at a time (numpy's cost spread thin)."""

    def __init__(self, seed: int, stream: int) -> None:
        self._rng = np.random.default_rng([seed, stream])
        self._values: list[float] = []
        self._i = 0

    def take(self, n: int) -> list[float]:
        """The next ``n`` draws (``n`` at most a block)."""
        i = self._i
        if i + n > len(self._values):
            self._values = [float(v) for v in self._rng.standard_normal(_BLOCK)]
            i = 0
        self._i = i + n
        return self._values[i:i + n]


class _Schedule:
    """Sample times of a rate, in microseconds, in phase with the first step."""

    def __init__(self, rate_hz: float) -> None:
        self.period_us = round(1e6 / rate_hz)
        self.next_us = -1  # the first step samples

    def due(self, t_us: int) -> bool:
        """True if a sample is due at ``t_us`` (then the next one is booked)."""
        nxt = self.next_us
        if nxt >= 0 and t_us < nxt:
            if nxt - t_us <= self.period_us:
                return False
            nxt = -1  # time went back (a new run): start again here
        nxt = t_us if nxt < 0 else nxt
        while nxt <= t_us:
            nxt += self.period_us
        self.next_us = nxt
        return True


def _markov(rate_hz: float, sigma: float, tau_s: float) -> tuple[float, float]:
    """(a, q) of a first-order Gauss-Markov process sampled at ``rate_hz``: e' = a e + q n."""
    a = math.exp(-1.0 / (rate_hz * tau_s))
    return a, sigma * math.sqrt(-math.expm1(-2.0 / (rate_hz * tau_s)))


class SensorSuite:
    """The IMU, magnetometer, barometer and GPS of one vehicle (module docstring).

    Parameters
    ----------
    spec : the sensors' parameters (:func:`hexlink.sensor_spec.load_sensor_spec`).
    seed : 0 or more; the same seed gives the same noise, biases and errors.
    control_rate_hz : how often :meth:`step` is called (the IMU's rate when the spec says
        ``"control"``); no sensor may be faster (:class:`SensorSpecError`).
    home : (lat deg, lon deg, alt m AMSL) of NED (0, 0, 0).
    gps_outages_s : (start, end) intervals of plant time, s, in which the receiver has no fix:
        a fix valid inside one is never delivered (``--gps-outage T0:T1``; the fixes are still
        drawn, so the noise after an outage is the noise without it).
    """

    def __init__(self, spec: SensorSpec, seed: int = 0, *, control_rate_hz: float = 250.0,
                 home: Sequence[float] = DEFAULT_HOME,
                 gps_outages_s: Sequence[tuple[float, float]] = (), gravity_mps2: float = 9.81) -> None:
        if seed < 0:
            raise SensorSpecError(f"the sensor seed must be 0 or more, not {seed}")
        self.spec = spec
        self.seed = seed
        self.home: tuple[float, float, float] = (float(home[0]), float(home[1]), float(home[2]))
        self._geodetic = LocalGeodetic(self.home)
        imu, mag, baro, gps = spec.imu, spec.mag, spec.baro, spec.gps
        imu_rate = control_rate_hz if imu.rate_hz is None else imu.rate_hz
        for key, rate, limit, what in (
                ("imu.rate_hz", imu_rate, control_rate_hz, f"the {control_rate_hz:g} Hz control rate"),
                ("mag.rate_hz", mag.rate_hz, imu_rate, f"the {imu_rate:g} Hz IMU rate"),
                ("baro.rate_hz", baro.rate_hz, imu_rate, f"the {imu_rate:g} Hz IMU rate"),
                ("gps.rate_hz", gps.rate_hz, imu_rate, f"the {imu_rate:g} Hz IMU rate")):
            if rate > limit * (1.0 + 1e-9):
                raise SensorSpecError(f"sensor spec {spec.name}: {key} = {rate:g} is faster than {what}, "
                                      "and the plant samples its sensors once per control step at most")
        self._imu_schedule = None if imu.rate_hz is None else _Schedule(imu.rate_hz)
        self._mag_schedule = _Schedule(mag.rate_hz)
        self._baro_schedule = _Schedule(baro.rate_hz)
        self._gps_schedule = _Schedule(gps.rate_hz)
        self._imu_noise = _Normals(seed, _IMU)
        self._mag_noise = _Normals(seed, _MAG)
        self._baro_noise = _Normals(seed, _BARO)
        self._gps_noise = _Normals(seed, _GPS)
        turn_on = _Normals(seed, _TURN_ON).take(9)
        # IMU: per-sample white sigma, and the bias walk's step, over one sample period.
        dt = 1.0 / imu_rate
        self._accel_sigma = imu.accel_noise_mps2_per_rt_hz / math.sqrt(dt)
        self._gyro_sigma = imu.gyro_noise_radps_per_rt_hz / math.sqrt(dt)
        self._accel_walk = imu.accel_bias_walk_mps3_per_rt_hz * math.sqrt(dt)
        self._gyro_walk = imu.gyro_bias_walk_radps2_per_rt_hz * math.sqrt(dt)
        self._gravity = gravity_mps2
        # The truth at the last IMU sample (time us, time s, velocity NED, quaternion): the
        # start of the next sample's interval (sim.imu_interval); None before the first.
        self._imu_last: tuple[int, float, tuple[float, float, float],
                              tuple[float, float, float, float]] | None = None
        self._imu_noisy = any((self._accel_sigma, self._gyro_sigma, self._accel_walk, self._gyro_walk))
        ab, gb = imu.accel_turn_on_bias_mps2, imu.gyro_turn_on_bias_radps
        self.accel_bias_mps2: list[float] = [ab * turn_on[0], ab * turn_on[1], ab * turn_on[2]]
        self.gyro_bias_radps: list[float] = [gb * turn_on[3], gb * turn_on[4], gb * turn_on[5]]
        self._imu_biased = any(self.accel_bias_mps2) or any(self.gyro_bias_radps)
        # Magnetometer.
        self._field_ned = mag.field_ned_gauss
        mo = mag.offset_gauss
        self.mag_offset_gauss: tuple[float, float, float] = (mo * turn_on[6], mo * turn_on[7], mo * turn_on[8])
        # Barometer: the drift's Gauss-Markov step at the baro's rate.
        self._drift_a, self._drift_q = _markov(baro.rate_hz, baro.drift_m, baro.drift_time_constant_s)
        self.baro_drift_m = 0.0
        # GPS: the correlated error's step at the GPS rate; the fixes on their way.
        self._gps_a_h, self._gps_q_h = _markov(gps.rate_hz, gps.horizontal_correlated_m, gps.correlation_time_s)
        self._gps_a_v, self._gps_q_v = _markov(gps.rate_hz, gps.vertical_correlated_m, gps.correlation_time_s)
        self._latency_us = round(gps.latency_s * 1e6)
        self.gps_error_ned_m: list[float] | None = None  # the correlated error, from the first fix
        self._in_flight: list[tuple[int, GpsFix]] = []
        self._outages_us = tuple((round(t0 * 1e6), round(t1 * 1e6)) for t0, t1 in gps_outages_s)

    # --- one control step ----------------------------------------------------------------

    def step(self, state: VehicleState, specific_force_frd: Sequence[float]) -> SensorReadings:
        """The readings at ``state.time_s`` (s; never earlier than the last step's, or the
        schedules start again) of ``state`` and the true specific force (FRD, m/s^2)."""
        t_us = round(state.time_s * 1e6)
        imu = None
        if self._imu_schedule is None or self._imu_schedule.due(t_us):
            imu = self._imu(state, t_us, specific_force_frd)
        mag = self._mag(state) if self._mag_schedule.due(t_us) else None
        baro = self._baro(state) if self._baro_schedule.due(t_us) else None
        in_flight = self._in_flight
        if in_flight and t_us < in_flight[-1][0] - self._latency_us:
            in_flight.clear()  # time went back: those fixes belong to another run
        if self._gps_schedule.due(t_us):
            in_flight.append((t_us + self._latency_us, self._gps(state)))
        gps = in_flight.pop(0)[1] if in_flight and in_flight[0][0] <= t_us else None
        if gps is not None and self._outages_us:
            valid_us = round(gps.time_s * 1e6)
            if any(t0 <= valid_us < t1 for t0, t1 in self._outages_us):
                gps = None  # an outage: the receiver has no solution to give
        return SensorReadings(imu, mag, baro, gps)

    def _imu(self, s: VehicleState, t_us: int, f: Sequence[float]) -> ImuSample:
        (fx, fy, fz), (p, q, r) = self._interval(s, t_us, f)
        if not (self._imu_noisy or self._imu_biased):
            return ImuSample(s.time_s, (fx, fy, fz), (p, q, r))
        ba, bg = self.accel_bias_mps2, self.gyro_bias_radps
        n = self._imu_noise.take(12)
        sa, sg = self._accel_sigma, self._gyro_sigma
        sample = ImuSample(
            s.time_s,
            (fx + ba[0] + sa * n[0], fy + ba[1] + sa * n[1], fz + ba[2] + sa * n[2]),
            (p + bg[0] + sg * n[3], q + bg[1] + sg * n[4], r + bg[2] + sg * n[5]))
        wa, wg = self._accel_walk, self._gyro_walk
        ba[0] += wa * n[6]
        ba[1] += wa * n[7]
        ba[2] += wa * n[8]
        bg[0] += wg * n[9]
        bg[1] += wg * n[10]
        bg[2] += wg * n[11]
        return sample

    def _interval(self, s: VehicleState, t_us: int,
                  f: Sequence[float]) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The true mean specific force and body rate since the last IMU sample
        (:func:`sim.imu_interval.interval_means`); at the first sample, after time went
        back, or from a state that was not finite, the instantaneous ``f`` and body rates."""
        last = self._imu_last
        v, q = s.velocity_ned_mps, s.quaternion
        self._imu_last = (t_us, s.time_s, v, q)
        if last is not None and t_us > last[0]:
            force, rate = interval_means(last[3], last[2], q, v, s.time_s - last[1], self._gravity)
            if math.isfinite(force[0] + force[1] + force[2] + rate[0] + rate[1] + rate[2]):
                return force, rate
        return (f[0], f[1], f[2]), s.body_rates_radps

    def _mag(self, s: VehicleState) -> MagSample:
        w, x, y, z = s.quaternion
        bn, be, bd = self._field_ned
        # R^T b: rows of R^T are the body axes in NED.
        mx = (1.0 - 2.0 * (y * y + z * z)) * bn + 2.0 * (x * y + w * z) * be + 2.0 * (x * z - w * y) * bd
        my = 2.0 * (x * y - w * z) * bn + (1.0 - 2.0 * (x * x + z * z)) * be + 2.0 * (y * z + w * x) * bd
        mz = 2.0 * (x * z + w * y) * bn + 2.0 * (y * z - w * x) * be + (1.0 - 2.0 * (x * x + y * y)) * bd
        sigma = self.spec.mag.noise_gauss
        o = self.mag_offset_gauss
        if sigma == 0.0:
            return MagSample(s.time_s, (mx + o[0], my + o[1], mz + o[2]))
        n = self._mag_noise.take(3)
        return MagSample(s.time_s, (mx + o[0] + sigma * n[0], my + o[1] + sigma * n[1], mz + o[2] + sigma * n[2]))

    def _baro(self, s: VehicleState) -> BaroSample:
        altitude = self.home[2] - s.position_ned_m[2]
        baro = self.spec.baro
        if baro.noise_m != 0.0 or baro.drift_m != 0.0:
            n = self._baro_noise.take(2)
            altitude += self.baro_drift_m + baro.noise_m * n[0]
            self.baro_drift_m = self._drift_a * self.baro_drift_m + self._drift_q * n[1]
        return BaroSample(s.time_s, altitude, pressure_hpa(altitude))

    def _gps(self, s: VehicleState) -> GpsFix:
        gps = self.spec.gps
        n, e, d = s.position_ned_m
        vn, ve, vd = s.velocity_ned_mps
        wh, wv = gps.horizontal_white_m, gps.vertical_white_m
        vh, vv = gps.horizontal_velocity_mps, gps.vertical_velocity_mps
        ch, cv = gps.horizontal_correlated_m, gps.vertical_correlated_m
        if wh != 0.0 or wv != 0.0 or vh != 0.0 or vv != 0.0 or ch != 0.0 or cv != 0.0:
            z = self._gps_noise.take(9)
            err = self.gps_error_ned_m
            if err is None:  # stationary from the first fix
                err = [ch * z[6], ch * z[7], cv * z[8]]
            else:
                ah, qh, av, qv = self._gps_a_h, self._gps_q_h, self._gps_a_v, self._gps_q_v
                err = [ah * err[0] + qh * z[6], ah * err[1] + qh * z[7], av * err[2] + qv * z[8]]
            self.gps_error_ned_m = err
            n += err[0] + wh * z[0]
            e += err[1] + wh * z[1]
            d += err[2] + wv * z[2]
            vn += vh * z[3]
            ve += vh * z[4]
            vd += vv * z[5]
        lat, lon, alt = self._geodetic(n, e, d)
        return GpsFix(s.time_s, lat, lon, alt, (vn, ve, vd), gps.eph_m, gps.epv_m, gps.fix_type, gps.satellites)
