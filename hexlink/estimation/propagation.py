"""The filter's prediction: alignment on the ground, the IMU step of the nominal state
(every sample) and of the covariance (every second sample), the history of integrated motion
that delayed measurements are compared against, and constant-position mode.

Covariance rate: the nominal state follows every IMU sample (250 Hz, plain floats); the
covariance is propagated every ``COVARIANCE_STEPS`` = 2 samples (125 Hz), with the
transition over the pair built from the rotation and the velocity increment summed over it,
as EKF2 runs its covariance slower than its IMU. A measurement fused between two
covariance steps sees a covariance at most one IMU sample (4 ms) older than the state; the
samples still pending are propagated from the corrected covariance at the next step.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from hexlink.estimation import covariance as cov
from hexlink.estimation.memory import NEVER, NO_GPS, NOT_FUSED, Alignment, ConstPos, EskfMemory
from hexlink.estimation.nominal import (
    Nominal,
    dcm_rows,
    inject,
    propagate,
    tilt_compensated_yaw,
)
from hexlink.estimation.settings import EskfSettings
from hexlink.geometry import euler_to_quat
from hexlink.measurements import ImuSample

__all__ = [
    "CONST_POS_PERIOD_S",
    "COVARIANCE_STEPS",
    "FilterConstants",
    "filter_constants",
    "in_const_pos_mode",
    "initial_memory",
    "motion_since",
    "predict",
]

COVARIANCE_STEPS = 2
CONST_POS_PERIOD_S = 0.2  # how often the held position is fused in constant-position mode
MAX_GAP_S = 0.05  # a longer gap between IMU samples is integrated as this long (a lost sample)
# Rounding leaves F P F^T asymmetric by about 1e-16 of P per step; every SYMMETRIZE_EVERY-th
# covariance step makes it exactly symmetric again (doing it every step would cost a tenth
# of the filter's time).
SYMMETRIZE_EVERY = 8

_ZERO3 = (0.0, 0.0, 0.0)
_NO_PENDING = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class FilterConstants(NamedTuple):
    """What the settings and the origin give once, for the hot path."""

    settings: EskfSettings
    origin: tuple[float, float, float]  # geodetic (lat deg, lon deg, alt m AMSL) of NED (0, 0, 0)
    noise_density: Any  # Q per second, (16, 16)
    noise_nominal: Any  # Q over the nominal covariance step (COVARIANCE_STEPS IMU periods)
    nominal_period: float
    history_length: int
    gravity: float
    accel_range: float
    gyro_range: float
    declination: float  # rad
    heading_variance: float  # rad^2
    field_ned: tuple[float, float, float]  # the earth's field the settings give, gauss NED


def filter_constants(settings: EskfSettings, origin: tuple[float, float, float]) -> FilterConstants:
    s = settings
    noise = cov.process_noise_density(s.accel_noise_mps2_rthz, s.gyro_noise_radps_rthz,
                                      s.accel_bias_noise_mps2_rts, s.gyro_bias_noise_radps_rts,
                                      s.baro_bias_noise_m_rts)
    length = math.ceil(s.history_s / (s.imu_period_s * COVARIANCE_STEPS)) + 2
    period = s.imu_period_s * COVARIANCE_STEPS
    declination, inclination = math.radians(s.mag_declination_deg), math.radians(s.mag_inclination_deg)
    horizontal = s.mag_strength_gauss * math.cos(inclination)
    field = (horizontal * math.cos(declination), horizontal * math.sin(declination),
             s.mag_strength_gauss * math.sin(inclination))
    return FilterConstants(s, origin, noise, noise * period, period, length, s.gravity_mps2,
                           s.accel_range_mps2, s.gyro_range_radps, declination,
                           s.heading_noise_rad * s.heading_noise_rad, field)


def _still_alignment() -> Alignment:
    return Alignment(False, NEVER, _ZERO3, 0, _ZERO3, 0, math.nan)


def initial_memory(constants: FilterConstants, time_s: float = 0.0) -> EskfMemory:
    """Memory before alignment: level at the origin, waiting for still IMU data."""
    s = constants.settings
    nominal = Nominal(_ZERO3, _ZERO3, (1.0, 0.0, 0.0, 0.0), _ZERO3, _ZERO3, 0.0)
    covariance = cov.initial_covariance(_initial_sigmas(s))
    return EskfMemory(time_s, nominal, covariance, _NO_PENDING, 0, (0.0,) * 6,
                      ((time_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),) * constants.history_length, 0,
                      _still_alignment(), NO_GPS, NOT_FUSED, NOT_FUSED, NOT_FUSED, NOT_FUSED, NOT_FUSED,
                      ConstPos(None, NEVER), 0)


def _initial_sigmas(s: EskfSettings) -> list[float]:
    return ([s.init_position_sigma_m] * 3 + [s.init_velocity_sigma_mps] * 3
            + [s.init_tilt_sigma_rad] * 2 + [s.init_yaw_sigma_rad]
            + [s.init_accel_bias_sigma_mps2] * 3 + [s.init_gyro_bias_sigma_radps] * 3
            + [s.init_baro_bias_sigma_m])


def _clip(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


def predict(constants: FilterConstants, memory: EskfMemory, imu: ImuSample) -> EskfMemory:
    """One IMU sample: alignment until aligned, then the nominal state (Sola eq. 260) and,
    every second sample, the covariance (eq. 269). A sample no newer than the last is
    ignored; a gap longer than MAX_GAP_S is integrated as MAX_GAP_S."""
    if not memory.alignment.aligned:
        return _align_step(constants, memory, imu)
    dt = imu.time_s - memory.time_s
    if not dt > 0.0:
        return memory
    if dt > MAX_GAP_S:
        dt = MAX_GAP_S
    a_range = constants.accel_range
    w_range = constants.gyro_range
    a0, a1, a2 = imu.accel_mps2
    accel = (_clip(a0, a_range), _clip(a1, a_range), _clip(a2, a_range))
    w0, w1, w2 = imu.gyro_radps
    gyro = (_clip(w0, w_range), _clip(w1, w_range), _clip(w2, w_range))
    clipped = memory.accel_clipped
    covariance = memory.covariance
    accel_clip = (accel[0] != a0, accel[1] != a1, accel[2] != a2)
    gyro_clip = (gyro[0] != w0, gyro[1] != w1, gyro[2] != w2)
    if accel_clip[0] or accel_clip[1] or accel_clip[2]:
        clipped += 1
    if accel_clip[0] or accel_clip[1] or accel_clip[2] or gyro_clip[0] or gyro_clip[1] or gyro_clip[2]:
        covariance = _clipped_noise(covariance, memory.nominal.quaternion, accel_clip, gyro_clip,
                                    a_range * dt, w_range * dt)
    v0 = memory.nominal.velocity_ned_mps
    nominal, (tx, ty, tz), (dvn, dve, dvd) = propagate(memory.nominal, accel, gyro, dt, constants.gravity)
    v1 = nominal.velocity_ned_mps
    mn, me, md, wn, we, wd = memory.motion
    # the prediction's own displacement and velocity change (the trapezoid of v, exact for
    # the constant acceleration the nominal step assumes)
    motion = (mn + 0.5 * (v0[0] + v1[0]) * dt, me + 0.5 * (v0[1] + v1[1]) * dt,
              md + 0.5 * (v0[2] + v1[2]) * dt,
              wn + (v1[0] - v0[0]), we + (v1[1] - v0[1]), wd + (v1[2] - v0[2]))
    pt, p1, p2, p3, p4, p5, p6 = memory.pending
    pending = (pt + dt, p1 + tx, p2 + ty, p3 + tz, p4 + dvn, p5 + dve, p6 + dvd)
    steps = memory.pending_steps + 1
    time_s = imu.time_s
    if steps < COVARIANCE_STEPS:
        return EskfMemory(time_s, nominal, covariance, pending, steps, motion, memory.history,
                          memory.history_index, memory.alignment, memory.gps, memory.gps_vel, memory.gps_pos,
                          memory.gps_hgt, memory.baro, memory.mag, memory.const_pos, clipped)
    index = memory.history_index
    covariance = _propagated(constants, covariance, nominal, pending, index % SYMMETRIZE_EVERY == 0)
    history = memory.history
    entry = (time_s, *motion)
    history = (*history[:index], entry, *history[index + 1:])
    index = index + 1 if index + 1 < len(history) else 0
    memory = EskfMemory(time_s, nominal, covariance, _NO_PENDING, 0, motion, history, index,
                        memory.alignment, memory.gps, memory.gps_vel, memory.gps_pos, memory.gps_hgt,
                        memory.baro, memory.mag, memory.const_pos, clipped)
    if in_const_pos_mode(constants, memory) and time_s - memory.const_pos.last_fused_s >= CONST_POS_PERIOD_S:
        memory = _fuse_const_pos(constants, memory)
    return memory


def _clipped_noise(covariance: Any, quaternion: tuple[float, float, float, float],
                   accel_clip: tuple[bool, bool, bool], gyro_clip: tuple[bool, bool, bool],
                   dv_rail: float, dtheta_rail: float) -> Any:
    """A sample clipped on some axes: what lay beyond the sensor's range is unknown, so
    the velocity (and attitude) may be off by more than the noise says. As EKF2 does when
    its accelerometer clips (the process noise of that axis raised for the sample), the
    clipped axes' increment is taken as unknown by as much again as the rail gives, one
    standard deviation of ``range dt`` per clipped body axis: ``P_vv += R D R^T``,
    ``P_tt += D'``. A touchdown the ground stops within a step (docs/sensors.md) clips a
    16 g accelerometer above 0.6 m/s; with this, the next GPS velocity is within its gate
    and brings the velocity back, where without it the filter kept sliding at the speed it
    touched down with."""
    p = covariance.copy()
    if accel_clip[0] or accel_clip[1] or accel_clip[2]:
        r = dcm_rows(quaternion)
        var = dv_rail * dv_rail
        d = (var if accel_clip[0] else 0.0, var if accel_clip[1] else 0.0, var if accel_clip[2] else 0.0)
        for i in range(3):
            for j in range(3):
                p[3 + i, 3 + j] += (r[3 * i] * d[0] * r[3 * j] + r[3 * i + 1] * d[1] * r[3 * j + 1]
                                    + r[3 * i + 2] * d[2] * r[3 * j + 2])
    var = dtheta_rail * dtheta_rail
    for i in range(3):
        if gyro_clip[i]:
            p[6 + i, 6 + i] += var
    return p


def _propagated(constants: FilterConstants, covariance: Any, nominal: Nominal,
                pending: tuple[float, float, float, float, float, float, float], symmetrize: bool) -> Any:
    period, tx, ty, tz, dvn, dve, dvd = pending
    entries = cov.transition_entries(period, dcm_rows(nominal.quaternion), (dvn, dve, dvd), (tx, ty, tz))
    # Q scales with the step; most steps are the nominal one, whose Q is made once
    step = constants.nominal_period
    noise = (constants.noise_nominal if abs(period - step) < 1.0e-6 * step
             else constants.noise_density * period)
    return cov.propagate(covariance, entries, noise, symmetrize)


def motion_since(memory: EskfMemory, time_s: float) -> tuple[float, float, float, float, float, float]:
    """What the prediction integrated between ``time_s`` and now (displacement NED m, velocity
    change NED m/s), interpolated in the history; the state at ``time_s`` is the current one
    less this, with every correction fused since carried back to it. Clamped to the
    history's span (a time older than the history is taken as its oldest entry)."""
    before: tuple[float, ...] | None = None
    after: tuple[float, ...] | None = None
    for entry in memory.history:
        t = entry[0]
        if t <= time_s and (before is None or t > before[0]):
            before = entry
        if t >= time_s and (after is None or t < after[0]):
            after = entry
    now = memory.motion
    if after is None:  # newer than the last entry: between it and now
        after = (memory.time_s, *now)
    if before is None:  # older than the history: its oldest entry
        before = after
        for entry in memory.history:
            if entry[0] < before[0]:
                before = entry
        after = before
    span = after[0] - before[0]
    f = (time_s - before[0]) / span if span > 0.0 else 0.0
    f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
    return (now[0] - (before[1] + f * (after[1] - before[1])),
            now[1] - (before[2] + f * (after[2] - before[2])),
            now[2] - (before[3] + f * (after[3] - before[3])),
            now[3] - (before[4] + f * (after[4] - before[4])),
            now[4] - (before[5] + f * (after[5] - before[5])),
            now[5] - (before[6] + f * (after[6] - before[6])))


def in_const_pos_mode(constants: FilterConstants, memory: EskfMemory) -> bool:
    """No horizontal aiding: no fix used yet since alignment, or none fused for longer
    than ``no_aid_timeout_s`` (EKF2: after EKF2_NOAID_TOUT of dead reckoning)."""
    if not memory.gps.used:
        return memory.alignment.aligned
    last = max(memory.gps_pos.last_fused_s, memory.gps_vel.last_fused_s)
    return memory.time_s - last > constants.settings.no_aid_timeout_s


def _fuse_const_pos(constants: FilterConstants, memory: EskfMemory) -> EskfMemory:
    """Constant-position mode: the held horizontal position fused as a measurement, which
    keeps the covariance and the velocity bounded with nothing else to aid them (EKF2's
    fake position fusion). Noise const_pos_noise_m before any aiding (on the ground),
    no_aid_noise_m once aiding was lost. Not gated: it is a constraint, not a sensor."""
    s = constants.settings
    nominal = memory.nominal
    hold = memory.const_pos.hold_ne
    if hold is None:
        hold = (nominal.position_ned_m[0], nominal.position_ned_m[1])
    noise = s.no_aid_noise_m if memory.gps.used else s.const_pos_noise_m
    variance = noise * noise
    covariance = memory.covariance
    for axis in (0, 1):
        pht = covariance[:, axis]
        innovation = hold[axis] - nominal.position_ned_m[axis]
        covariance, dx = cov.fuse(covariance, pht, float(pht[axis]) + variance, innovation)
        nominal = inject(nominal, dx)
    return memory._replace(nominal=nominal, covariance=covariance, const_pos=ConstPos(hold, memory.time_s))


def _align_step(constants: FilterConstants, memory: EskfMemory, imu: ImuSample) -> EskfMemory:
    """Alignment: sum the specific force while the vehicle is still (gyro below
    still_gyro_radps, |f| within still_accel_mps2 of g), start again when it moves; after
    align_time_s of stillness and with a magnetometer reading, align."""
    s = constants.settings
    ax, ay, az = imu.accel_mps2
    gx, gy, gz = imu.gyro_radps
    still = (math.sqrt(gx * gx + gy * gy + gz * gz) < s.still_gyro_radps
             and abs(math.sqrt(ax * ax + ay * ay + az * az) - constants.gravity) < s.still_accel_mps2)
    alignment = memory.alignment
    if not still:
        alignment = alignment._replace(still_since_s=NEVER, accel_sum=_ZERO3, samples=0)
    else:
        since = imu.time_s if alignment.samples == 0 else alignment.still_since_s
        sx, sy, sz = alignment.accel_sum
        alignment = alignment._replace(still_since_s=since, accel_sum=(sx + ax, sy + ay, sz + az),
                                       samples=alignment.samples + 1)
    memory = memory._replace(time_s=imu.time_s, alignment=alignment)
    if (still and alignment.field_samples > 0
            and imu.time_s - alignment.still_since_s >= s.align_time_s - 0.5 * s.imu_period_s):
        return _aligned(constants, memory)
    return memory


def _aligned(constants: FilterConstants, memory: EskfMemory) -> EskfMemory:
    """The aligned state: roll and pitch from the mean specific force (at rest it is
    -R^T g, so roll = atan2(-f_y, -f_z), pitch = atan2(f_x, |(f_y, f_z)|)), yaw from the
    mean field levelled with them, at the origin, at rest, biases zero, the baro's offset
    what it reads there; the covariance from the initial uncertainties."""
    s = constants.settings
    alignment = memory.alignment
    n = float(alignment.samples)
    fx, fy, fz = (alignment.accel_sum[0] / n, alignment.accel_sum[1] / n, alignment.accel_sum[2] / n)
    roll = math.atan2(-fy, -fz)
    pitch = math.atan2(fx, math.sqrt(fy * fy + fz * fz))
    m = float(alignment.field_samples)
    field = (alignment.field_sum[0] / m, alignment.field_sum[1] / m, alignment.field_sum[2] / m)
    yaw = tilt_compensated_yaw(field, roll, pitch, math.radians(s.mag_declination_deg))
    quaternion = euler_to_quat(roll, pitch, yaw)
    if quaternion[0] < 0.0:
        quaternion = (-quaternion[0], -quaternion[1], -quaternion[2], -quaternion[3])
    baro = alignment.baro_height_m
    nominal = Nominal(_ZERO3, _ZERO3, quaternion, _ZERO3, _ZERO3, baro if math.isfinite(baro) else 0.0)
    t = memory.time_s
    return EskfMemory(t, nominal, cov.initial_covariance(_initial_sigmas(s)), _NO_PENDING, 0,
                      (0.0,) * 6, ((t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),) * constants.history_length, 0,
                      alignment._replace(aligned=True), NO_GPS, NOT_FUSED, NOT_FUSED, NOT_FUSED, NOT_FUSED,
                      NOT_FUSED, ConstPos(None, t), 0)
