"""The filter's measurement updates: GPS position and velocity, barometric height and
magnetic heading, each gated by its innovation test ratio.

Every update is a sequence of scalar fusions (Sola 2017, eqs. 274-278, one row of H at a
time, which needs no matrix inverse), each followed by injecting the error's mean into the
nominal state (eqs. 282-283). The reset of eq. 287 (the covariance rotated by the attitude
correction) is left out: its Jacobian is I - [dtheta/2]_x, the identity to first order for
the small corrections of a running filter, as Sola notes and EKF2 does.

Gating (PX4 EKF2): a group of components (GPS velocity, the horizontal GPS position) is
tested together before any is fused; each component's test ratio is y^2 / (gate^2 S), with
y the innovation, S = H P H^T + R its variance and gate the EKF2_*_GATE in standard
deviations, and if the largest ratio exceeds 1 the whole group is rejected and counted.

Timing: a measurement is fused when it is given, with the covariance of the last
covariance step (at most one IMU sample, 4 ms, older than the state; see propagation.py).

GPS latency: a fix is valid at ``fix.time_s`` and arrives later. Its innovation is formed
against the state at the time of validity, reconstructed as the current state less the
motion the prediction integrated since then (propagation.motion_since), and the correction
is applied to the current state with the current covariance. The history keeps the
prediction's integrated motion rather than past states, so a correction fused between the
time of validity and now is carried back and is not counted twice. The rows fused relate
the measurement to the current error state through the error transition over the delay
(:mod:`hexlink.estimation.delay`, after Larsen et al. 1998): the velocity change over the
delay turns with an attitude error, so a delayed velocity says something different about the
current attitude than a current one would. A delayed-horizon filter (EKF2's) would reach the
same end with a second, output-predictor state.
"""

from __future__ import annotations

import math
from typing import Any

from hexlink.estimation import covariance as cov
from hexlink.estimation.delay import NO_DELAY, Row, delay_rows
from hexlink.estimation.memory import EskfMemory, GpsStatus, SensorFusion
from hexlink.estimation.nominal import Nominal, dcm_rows, inject, tilt_compensated_yaw
from hexlink.estimation.propagation import FilterConstants, in_const_pos_mode, motion_since
from hexlink.geometry import geodetic_to_ned, quat_to_euler, wrap_pi
from hexlink.measurements import FIX_3D, BaroSample, GpsFix, MagSample

__all__ = ["fuse_baro", "fuse_gps", "fuse_mag", "gps_quality_problem"]

# A receiver reports no fix beyond these (the export limits are 18 km and 515 m/s).
_MAX_ALTITUDE_M = 50_000.0
_MAX_SPEED_MPS = 600.0


def gps_quality_problem(constants: FilterConstants, fix: GpsFix) -> str | None:
    """Why a fix may not be used (EKF2's GPS checks: a 3D fix, EKF2_REQ_EPH, EKF2_REQ_EPV,
    EKF2_REQ_NSATS), or None."""
    s = constants.settings
    if fix.fix_type < FIX_3D:
        return "no 3D GPS fix"
    vn, ve, vd = fix.velocity_ned_mps
    if not (abs(fix.latitude_deg) <= 90.0 and abs(fix.longitude_deg) <= 180.0
            and abs(fix.altitude_m) <= _MAX_ALTITUDE_M
            and abs(vn) <= _MAX_SPEED_MPS and abs(ve) <= _MAX_SPEED_MPS and abs(vd) <= _MAX_SPEED_MPS):
        return "GPS fix out of range"
    if not fix.eph_m <= s.gps_max_eph_m:
        return f"GPS horizontal accuracy {fix.eph_m:.1f} m above {s.gps_max_eph_m:g} m"
    if not fix.epv_m <= s.gps_max_epv_m:
        return f"GPS vertical accuracy {fix.epv_m:.1f} m above {s.gps_max_epv_m:g} m"
    if fix.satellites < s.gps_min_satellites:
        return f"{fix.satellites} GPS satellites, fewer than {s.gps_min_satellites}"
    return None


def _record(record: SensorFusion, ratio: float, accepted: bool, time_s: float) -> SensorFusion:
    """A measurement's record after one test: fused now, or one more rejection."""
    if accepted:
        return SensorFusion(ratio, record.rejects, time_s, math.inf)
    since = record.reject_since_s if record.reject_since_s < time_s else time_s
    return SensorFusion(ratio, record.rejects + 1, record.last_fused_s, since)


def fuse_gps(constants: FilterConstants, memory: EskfMemory, fix: GpsFix) -> EskfMemory:
    """A GPS fix: velocity (3 components, gated together), horizontal position (gated
    together) and height, each against the state at ``fix.time_s``. The first usable fix
    after alignment, or after aiding was lost (constant-position mode), resets the
    horizontal position and the velocity to it instead. Before alignment it is ignored."""
    if not memory.alignment.aligned:
        return memory
    s = constants.settings
    gps = memory.gps
    if gps_quality_problem(constants, fix) is not None:
        return memory._replace(gps=GpsStatus(gps.used, False, fix.eph_m, fix.epv_m, gps.quality_rejects + 1,
                                             gps.glitch))
    position = geodetic_to_ned(fix.latitude_deg, fix.longitude_deg, fix.altitude_m, constants.origin)
    rows = NO_DELAY
    if s.gps_latency_compensation:
        motion = motion_since(memory, fix.time_s)
        if s.gps_delay_rows:
            oldest = min(entry[0] for entry in memory.history)
            valid_s = fix.time_s if fix.time_s > oldest else oldest  # motion_since's clamp
            rows = delay_rows(memory.nominal.quaternion, memory.nominal.velocity_ned_mps, motion,
                              memory.time_s - valid_s, constants.gravity)
    else:
        motion = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if in_const_pos_mode(constants, memory):
        return _reset_to_gps(constants, memory, fix, position, motion)
    t = memory.time_s
    vel_var = s.gps_vel_noise_mps * s.gps_vel_noise_mps
    pos_noise = fix.eph_m if fix.eph_m > s.gps_pos_noise_m else s.gps_pos_noise_m
    hgt_floor = s.gps_hgt_noise_m if s.gps_hgt_noise_m > s.gps_pos_noise_m else s.gps_pos_noise_m
    hgt_noise = fix.epv_m if fix.epv_m > hgt_floor else hgt_floor
    covariance, nominal = memory.covariance, memory.nominal
    vel_ratio, covariance, nominal = _fuse_group(covariance, nominal, (3, 4, 5), fix.velocity_ned_mps,
                                                 (motion[3], motion[4], motion[5]), vel_var, s.gps_vel_gate_sigma,
                                                 rows.velocity)
    pos_ratio, covariance, nominal = _fuse_group(covariance, nominal, (0, 1), (position[0], position[1]),
                                                 (motion[0], motion[1]), pos_noise * pos_noise, s.gps_pos_gate_sigma,
                                                 rows.position[:2])
    hgt_ratio, covariance, nominal = _fuse_group(covariance, nominal, (2,), (position[2],), (motion[2],),
                                                 hgt_noise * hgt_noise, s.gps_pos_gate_sigma, rows.position[2:])
    glitch = vel_ratio > 1.0 or pos_ratio > 1.0
    return memory._replace(
        nominal=nominal, covariance=covariance,
        gps=GpsStatus(gps.used, True, fix.eph_m, fix.epv_m, gps.quality_rejects, glitch),
        gps_vel=_record(memory.gps_vel, vel_ratio, vel_ratio <= 1.0, t),
        gps_pos=_record(memory.gps_pos, pos_ratio, pos_ratio <= 1.0, t),
        gps_hgt=_record(memory.gps_hgt, hgt_ratio, hgt_ratio <= 1.0, t),
        const_pos=memory.const_pos._replace(hold_ne=None) if pos_ratio <= 1.0 else memory.const_pos)


def _fuse_group(covariance: Any, nominal: Nominal, states: tuple[int, ...], measured: tuple[float, ...],
                offsets: tuple[float, ...], variance: float, gate: float,
                extra: tuple[Row, ...]) -> tuple[float, Any, Nominal]:
    """Measurements of position or velocity components, tested together, then, if the
    largest test ratio is at most 1, fused one by one; the prediction of component k is the
    current state's less ``offsets[k]`` (the motion since the time of validity), and its
    row H is a 1 on the component's state plus ``extra[k]`` (the delay's entries,
    :mod:`hexlink.estimation.delay`; none: the current state's component). Returns the
    largest ratio, the covariance and the nominal state."""
    values = nominal.position_ned_m if states[0] < 3 else nominal.velocity_ned_mps
    ratio = 0.0
    gate2 = gate * gate
    for k, state in enumerate(states):
        y = measured[k] - (values[state % 3] - offsets[k])
        r = y * y / (gate2 * (_row_variance(covariance, state, extra[k]) + variance))
        if r > ratio:
            ratio = r
    if ratio <= 1.0:
        for k, state in enumerate(states):
            values = nominal.position_ned_m if state < 3 else nominal.velocity_ned_mps
            y = measured[k] - (values[state % 3] - offsets[k])
            row = extra[k]
            pht = covariance[:, state]
            for j, c in row:
                pht = pht + c * covariance[:, j]
            hpht = float(pht[state])
            for j, c in row:
                hpht += c * float(pht[j])
            covariance, dx = cov.fuse(covariance, pht, hpht + variance, y)
            nominal = inject(nominal, dx)
    return ratio, covariance, nominal


def _row_variance(covariance: Any, state: int, row: Row) -> float:
    """H P H^T of the row: a 1 on ``state`` plus ``row``'s entries."""
    if not row:
        return float(covariance[state, state])
    entries = ((state, 1.0), *row)
    total = 0.0
    for i, a in entries:
        for j, b in entries:
            total += a * b * float(covariance[i, j])
    return total


def _reset_to_gps(constants: FilterConstants, memory: EskfMemory, fix: GpsFix,
                  position: tuple[float, float, float],
                  motion: tuple[float, float, float, float, float, float]) -> EskfMemory:
    """Horizontal position and velocity set from the fix (carried forward by the motion
    since its time of validity), their covariance rows and columns cleared to the fix's
    accuracy. The height is not reset: it starts at the origin, where the vehicle is
    aligned, and the barometer and the GPS height hold it from there."""
    s = constants.settings
    nominal = memory.nominal
    vn, ve, vd = fix.velocity_ned_mps
    pos_noise = fix.eph_m if fix.eph_m > s.gps_pos_noise_m else s.gps_pos_noise_m
    nominal = nominal._replace(
        position_ned_m=(position[0] + motion[0], position[1] + motion[1], nominal.position_ned_m[2]),
        velocity_ned_mps=(vn + motion[3], ve + motion[4], vd + motion[5]))
    covariance = memory.covariance.copy()
    for state, sigma in ((0, pos_noise), (1, pos_noise), (3, s.gps_vel_noise_mps),
                         (4, s.gps_vel_noise_mps), (5, s.gps_vel_noise_mps)):
        covariance[state, :] = 0.0
        covariance[:, state] = 0.0
        covariance[state, state] = sigma * sigma
    t = memory.time_s
    gps = memory.gps
    return memory._replace(
        nominal=nominal, covariance=covariance,
        gps=GpsStatus(True, True, fix.eph_m, fix.epv_m, gps.quality_rejects, False),
        gps_vel=_record(memory.gps_vel, 0.0, True, t), gps_pos=_record(memory.gps_pos, 0.0, True, t),
        const_pos=memory.const_pos._replace(hold_ne=None))


def fuse_baro(constants: FilterConstants, memory: EskfMemory, baro: BaroSample) -> EskfMemory:
    """A barometer height: h = -p_d + b_baro (the pressure altitude above the origin's, the
    baro's offset a state), gated with EKF2_BARO_GATE. Before alignment it is kept as the
    offset to start from (the vehicle aligns at the origin's height)."""
    height = baro.pressure_altitude_m - constants.origin[2]
    if not memory.alignment.aligned:
        return memory._replace(alignment=memory.alignment._replace(baro_height_m=height))
    s = constants.settings
    covariance = memory.covariance
    nominal = memory.nominal
    pht = covariance[:, 15] - covariance[:, 2]
    variance = float(pht[15] - pht[2]) + s.baro_noise_m * s.baro_noise_m
    y = height - (nominal.baro_bias_m - nominal.position_ned_m[2])
    ratio, accepted, covariance, nominal = _gated_update(covariance, nominal, pht, variance, y, s.baro_gate_sigma)
    m = memory  # the fields written out: a NamedTuple's _replace runs as Python, 50 times a second
    return EskfMemory(m.time_s, nominal, covariance, m.pending, m.pending_steps, m.motion, m.history, m.history_index,
                      m.alignment, m.gps, m.gps_vel, m.gps_pos, m.gps_hgt, _record(m.baro, ratio, accepted, m.time_s),
                      m.mag, m.const_pos, m.accel_clipped)


def fuse_mag(constants: FilterConstants, memory: EskfMemory, mag: MagSample) -> EskfMemory:
    """A magnetometer reading, fused as a heading (EKF2's heading fusion): the field
    levelled with the estimate's roll and pitch gives a yaw, compared with the estimate's.

    Why a heading, not the field's three components: one scalar, gated on its own, so a
    disturbed field (motor currents, steel nearby) is one rejected heading. Its row
    (:func:`heading_row`) is the measured heading's derivative: levelled with the
    estimate's tilt, the heading depends on the tilt error too (by tan(dip) = 2 at the
    default home), and a row along the yaw alone (``settings.mag_heading_tilt_rows`` off:
    ``h_w = (tan(pitch) cos(yaw), tan(pitch) sin(yaw), 1)`` on the world-frame error, the
    ZYX yaw's own derivative) credits that share to the yaw and the gyro bias: at full
    tilt and early in a flight it ran the gyro bias 5 deg/s off and the yaw 13 deg.
    Noise: mag_noise_gauss over the horizontal field; gate EKF2_HDG_GATE. Before alignment
    the readings are summed for the initial heading."""
    if not memory.alignment.aligned:
        alignment = memory.alignment
        fx, fy, fz = alignment.field_sum
        mx, my, mz = mag.field_gauss
        return memory._replace(alignment=alignment._replace(
            field_sum=(fx + mx, fy + my, fz + mz), field_samples=alignment.field_samples + 1))
    s = constants.settings
    covariance = memory.covariance
    nominal = memory.nominal
    roll, pitch, yaw = quat_to_euler(nominal.quaternion)
    measured = tilt_compensated_yaw(mag.field_gauss, roll, pitch, constants.declination)
    y = wrap_pi(measured - yaw)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = dcm_rows(nominal.quaternion)
    if s.mag_heading_tilt_rows:
        h = heading_row(nominal.quaternion, roll, pitch, constants.field_ned)
    else:
        tp = math.tan(pitch)
        hn, he = tp * math.cos(yaw), tp * math.sin(yaw)
        h = [r00 * hn + r10 * he + r20, r01 * hn + r11 * he + r21, r02 * hn + r12 * he + r22]
    pht = covariance[:, 6:9].dot(h)  # as covariance.propagate: dot, the same product as @
    p6, p7, p8 = pht[6:9].tolist()
    variance = h[0] * p6 + h[1] * p7 + h[2] * p8 + constants.heading_variance
    ratio, accepted, covariance, nominal = _gated_update(covariance, nominal, pht, variance, y,
                                                         s.heading_gate_sigma)
    m = memory  # as fuse_baro: the fields written out
    return EskfMemory(m.time_s, nominal, covariance, m.pending, m.pending_steps, m.motion, m.history, m.history_index,
                      m.alignment, m.gps, m.gps_vel, m.gps_pos, m.gps_hgt, m.baro,
                      _record(m.mag, ratio, accepted, m.time_s), m.const_pos, m.accel_clipped)


def heading_row(q: tuple[float, float, float, float], roll: float, pitch: float,
                field_ned: tuple[float, float, float]) -> list[float]:
    """The heading measurement's row on the body-frame attitude error dtheta.

    The measured heading is ``g(b) = declination - atan2(y1, x2)`` of the body field ``b``
    levelled with the *estimate's* roll and pitch (:func:`tilt_compensated_yaw`), so it
    depends on the tilt error as well as on the yaw error: where the field dips (63.5 deg
    at the default home, down / horizontal = 2), a roll error of 1 deg reads as a heading
    error of about 2 deg. The innovation is ``g(b_measured) - g(b_predicted)``, with the
    predicted field ``b = R{q (x) q{dtheta}}^T m = b_est + [b_est]x dtheta`` (Sola 2017,
    eq. 185, the rotation's first order), and ``g(b_predicted)`` the estimate's yaw for the
    model field; so ``H = grad g(b_est)^T [b_est]x`` (one row, three columns: states 6-8).
    """
    w, x, y, z = q
    mn, me, md = field_ned
    # b = R^T m (rows of R^T: the body axes in NED)
    bx = (1.0 - 2.0 * (y * y + z * z)) * mn + 2.0 * (x * y + w * z) * me + 2.0 * (x * z - w * y) * md
    by = 2.0 * (x * y - w * z) * mn + (1.0 - 2.0 * (x * x + z * z)) * me + 2.0 * (y * z + w * x) * md
    bz = 2.0 * (x * z + w * y) * mn + 2.0 * (y * z - w * x) * me + (1.0 - 2.0 * (x * x + y * y)) * md
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    y1 = cr * by - sr * bz
    x2 = cp * bx + sp * (sr * by + cr * bz)
    n2 = x2 * x2 + y1 * y1
    # grad g = -(x2 grad y1 - y1 grad x2) / n2, grad y1 = (0, cr, -sr), grad x2 = (cp, sp sr, sp cr)
    gx = y1 * cp / n2
    gy = -(x2 * cr - y1 * sp * sr) / n2
    gz = -(-x2 * sr - y1 * sp * cr) / n2
    # g^T [b]x = (b x g)^T... as a row: (g . [b]x)_j = sum_i g_i [b]x_ij
    return [gy * bz - gz * by, gz * bx - gx * bz, gx * by - gy * bx]


def _gated_update(covariance: Any, nominal: Nominal, pht: Any, variance: float, y: float,
                  gate_sigma: float) -> tuple[float, bool, Any, Nominal]:
    """One scalar measurement's gate and update: its test ratio y^2 / (gate^2 S), and,
    when it passes (ratio <= 1), the fused covariance and the corrected nominal state."""
    ratio = y * y / (gate_sigma * gate_sigma * variance)
    accepted = ratio <= 1.0
    if accepted:
        covariance, dx = cov.fuse(covariance, pht, variance, y)
        nominal = inject(nominal, dx)
    return ratio, accepted, covariance, nominal
