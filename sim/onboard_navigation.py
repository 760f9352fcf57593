"""The in-process runner's navigation: sensors on the plant, the filter on the companion's
side, and how far the estimate is from the truth (``hexsim run --state estimate``, issue 13).

:class:`OnboardNavigation` stands where the plant link stands in the SITL pair: each control
period the plant's sensor models (:class:`sim.sensors.SensorSuite`) measure the true state,
the samples take the values MAVLink would carry (float32 in HIL_SENSOR, degE7 / mm / cm in
HIL_GPS: :func:`hexlink.sensor_link.as_carried`), and the companion's filter
(:class:`hexlink.estimation.stage.EstimationStage`) turns them into the state the controller
flies on. The truth still goes to the judge, which measures the flight on the true track.

Before the flight, :meth:`OnboardNavigation.align` keeps the vehicle on the ground with its
motors off until the filter is ready to arm (as a vehicle's arming check would), so a run
starts on an aligned filter; the flight's clock starts after it.

:class:`~sim.estimate_errors.EstimateErrors` accumulates the estimate's error against the
truth at every control step of the flight: RMS of the horizontal and vertical position, the
velocity, roll / pitch and yaw (the issue's accuracy figures).
"""

from __future__ import annotations

from hexlink.errors import HexlinkError
from hexlink.estimation.health import vertical_sigma_m
from hexlink.estimation.memory import EskfMemory
from hexlink.estimation.stage import EstimationStage, SensorFrame
from hexlink.sensor_link import as_carried
from hexlink.sensor_spec import SensorSpec
from hexlink.state import VehicleState
from sim.estimate_errors import EstimateErrors
from sim.plant_model import PlantModel
from sim.sensors import SensorSuite

__all__ = ["AlignmentError", "EstimateErrors", "OnboardNavigation"]

_MAX_ALIGNMENT_S = 60.0  # a filter not ready after a minute on the ground never will be


class AlignmentError(HexlinkError):
    """The filter did not become ready to arm on the ground (one sentence with its reasons)."""


class OnboardNavigation:
    """Sensors and filter for one in-process run (module docstring).

    ``spec`` the sensors, ``seed`` their noise, ``home`` the geodetic origin (lat deg, lon
    deg, alt m AMSL) the GPS and the filter share, ``control_period_s`` the IMU period,
    ``gravity_mps2`` the plant's (the IMU's samples are the velocity change less gravity's
    part over each period: :mod:`sim.imu_interval`).
    """

    def __init__(self, spec: SensorSpec, seed: int, home: tuple[float, float, float],
                 control_period_s: float, gps_outages_s: tuple[tuple[float, float], ...] = (),
                 gravity_mps2: float = 9.81) -> None:
        self.suite = SensorSuite(spec, seed, control_rate_hz=1.0 / control_period_s, home=home,
                                 gps_outages_s=gps_outages_s, gravity_mps2=gravity_mps2)
        self.stage = EstimationStage.for_sensors(spec, home, control_period_s)
        self.memory: EskfMemory = self.stage.initial_memory()
        self.errors = EstimateErrors()
        self.alignment_s = 0.0

    def failure(self) -> str | None:
        """The filter's failure verdict now (one sentence), or None while it is healthy."""
        return self.stage.eskf.failure(self.memory)

    @property
    def height_sigma_m(self) -> float:
        """The filter's vertical position 1-sigma now, m (sqrt(P_dd), ESTIMATOR_STATUS's
        pos_vert_accuracy), which the ground-contact band follows."""
        return vertical_sigma_m(self.memory)

    @property
    def position_ned_m(self) -> tuple[float, float, float]:
        """Where the filter believes the vehicle is (NED m about home)."""
        p = self.memory.nominal.position_ned_m
        return (float(p[0]), float(p[1]), float(p[2]))

    def estimate(self, plant: PlantModel, truth: VehicleState) -> VehicleState:
        """One control period: measure ``truth``, filter, and return the estimate."""
        readings = self.suite.step(truth, plant.specific_force_body())
        if readings.imu is None:  # the suite samples its IMU every control step
            raise HexlinkError("the sensor suite gave no IMU sample at a control step")
        frame = SensorFrame(*as_carried(readings.imu, readings.mag, readings.baro, readings.gps))
        self.memory, state = self.stage.step(self.memory, frame)
        return state

    def align(self, plant: PlantModel, steps_per_period: int) -> None:
        """Keep the vehicle on the ground, motors off, until the filter is ready to arm;
        :class:`AlignmentError` if it is not within a minute."""
        start = plant.time_s
        off = [0.0] * 6
        while True:
            self.estimate(plant, plant.vehicle_state())
            ready = self.stage.ready(self.memory)
            if not ready and plant.time_s - start > _MAX_ALIGNMENT_S:
                reasons = "; ".join(self.stage.eskf.ready_to_arm(self.memory))
                raise AlignmentError(f"the navigation filter was not ready to arm after {_MAX_ALIGNMENT_S:g} s "
                                     f"on the ground: {reasons}")
            # The period of the sample that found it ready passes on the ground too: the
            # flight's first state is the next one.
            plant.advance(off, steps_per_period)
            if ready:
                break
        self.alignment_s = plant.time_s - start
