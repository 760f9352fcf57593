"""The navigation filter's settings: noise densities, gates, initial uncertainties and the
thresholds of its health checks, in one frozen dataclass (issue 13).

Defaults follow PX4's EKF2 parameters (PX4 v1.14 parameter reference), converted where EKF2
states a noise per filter step and this filter wants a spectral density. EKF2 integrates
its IMU into delta angles and velocities at a 100 Hz filter rate and adds
``(EKF2_GYR_NOISE * dt)^2`` of delta-angle variance per step, which is white rate noise of
density ``EKF2_GYR_NOISE * sqrt(dt)``; so 0.015 rad/s becomes 0.0015 rad/s/sqrt(Hz). The
same conversion gives the accelerometer density from EKF2_ACC_NOISE (0.35 m/s^2 -> 0.035
m/s^2/sqrt(Hz)) and the bias random walks from EKF2_GYR_B_NOISE (0.001 rad/s^2 -> 1e-4
rad/s/sqrt(s)) and EKF2_ACC_B_NOISE (0.003 m/s^3 -> 3e-4 m/s^2/sqrt(s)).

Those densities are well above the datasheet figures of the IMUs on Pixhawk boards
(ICM-20602 gyro 0.004 deg/s/sqrt(Hz) = 7e-5 rad/s/sqrt(Hz), accelerometer 100 ug/sqrt(Hz)
= 1e-3 m/s^2/sqrt(Hz); BMI088 gyro 0.014 deg/s/sqrt(Hz), accelerometer 160 ug/sqrt(Hz)), as
EKF2's are: the margin covers vibration, aliasing and the model's own errors
(linearisation, a covariance propagated at half the IMU rate).

The earth's field defaults are the World Magnetic Model's at PX4's default SITL home
(47.3977 N, 8.5456 E, sim.plant.DEFAULT_HOME), rounded: declination +3 deg, inclination
63.5 deg, 0.48 gauss. They must match what the magnetometer sees; the lead ties them to the
sensor models.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hexlink.errors import HexlinkError
from hexlink.pickling import reduce_by_init

__all__ = ["EskfSettings", "EskfSettingsError"]


class EskfSettingsError(HexlinkError):
    """A filter setting that is unknown, not a number, negative or not finite (one sentence)."""


@dataclass(frozen=True)
class EskfSettings:
    """Everything the filter is tuned by; SI units (the name says which), 1-sigma values.

    Noise densities (process noise, continuous time)
        gyro_noise_radps_rthz, accel_noise_mps2_rthz : IMU white noise (EKF2_GYR_NOISE,
            EKF2_ACC_NOISE converted, see the module docstring).
        gyro_bias_noise_radps_rts, accel_bias_noise_mps2_rts : bias random walks
            (EKF2_GYR_B_NOISE, EKF2_ACC_B_NOISE converted).
        baro_bias_noise_m_rts : random walk of the barometer's offset (its slow drift).
    Measurement noise (floors: a receiver's own eph / epv is used when larger)
        gps_pos_noise_m (EKF2_GPS_P_NOISE 0.5), gps_vel_noise_mps (EKF2_GPS_V_NOISE 0.3),
        baro_noise_m (EKF2_BARO_NOISE 3.5), mag_noise_gauss (EKF2_MAG_NOISE 0.05: the
        heading noise is this over the horizontal field, 0.23 rad here, near
        EKF2_HEAD_NOISE 0.3), const_pos_noise_m (the held position of constant-position
        mode before any aiding, on the ground), no_aid_noise_m (EKF2_NOAID_NOISE 10, the
        same after aiding was lost).
    Gates, in standard deviations (EKF2_GPS_P_GATE, EKF2_GPS_V_GATE, EKF2_BARO_GATE 5;
        EKF2_HDG_GATE 2.6).
    Initial uncertainties: position and velocity, tilt (EKF2_ANGERR_INIT 0.1 rad), yaw,
        accelerometer bias (EKF2_ABIAS_INIT 0.2), gyro bias (EKF2_GBIAS_INIT 0.1), baro
        offset.
    GPS quality needed to use a fix (EKF2_REQ_EPH 3 m, EKF2_REQ_EPV 5 m, EKF2_REQ_NSATS 6).
    Alignment: ``align_time_s`` of still IMU data (gyro below ``still_gyro_radps``,
        specific force within ``still_accel_mps2`` of gravity).
    Health: ``no_aid_timeout_s`` (EKF2_NOAID_TOUT 5 s) of dead reckoning before the
        filter says it has lost position and fails; ``reject_timeout_s`` of continuous
        rejection of one sensor before it fails; ``max_position_variance_m2`` above which
        the covariance counts as exploding; the arming limits: test ratios
        (COM_ARM_EKF_POS 0.5, COM_ARM_EKF_VEL 0.5, COM_ARM_EKF_HGT 1.0, COM_ARM_EKF_YAW
        0.5) and accuracies (arm_max_eph_m, arm_max_epv_m).
    GPS latency: ``gps_latency_compensation`` compares a fix with the state at its time of
        validity (off: with the current state, for comparison), over ``history_s`` of past
        motion; ``gps_delay_rows`` fuses it with the rows that relate it to the current
        error state through the delay (:mod:`hexlink.estimation.delay`; off: the current
        state's components, for comparison).
    Heading: ``mag_heading_tilt_rows`` fuses the magnetic heading with its full derivative
        on the attitude error, tilt included (:func:`hexlink.estimation.fusion.heading_row`;
        off: along the yaw alone, EKF2's simplification, for comparison).
    Sensor ranges: IMU readings are clipped to them, as the sensor itself saturates
        (ICM-20602 / BMI088 full scale 16 g, 2000 deg/s).
    """

    gyro_noise_radps_rthz: float = 0.0015
    accel_noise_mps2_rthz: float = 0.035
    gyro_bias_noise_radps_rts: float = 1.0e-4
    accel_bias_noise_mps2_rts: float = 3.0e-4
    # A drift of decimetres over minutes (0.3 m, 300 s Gauss-Markov: sigma sqrt(2 / tau)).
    baro_bias_noise_m_rts: float = 0.025
    gps_pos_noise_m: float = 0.5
    gps_vel_noise_mps: float = 0.3
    # The GPS height's noise floor (m) when it is larger than the position's: a height
    # error correlated over a minute, fused five times a second as if white, would carry
    # the filter's height (and the barometer's offset) with it; its white equivalent is
    # larger by sqrt(correlation time x rate) (hexlink.estimation.stage.settings_for). EKF2's
    # default: the position's (EKF2_GPS_P_NOISE).
    gps_hgt_noise_m: float = 0.5
    baro_noise_m: float = 3.5
    mag_noise_gauss: float = 0.05
    const_pos_noise_m: float = 0.5
    no_aid_noise_m: float = 10.0
    gps_pos_gate_sigma: float = 5.0
    gps_vel_gate_sigma: float = 5.0
    baro_gate_sigma: float = 5.0
    heading_gate_sigma: float = 2.6
    init_position_sigma_m: float = 0.5
    init_velocity_sigma_mps: float = 0.5
    init_tilt_sigma_rad: float = 0.1
    init_yaw_sigma_rad: float = 0.25
    init_accel_bias_sigma_mps2: float = 0.2
    init_gyro_bias_sigma_radps: float = 0.1
    # The barometer is the height reference, as EKF2_HGT_REF's default: the filter aligns at
    # home's height with the baro read there, so its offset starts known to its noise, and the
    # GPS's metres of vertical error move it only as fast as the offset can drift.
    init_baro_bias_sigma_m: float = 0.1
    gps_max_eph_m: float = 3.0
    gps_max_epv_m: float = 5.0
    gps_min_satellites: int = 6
    align_time_s: float = 1.0
    still_gyro_radps: float = 0.1
    still_accel_mps2: float = 1.0
    no_aid_timeout_s: float = 5.0
    reject_timeout_s: float = 5.0
    max_position_variance_m2: float = 1.0e6
    arm_max_pos_ratio: float = 0.5
    arm_max_vel_ratio: float = 0.5
    arm_max_hgt_ratio: float = 1.0
    arm_max_yaw_ratio: float = 0.5
    arm_max_eph_m: float = 3.0
    arm_max_epv_m: float = 5.0
    require_gps: bool = True
    gps_latency_compensation: bool = True
    gps_delay_rows: bool = True
    mag_heading_tilt_rows: bool = True
    mag_declination_deg: float = 3.0
    mag_inclination_deg: float = 63.5
    mag_strength_gauss: float = 0.48
    gravity_mps2: float = 9.81
    accel_range_mps2: float = 16.0 * 9.80665
    gyro_range_radps: float = math.radians(2000.0)
    history_s: float = 0.5
    imu_period_s: float = 1.0 / 250.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool):
                continue
            if f.name == "mag_declination_deg":
                ok, wanted = math.isfinite(value), "a finite angle in degrees"
            elif f.name == "mag_inclination_deg":
                ok, wanted = math.isfinite(value) and -90.0 < value < 90.0, "an angle between -90 and 90 degrees"
            else:
                ok, wanted = math.isfinite(value) and value > 0.0, "a finite positive number"
            if not ok:
                raise EskfSettingsError(f"filter setting {f.name} must be {wanted}, not {value!r}.")

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        return reduce_by_init(self)

    @property
    def heading_noise_rad(self) -> float:
        """The magnetometer's heading noise: its noise over the horizontal field (rad)."""
        horizontal = self.mag_strength_gauss * math.cos(math.radians(self.mag_inclination_deg))
        return self.mag_noise_gauss / horizontal

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> EskfSettings:
        """Settings from a mapping (a TOML table): defaults for what it leaves out; an
        unknown key or a value of the wrong kind raises :class:`EskfSettingsError` naming it."""
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in values.items():
            if key not in fields:
                raise EskfSettingsError(f"unknown filter setting {key!r}; known: {', '.join(fields)}.")
            default = fields[key].default
            if isinstance(default, bool):
                if not isinstance(value, bool):
                    raise EskfSettingsError(f"filter setting {key} must be true or false, not {value!r}.")
            elif isinstance(default, int):
                if isinstance(value, bool) or not isinstance(value, int):
                    raise EskfSettingsError(f"filter setting {key} must be a whole number, not {value!r}.")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise EskfSettingsError(f"filter setting {key} must be a number, not {value!r}.")
            else:
                value = float(value)
            kwargs[key] = value
        return cls(**kwargs)
