"""The filter's health as a ground station and the vehicle's checks read it: the
ESTIMATOR_STATUS figures and flags, the reasons it is not ready to arm, and the failure
verdict the vehicle turns into a land failsafe.

Flags (MAVLink ESTIMATOR_STATUS_FLAGS, what PX4 reports):

* ATTITUDE: aligned (tilt and heading), not failed;
* VELOCITY_HORIZ / VELOCITY_VERT: a GPS velocity or position (horizontal; or a height,
  vertical) fused within ``no_aid_timeout_s``;
* POS_HORIZ_REL / POS_HORIZ_ABS: GPS aiding, or dead reckoning within ``no_aid_timeout_s``
  of the last GPS fusion (the GPS is an absolute reference, so both or neither);
* POS_VERT_ABS: a height (barometer or GPS) fused within ``no_aid_timeout_s``;
* CONST_POS_MODE: no horizontal aiding, the held position is fused instead;
* PRED_POS_HORIZ_REL / PRED_POS_HORIZ_ABS: the last GPS fix passed the quality checks, so
  the filter has (or would start) a position estimate;
* GPS_GLITCH: the last GPS fix's velocity or position was rejected by its gate.

POS_VERT_AGL (no range finder) and ACCEL_ERROR are never set.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hexlink.estimation.covariance import N_STATES
from hexlink.estimation.memory import EskfMemory
from hexlink.estimation.propagation import FilterConstants, in_const_pos_mode

__all__ = [
    "ESTIMATOR_ACCEL_ERROR",
    "ESTIMATOR_ATTITUDE",
    "ESTIMATOR_CONST_POS_MODE",
    "ESTIMATOR_GPS_GLITCH",
    "ESTIMATOR_POS_HORIZ_ABS",
    "ESTIMATOR_POS_HORIZ_REL",
    "ESTIMATOR_POS_VERT_ABS",
    "ESTIMATOR_POS_VERT_AGL",
    "ESTIMATOR_PRED_POS_HORIZ_ABS",
    "ESTIMATOR_PRED_POS_HORIZ_REL",
    "ESTIMATOR_VELOCITY_HORIZ",
    "ESTIMATOR_VELOCITY_VERT",
    "EstimatorStatus",
    "failure",
    "ready_to_arm",
    "status",
    "vertical_sigma_m",
]

# ESTIMATOR_STATUS_FLAGS (MAVLink common.xml)
ESTIMATOR_ATTITUDE = 1
ESTIMATOR_VELOCITY_HORIZ = 2
ESTIMATOR_VELOCITY_VERT = 4
ESTIMATOR_POS_HORIZ_REL = 8
ESTIMATOR_POS_HORIZ_ABS = 16
ESTIMATOR_POS_VERT_ABS = 32
ESTIMATOR_POS_VERT_AGL = 64
ESTIMATOR_CONST_POS_MODE = 128
ESTIMATOR_PRED_POS_HORIZ_REL = 256
ESTIMATOR_PRED_POS_HORIZ_ABS = 512
ESTIMATOR_GPS_GLITCH = 1024
ESTIMATOR_ACCEL_ERROR = 2048


class EstimatorStatus(NamedTuple):
    """ESTIMATOR_STATUS in SI, with the counters and the verdict behind it.

    flags : ESTIMATOR_STATUS_FLAGS bits; vel_ratio, pos_horiz_ratio, pos_vert_ratio (the
    larger of the barometer's and the GPS height's), mag_ratio : the last innovation test
    ratios, y^2 / (gate^2 S), above 1 rejected; pos_horiz_accuracy_m = sqrt(P_nn + P_ee),
    pos_vert_accuracy_m = sqrt(P_dd) (1 sigma, as EKF2's); time_since_gps_s : since the
    last GPS velocity or position fusion (dead reckoning; inf before the first);
    *_rejects : rejections since alignment; failure : the verdict (None: healthy).
    """

    flags: int
    vel_ratio: float
    pos_horiz_ratio: float
    pos_vert_ratio: float
    mag_ratio: float
    pos_horiz_accuracy_m: float
    pos_vert_accuracy_m: float
    time_since_gps_s: float
    gps_pos_rejects: int
    gps_vel_rejects: int
    height_rejects: int
    mag_rejects: int
    gps_quality_rejects: int
    failure: str | None


def _accuracies(memory: EskfMemory) -> tuple[float, float]:
    p = memory.covariance
    horizontal = p.item(0) + p.item(N_STATES + 1)  # P_nn + P_ee (item: a float, no numpy scalar)
    return math.sqrt(horizontal) if horizontal > 0.0 else 0.0, vertical_sigma_m(memory)


def vertical_sigma_m(memory: EskfMemory) -> float:
    """The vertical position 1-sigma, m: sqrt(P_dd) (EKF2's ``epv``, ESTIMATOR_STATUS's
    pos_vert_accuracy), 0 for a non-positive variance."""
    vertical = memory.covariance.item(2 * N_STATES + 2)
    return math.sqrt(vertical) if vertical > 0.0 else 0.0


def _time_since_gps(memory: EskfMemory) -> float:
    return memory.time_s - max(memory.gps_pos.last_fused_s, memory.gps_vel.last_fused_s)


def _finite(x: float) -> bool:
    return not (math.isinf(x) or math.isnan(x))  # math.isfinite, compiled to C


def _finite3(v: tuple[float, float, float]) -> bool:
    return _finite(v[0]) and _finite(v[1]) and _finite(v[2])


def _rejected(what: str, for_s: float, limit_s: float) -> str:
    return f"every {what} has been rejected for {for_s:.1f} s (limit {limit_s:g} s)"


def failure(constants: FilterConstants, memory: EskfMemory) -> str | None:
    """The filter's failure verdict, one sentence, or None while it is healthy (always
    None before alignment): a non-finite state or covariance, a position variance above
    ``max_position_variance_m2``, a sensor whose every measurement has been rejected for
    longer than ``reject_timeout_s``, or dead reckoning (GPS aiding begun, none fused) for
    longer than ``no_aid_timeout_s``. Recomputed from the memory, so it clears when the
    cause does; the vehicle latches the failsafe it leads to."""
    if not memory.alignment.aligned:
        return None
    s = constants.settings
    # The vehicle asks at every control step: each test is written out on plain floats (the
    # compiled build would box and call through Python for a generator, math.isfinite or a
    # three-argument max), and the covariance takes one numpy call where it is finite.
    nominal = memory.nominal
    q0, q1, q2, q3 = nominal.quaternion
    if not (_finite3(nominal.position_ned_m) and _finite3(nominal.velocity_ned_mps) and _finite(q0)
            and _finite(q1) and _finite(q2) and _finite(q3) and _finite3(nominal.accel_bias_mps2)
            and _finite3(nominal.gyro_bias_radps) and _finite(nominal.baro_bias_m)):
        return "the navigation filter's state is no longer finite"
    p = memory.covariance
    # A finite sum has finite terms (an inf or a NaN term makes the sum inf or NaN); only a
    # sum that is not (a NaN, or finite terms that overflow) needs the elementwise test.
    if not _finite(float(p.sum())) and not bool(np.isfinite(p).all()):
        return "the navigation filter's covariance is no longer finite"
    variance = max(max(p.item(0), p.item(N_STATES + 1)), p.item(2 * N_STATES + 2))  # P_nn, P_ee, P_dd
    if variance > s.max_position_variance_m2:
        return (f"the navigation filter's position variance grew to {variance:.3g} m^2, "
                f"above {s.max_position_variance_m2:g}")
    t = memory.time_s
    limit = s.reject_timeout_s
    if t - memory.gps_pos.reject_since_s > limit:
        return _rejected("GPS position", t - memory.gps_pos.reject_since_s, limit)
    if t - memory.gps_vel.reject_since_s > limit:
        return _rejected("GPS velocity", t - memory.gps_vel.reject_since_s, limit)
    if t - memory.baro.reject_since_s > limit:
        return _rejected("barometer height", t - memory.baro.reject_since_s, limit)
    if memory.gps.used:
        dead_reckoning = _time_since_gps(memory)
        if dead_reckoning > s.no_aid_timeout_s:
            return (f"no GPS fused for {dead_reckoning:.1f} s, longer than the dead-reckoning limit "
                    f"of {s.no_aid_timeout_s:g} s")
    return None


def status(constants: FilterConstants, memory: EskfMemory) -> EstimatorStatus:
    """The figures of ESTIMATOR_STATUS and the counters (see the module docstring)."""
    s = constants.settings
    gps = memory.gps
    horizontal, vertical = _accuracies(memory)
    verdict = failure(constants, memory)
    flags = 0
    if memory.alignment.aligned:
        t = memory.time_s
        limit = s.no_aid_timeout_s
        const_pos = in_const_pos_mode(constants, memory)
        numeric_failure = verdict is not None and "no longer finite" in verdict
        gps_recent = gps.used and not const_pos
        height_recent = t - max(memory.baro.last_fused_s, memory.gps_hgt.last_fused_s) <= limit
        if not numeric_failure:
            flags |= ESTIMATOR_ATTITUDE
            if gps_recent:
                flags |= ESTIMATOR_VELOCITY_HORIZ | ESTIMATOR_POS_HORIZ_REL | ESTIMATOR_POS_HORIZ_ABS
            if gps_recent or height_recent:
                flags |= ESTIMATOR_VELOCITY_VERT
            if height_recent:
                flags |= ESTIMATOR_POS_VERT_ABS
        if const_pos:
            flags |= ESTIMATOR_CONST_POS_MODE
        if gps.good:
            flags |= ESTIMATOR_PRED_POS_HORIZ_REL | ESTIMATOR_PRED_POS_HORIZ_ABS
        if gps.glitch:
            flags |= ESTIMATOR_GPS_GLITCH
    baro, hgt = memory.baro.ratio, memory.gps_hgt.ratio
    return EstimatorStatus(flags, memory.gps_vel.ratio, memory.gps_pos.ratio, baro if baro > hgt else hgt,
                           memory.mag.ratio, horizontal, vertical,
                           _time_since_gps(memory) if gps.used else math.inf,
                           memory.gps_pos.rejects, memory.gps_vel.rejects,
                           memory.baro.rejects + memory.gps_hgt.rejects, memory.mag.rejects,
                           gps.quality_rejects, verdict)


def ready_to_arm(constants: FilterConstants, memory: EskfMemory, known_status: EstimatorStatus | None = None
                 ) -> list[str]:
    """Why the estimate is not good enough to arm on, each reason one phrase (as PX4's
    preflight "EKF ..." checks); empty when it is. ``known_status``: :func:`status` of this
    memory, when the caller has it already (the verdict and the figures are taken from it
    instead of computed again)."""
    s = constants.settings
    alignment = memory.alignment
    if not alignment.aligned:
        if alignment.field_samples == 0:
            return ["heading not yet aligned: no magnetometer data"]
        return [f"attitude not yet aligned: keep the vehicle still and level for {s.align_time_s:g} s"]
    reasons: list[str] = []
    st = known_status if known_status is not None else status(constants, memory)
    verdict = st.failure
    if verdict is not None:
        reasons.append(f"navigation filter failed: {verdict}")
    gps = memory.gps
    if s.require_gps and (not gps.used or in_const_pos_mode(constants, memory)):
        if math.isfinite(gps.eph_m) and not gps.good:
            reasons.append(_gps_quality_reason(constants, memory))
        else:
            reasons.append("no usable GPS fix yet")
    if st.pos_horiz_accuracy_m > s.arm_max_eph_m:
        reasons.append(f"horizontal position accuracy {st.pos_horiz_accuracy_m:.1f} m above {s.arm_max_eph_m:g} m")
    if st.pos_vert_accuracy_m > s.arm_max_epv_m:
        reasons.append(f"vertical position accuracy {st.pos_vert_accuracy_m:.1f} m above {s.arm_max_epv_m:g} m")
    # Written out, not a loop over a tuple of tuples: the companion asks at every control step.
    if st.vel_ratio > s.arm_max_vel_ratio:
        reasons.append(_ratio_reason("velocity", st.vel_ratio, s.arm_max_vel_ratio))
    if st.pos_horiz_ratio > s.arm_max_pos_ratio:
        reasons.append(_ratio_reason("horizontal position", st.pos_horiz_ratio, s.arm_max_pos_ratio))
    if st.pos_vert_ratio > s.arm_max_hgt_ratio:
        reasons.append(_ratio_reason("height", st.pos_vert_ratio, s.arm_max_hgt_ratio))
    if st.mag_ratio > s.arm_max_yaw_ratio:
        reasons.append(_ratio_reason("heading", st.mag_ratio, s.arm_max_yaw_ratio))
    return reasons


def _ratio_reason(what: str, ratio: float, limit: float) -> str:
    return f"{what} innovation test ratio {ratio:.2f} above {limit:g}"


def _gps_quality_reason(constants: FilterConstants, memory: EskfMemory) -> str:
    s = constants.settings
    gps = memory.gps
    if gps.eph_m > s.gps_max_eph_m:
        return f"GPS horizontal accuracy {gps.eph_m:.1f} m above {s.gps_max_eph_m:g} m"
    if gps.epv_m > s.gps_max_epv_m:
        return f"GPS vertical accuracy {gps.epv_m:.1f} m above {s.gps_max_epv_m:g} m"
    return "GPS fix not usable (no 3D fix or too few satellites)"
