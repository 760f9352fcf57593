"""The navigation filter as one step of the control path: sensor samples in, the state a
controller flies out (issue 13, ``--state estimate``).

The in-process runner, the companion and replay all take the filter through
:class:`EstimationStage`, so a flight flown on the estimate is the same flight in each of
them: one control period's samples (the IMU sample, and the magnetometer, barometer and GPS
samples that came with it) are fed in a fixed order (IMU prediction, then magnetometer,
barometer, GPS), and the estimate at the IMU sample's time is what the controller reads.

:func:`settings_for` ties the filter to the sensors it is told of (the sensor spec): the
earth's field its magnetometer model was given, and the IMU period. Everything else is
EKF2's tuning (:class:`~hexlink.estimation.settings.EskfSettings`), as a real companion is
tuned from parameters, not from the truth of its sensors.

:class:`NavigationReport` is what the vehicle is told after each step: the filter's
ESTIMATOR_STATUS figures, its reasons not to arm, the latest samples (GPS_RAW_INT,
HIGHRES_IMU) and the count of samples dropped because they were not finite.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from hexlink.estimation.filter import Eskf
from hexlink.estimation.health import EstimatorStatus
from hexlink.estimation.memory import EskfMemory
from hexlink.estimation.settings import EskfSettings
from hexlink.measurements import BaroSample, GpsFix, ImuSample, MagSample
from hexlink.pickling import reduce_by_init
from hexlink.sensor_spec import SensorSpec
from hexlink.state import VehicleState

__all__ = ["STATE_SOURCES", "EstimationStage", "NavigationReport", "SensorFrame", "preamble_tokens", "settings_for",
           "stage_from_tokens"]

STATE_SOURCES = ("truth", "estimate")
"""What a controller may fly on: the plant's true state, or the filter's estimate."""


class SensorFrame(NamedTuple):
    """One control period's samples: the IMU sample (always) and whichever of the others
    arrived with it (None: none this period)."""

    imu: ImuSample
    mag: MagSample | None = None
    baro: BaroSample | None = None
    gps: GpsFix | None = None


class NavigationReport(NamedTuple):
    """What the vehicle learns of the navigation after a step.

    status : the filter's ESTIMATOR_STATUS figures and failure verdict
    arm_problems : why the estimate is not good enough to arm (empty: it is), one clause each
    imu : the last IMU sample; mag, baro, gps : the last of each received (None before one)
    dropped_samples : HIL_SENSOR / HIL_GPS messages dropped for non-finite fields so far
    """

    status: EstimatorStatus
    arm_problems: tuple[str, ...]
    imu: ImuSample
    mag: MagSample | None
    baro: BaroSample | None
    gps: GpsFix | None
    dropped_samples: int = 0


def settings_for(spec: SensorSpec | None, control_period_s: float,
                 base: EskfSettings | None = None) -> EskfSettings:
    """The filter's settings for sensors described by ``spec`` (None: ``base``'s, EKF2's
    defaults): the magnetometer model's declination, inclination and strength, the
    barometer's noise, the IMU's bias random walks where larger than EKF2's, and one IMU
    sample per ``control_period_s``."""
    settings = base or EskfSettings()
    settings = dataclasses.replace(settings, imu_period_s=control_period_s)
    if spec is None:
        return settings
    # The barometer's noise as its datasheet gives it (EKF2_BARO_NOISE is set to the baro
    # fitted, 3.5 m by default for a baro in propeller wash): with EKF2's default the GPS's
    # metres of vertical error would carry the height, as EKF2 with EKF2_HGT_REF = GPS does,
    # where PX4's default height reference is the barometer. The floor keeps a perfect
    # (ideal) baro from making the height covariance singular.
    baro_noise_m = max(spec.baro.noise_m + spec.baro.drift_m, 0.05)
    # The IMU's bias random walks as its datasheet (or the simulation) gives them, where they
    # exceed EKF2's defaults: a filter that believes the bias steadier than it is cannot
    # follow it, and the error goes into the velocity.
    imu, gps = spec.imu, spec.gps
    # The GPS height error is a Gauss-Markov process (correlation_time_s): fused at the fix
    # rate its white equivalent is sigma * sqrt(tau * rate), so the barometer carries the
    # height (PX4's EKF2_HGT_REF = baro) and the GPS only corrects its slow offset.
    correlated = math.hypot(gps.vertical_correlated_m, gps.vertical_white_m)
    gps_hgt_noise_m = max(correlated * math.sqrt(max(gps.correlation_time_s * gps.rate_hz, 1.0)),
                          settings.gps_pos_noise_m)
    return dataclasses.replace(settings, gps_hgt_noise_m=gps_hgt_noise_m, mag_declination_deg=spec.mag.declination_deg,
                               mag_inclination_deg=spec.mag.inclination_deg, mag_strength_gauss=spec.mag.strength_gauss,
                               baro_noise_m=baro_noise_m,
                               accel_bias_noise_mps2_rts=max(settings.accel_bias_noise_mps2_rts,
                                                             imu.accel_bias_walk_mps3_per_rt_hz),
                               gyro_bias_noise_radps_rts=max(settings.gyro_bias_noise_radps_rts,
                                                             imu.gyro_bias_walk_radps2_per_rt_hz))


@dataclass(frozen=True)
class EstimationStage:
    """The filter with its geodetic origin (home) and settings; pure, like the controllers.

    ``step(memory, frame) -> (memory, state)``; :meth:`report` says how it is doing.
    """

    origin: tuple[float, float, float]
    settings: EskfSettings = dataclasses.field(default_factory=EskfSettings)

    def __post_init__(self) -> None:
        lat, lon, alt = self.origin
        object.__setattr__(self, "_eskf", Eskf((float(lat), float(lon), float(alt)), self.settings))

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)

    @classmethod
    def for_sensors(cls, spec: SensorSpec | None, origin: tuple[float, float, float] | Sequence[float],
                    control_period_s: float) -> EstimationStage:
        """The filter a companion flies on with the sensors ``spec`` describes
        (:func:`settings_for`), centred on ``origin`` (the vehicle's home)."""
        lat, lon, alt = origin
        return cls((float(lat), float(lon), float(alt)), settings_for(spec, control_period_s))

    @property
    def eskf(self) -> Eskf:
        return self._eskf  # type: ignore[attr-defined, no-any-return]

    def initial_memory(self, time_s: float = 0.0) -> EskfMemory:
        """The filter before its first sample (not aligned), at ``time_s``."""
        return self.eskf.initial_memory(time_s)

    def step(self, memory: EskfMemory, frame: SensorFrame) -> tuple[EskfMemory, VehicleState]:
        """Take one control period's samples, in the one order every runner uses, and
        return the new memory and the estimate at the IMU sample's time."""
        eskf = self.eskf
        memory = eskf.predict(memory, frame.imu)
        if frame.mag is not None:
            memory = eskf.fuse_mag(memory, frame.mag)
        if frame.baro is not None:
            memory = eskf.fuse_baro(memory, frame.baro)
        if frame.gps is not None:
            memory = eskf.fuse_gps(memory, frame.gps)
        return memory, eskf.to_vehicle_state(memory, frame.imu)

    def ready(self, memory: EskfMemory) -> bool:
        """The estimate is good enough to arm on."""
        return not self.eskf.ready_to_arm(memory)

    def report(self, memory: EskfMemory, frame: SensorFrame, last: NavigationReport | None = None,
               dropped_samples: int = 0) -> NavigationReport:
        """The vehicle's view after ``frame`` (the latest of each sample kind kept from
        ``last``)."""
        eskf = self.eskf
        status = eskf.status(memory)  # the verdict once: the arming checks take it from here
        return NavigationReport(
            status, tuple(eskf.ready_to_arm(memory, status)), frame.imu,
            frame.mag if frame.mag is not None else (last.mag if last is not None else None),
            frame.baro if frame.baro is not None else (last.baro if last is not None else None),
            frame.gps if frame.gps is not None else (last.gps if last is not None else None),
            dropped_samples)


def preamble_tokens(stage: EstimationStage) -> dict[str, str]:
    """What a log's preamble says of the filter a companion flies on, so that replay
    rebuilds it (:func:`stage_from_tokens`): ``state=estimate`` and the settings
    :func:`settings_for` ties to the sensors (floats as repr, read back bit for bit)."""
    s = stage.settings
    return {"state": "estimate",
            "nav_mag": f"{s.mag_declination_deg!r},{s.mag_inclination_deg!r},{s.mag_strength_gauss!r}",
            "nav_baro_noise_m": repr(s.baro_noise_m), "nav_imu_period_s": repr(s.imu_period_s),
            "nav_bias_walks": f"{s.accel_bias_noise_mps2_rts!r},{s.gyro_bias_noise_radps_rts!r}",
            "nav_gps_hgt_noise_m": repr(s.gps_hgt_noise_m)}


def stage_from_tokens(tokens: Mapping[str, str], origin: tuple[float, float, float]) -> EstimationStage | None:
    """The filter a preamble's tokens describe (None: the companion flew on the truth);
    ValueError for tokens that do not read."""
    if tokens.get("state", "truth") != "estimate":
        return None
    declination, inclination, strength = (float(v) for v in tokens["nav_mag"].split(","))
    settings = dataclasses.replace(EskfSettings(), mag_declination_deg=declination, mag_inclination_deg=inclination,
                                   mag_strength_gauss=strength, baro_noise_m=float(tokens["nav_baro_noise_m"]),
                                   imu_period_s=float(tokens["nav_imu_period_s"]))
    if "nav_bias_walks" in tokens:
        accel_walk, gyro_walk = (float(v) for v in tokens["nav_bias_walks"].split(","))
        settings = dataclasses.replace(settings, accel_bias_noise_mps2_rts=accel_walk, gyro_bias_noise_radps_rts=gyro_walk)
    if "nav_gps_hgt_noise_m" in tokens:
        settings = dataclasses.replace(settings, gps_hgt_noise_m=float(tokens["nav_gps_hgt_noise_m"]))
    return EstimationStage(origin, settings)
