"""The navigation filter as one value: an error-state (multiplicative) extended Kalman
filter after Sola, "Quaternion kinematics for the error-state Kalman filter" (2017),
fed by the samples of :mod:`hexlink.measurements` (issue 13).

Pure: ``Eskf(settings, origin)`` holds what never changes, every method takes the memory
and a sample and returns the new memory (nothing is written in place, there is no clock:
time is the samples' ``time_s``). The modules behind it: nominal.py (the nominal state on
plain floats), covariance.py (the 16 error states' covariance, numpy), propagation.py
(alignment, prediction, latency history), fusion.py (GPS, barometer, magnetometer),
health.py (ESTIMATOR_STATUS, arming checks, failure verdict). docs/estimation.md says how
they fit.

A typical loop, at the IMU rate::

    memory = eskf.predict(memory, imu)
    if mag is not None: memory = eskf.fuse_mag(memory, mag)
    if baro is not None: memory = eskf.fuse_baro(memory, baro)
    if fix is not None: memory = eskf.fuse_gps(memory, fix)
    state = eskf.to_vehicle_state(memory, imu)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hexlink.estimation import fusion, health, propagation
from hexlink.estimation.memory import EskfMemory
from hexlink.estimation.settings import EskfSettings
from hexlink.measurements import BaroSample, GpsFix, ImuSample, MagSample
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = ["Eskf"]


@dataclass(frozen=True)
class Eskf:
    """The filter: ``settings`` and the geodetic ``origin`` (lat deg, lon deg, alt m AMSL)
    of NED (0, 0, 0), normally home, where the vehicle aligns."""

    origin: tuple[float, float, float]
    settings: EskfSettings = field(default_factory=EskfSettings)
    _constants: propagation.FilterConstants = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        origin = (float(self.origin[0]), float(self.origin[1]), float(self.origin[2]))
        object.__setattr__(self, "_constants", propagation.filter_constants(self.settings, origin))

    def __reduce__(self) -> tuple[type, tuple[Any, ...]]:
        return reduce_by_init(self)

    def initial_memory(self, time_s: float = 0.0) -> EskfMemory:
        """Memory before alignment (level, at the origin), at ``time_s``."""
        return propagation.initial_memory(self._constants, time_s)

    def predict(self, memory: EskfMemory, imu: ImuSample) -> EskfMemory:
        """One IMU sample (alignment until aligned; then the prediction)."""
        return propagation.predict(self._constants, memory, imu)

    def fuse_gps(self, memory: EskfMemory, fix: GpsFix) -> EskfMemory:
        """A GPS fix, compared with the state at its time of validity."""
        return fusion.fuse_gps(self._constants, memory, fix)

    def fuse_baro(self, memory: EskfMemory, baro: BaroSample) -> EskfMemory:
        """A barometer sample (pressure altitude AMSL)."""
        return fusion.fuse_baro(self._constants, memory, baro)

    def fuse_mag(self, memory: EskfMemory, mag: MagSample) -> EskfMemory:
        """A magnetometer sample, fused as a heading."""
        return fusion.fuse_mag(self._constants, memory, mag)

    def status(self, memory: EskfMemory) -> health.EstimatorStatus:
        """ESTIMATOR_STATUS figures, counters and the failure verdict."""
        return health.status(self._constants, memory)

    def ready_to_arm(self, memory: EskfMemory, status: health.EstimatorStatus | None = None) -> list[str]:
        """Why the estimate is not good enough to arm (empty: it is); ``status``: this
        memory's :meth:`status`, if known (not computed again)."""
        return health.ready_to_arm(self._constants, memory, status)

    def failure(self, memory: EskfMemory) -> str | None:
        """The failure verdict (one sentence) or None."""
        return health.failure(self._constants, memory)

    def to_vehicle_state(self, memory: EskfMemory, imu: ImuSample) -> VehicleState:
        """The estimate as the state every controller reads: position, velocity and attitude
        of the nominal state, body rates the gyro reading less the estimated bias, at the
        filter's time."""
        nominal = memory.nominal
        g0, g1, g2 = imu.gyro_radps
        b0, b1, b2 = nominal.gyro_bias_radps
        p0, p1, p2 = nominal.position_ned_m
        v0, v1, v2 = nominal.velocity_ned_mps
        q0, q1, q2, q3 = nominal.quaternion
        return VehicleState(float(memory.time_s), (float(p0), float(p1), float(p2)),
                            (float(v0), float(v1), float(v2)),
                            (float(q0), float(q1), float(q2), float(q3)),
                            (float(g0 - b0), float(g1 - b1), float(g2 - b2)))
