"""The IMU's samples are means over the sample interval (sim.imu_interval, docs/sensors.md):
what an integrating IMU delivers, the ground's stop at a touchdown included, and what the
filter's prediction (hexlink.estimation.nominal.propagate) integrates back exactly.

Each physics test fails with an instantaneous sample (the specific force and body rates
of the state at the sample's time): at a touchdown it reads the vehicle at rest, never the
stop; under an angular acceleration it reads the rate at the interval's end.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hexlink.airframe import load_airframe
from hexlink.estimation.nominal import Nominal, propagate
from hexlink.geometry import euler_to_quat, quat_multiply, quat_rotate
from hexlink.sensor_spec import load_sensor_spec
from hexlink.state import VehicleState
from sim import omni_hex, planar_hex
from sim.imu_interval import interval_means, rotation_vector
from sim.plant_model import PlantModel
from sim.sensors import SensorSuite

IDEAL = load_sensor_spec("ideal")
RATIO = 4  # physics steps per control step: 1 kHz physics, 250 Hz IMU
ZERO = (0.0, 0.0, 0.0)


def ideal_rotors(name: str):
    return dataclasses.replace(load_airframe(name), motor_time_constant_s=0.0)


def fly(plant: PlantModel, thrusts, periods: int):
    """(state, IMU sample) of every control period, the plant sampled by ideal sensors."""
    suite = SensorSuite(IDEAL, 0, gravity_mps2=plant.airframe.gravity_mps2)
    out = []
    for _ in range(periods):
        state = plant.vehicle_state()
        out.append((state, suite.step(state, plant.specific_force_body()).imu))
        plant.advance(thrusts, RATIO)
    return out


def predicted_velocity(start: VehicleState, imu) -> tuple[float, ...]:
    """The filter's velocity after one sample, predicted from the true state at the
    interval's start with no biases."""
    nominal = Nominal(start.position_ned_m, start.velocity_ned_mps, start.quaternion, ZERO, ZERO, 0.0)
    return propagate(nominal, imu.accel_mps2, imu.gyro_radps, imu.time_s - start.time_s, 9.81)[0].velocity_ned_mps


def touchdown(name: str) -> tuple[PlantModel, list]:
    """A tilted vehicle sinking at 1.5 m/s and sliding at 2 m/s onto the ground on idling
    rotors: it lands (stops, levels) within one physics step."""
    airframe = ideal_rotors(name)
    weight = airframe.mass_kg * airframe.gravity_mps2
    if name == "planar-hex":
        x = planar_hex.initial_state((0.0, 0.0, -1.0), yaw_rad=0.6)
        x[1], x[3], x[5], x[8], x[10] = 2.0, -0.5, 1.5, 0.04, -0.03  # vn, ve, vd, pitch, roll
    else:
        x = omni_hex.initial_state((0.0, 0.0, -1.0), yaw=0.6)
        q = quat_multiply(x[6:10], euler_to_quat(-0.03, 0.04, 0.0))
        x[3], x[4], x[5], x[6:10] = 2.0, -0.5, 1.5, list(q)
    plant = PlantModel(airframe, state=x)
    thrusts = [0.3 * weight / 6] * 6 if name == "planar-hex" else [0.15 * weight, 0.15 * weight, 0, 0, 0, 0]
    return plant, fly(plant, thrusts, 150)


@pytest.mark.parametrize("name", ["planar-hex", "omni-hex"])
def test_at_touchdown_the_sample_holds_the_stop(name):
    """The interval in which the ground stops the vehicle: the sample, integrated as the
    filter integrates it from the true state, gives the true velocity change (the stop);
    an instantaneous sample would give the vehicle at rest, 1.5 m/s short."""
    _, run = touchdown(name)
    index = next(k for k, (s, _) in enumerate(run) if s.position_ned_m[2] == 0.0)
    assert 10 < index < len(run) - 10
    before, _ = run[index - 1]
    landed, imu = run[index]
    assert before.velocity_ned_mps[2] > 1.5 and landed.velocity_ned_mps == ZERO
    assert predicted_velocity(before, imu) == pytest.approx(ZERO, abs=1e-9)
    # The stop is a push of about v / T up the body's z: a large upward specific force.
    assert imu.accel_mps2[2] < -300.0
    # The planar plant levels a landed vehicle: that is in the delta-angle, the rotation from
    # the tilt to level (the omni plant keeps the attitude).
    turned = np.linalg.norm(np.array(imu.gyro_radps) * (landed.time_s - before.time_s))
    assert turned == pytest.approx(math.hypot(0.04, 0.03) if name == "planar-hex" else 0.0, rel=0.05, abs=1e-12)
    # Every later sample: at rest, the ground's push, R^T (0, 0, -g).
    q = landed.quaternion
    push = quat_rotate((q[0], -q[1], -q[2], -q[3]), (0.0, 0.0, -9.81))
    for _, later in run[index + 1:]:
        assert later.accel_mps2 == pytest.approx(push, abs=1e-9)
        assert later.gyro_radps == pytest.approx(ZERO, abs=1e-12)


@pytest.mark.parametrize("name", ["planar-hex", "omni-hex"])
def test_ideal_samples_dead_reckon_the_truth_through_a_touchdown(name):
    """The filter's prediction alone, started on the truth and fed the ideal sensors'
    samples (through the landing): its velocity and attitude stay the truth's to rounding,
    its position to the trapezoid's error (at the stop, which the trapezoid spreads over the
    interval, at most half the interval's travel: 8 mm at 4 m/s)."""
    _, run = touchdown(name)
    start = run[0][0]
    nominal = Nominal(start.position_ned_m, start.velocity_ned_mps, start.quaternion, ZERO, ZERO, 0.0)
    t = start.time_s
    for truth, imu in run[1:]:
        nominal = propagate(nominal, imu.accel_mps2, imu.gyro_radps, imu.time_s - t, 9.81)[0]
        t = imu.time_s
        assert nominal.velocity_ned_mps == pytest.approx(truth.velocity_ned_mps, abs=1e-9)
        assert np.linalg.norm(rotation_vector(truth.quaternion, nominal.quaternion)) < 1e-9
        assert nominal.position_ned_m == pytest.approx(truth.position_ned_m, abs=1e-2)


def test_under_an_angular_acceleration_the_rate_is_the_intervals_mean():
    """A planar hex spun up in yaw from rest (alternate rotors pushing harder, no roll or
    pitch moment): the gyro's z sample is the yaw turned over the interval over its
    length, half an interval's acceleration below the rate at its end."""
    airframe = ideal_rotors("planar-hex")
    w = airframe.mass_kg * airframe.gravity_mps2 / 6
    plant = PlantModel(airframe, state=planar_hex.initial_state((0.0, 0.0, -30.0)))
    thrusts = [1.3 * w, 0.7 * w] * 3
    run = fly(plant, thrusts, 60)
    previous = None
    for state, imu in run[1:]:
        if previous is not None:
            dt = state.time_s - previous.time_s
            turned = rotation_vector(previous.quaternion, state.quaternion)
            assert imu.gyro_radps == pytest.approx(tuple(c / dt for c in turned), abs=1e-12)
            mean = 0.5 * (previous.body_rates_radps[2] + state.body_rates_radps[2])
            assert imu.gyro_radps[2] == pytest.approx(mean, rel=1e-4)
            lag = state.body_rates_radps[2] - imu.gyro_radps[2]
            assert lag == pytest.approx(0.5 * (state.body_rates_radps[2] - previous.body_rates_radps[2]), rel=1e-3)
            assert abs(lag) > 1e-4
        previous = state


@pytest.mark.parametrize("name", ["planar-hex", "omni-hex"])
def test_in_a_steady_climb_the_sample_is_the_thrust_over_the_mass(name):
    airframe = ideal_rotors(name)
    weight = airframe.mass_kg * airframe.gravity_mps2
    if name == "planar-hex":
        plant = PlantModel(airframe, state=planar_hex.initial_state((0.0, 0.0, -20.0)))
        thrusts = [1.25 * weight / 6] * 6
    else:
        plant = PlantModel(airframe, state=omni_hex.initial_state((0.0, 0.0, -20.0)))
        thrusts = [0.625 * weight, 0.625 * weight, 0, 0, 0, 0]
    run = fly(plant, thrusts, 10)
    for state, imu in run[1:]:
        # Climbing slowly, the drag is tiny: thrust / m along -z.
        assert imu.accel_mps2 == pytest.approx((0.0, 0.0, -1.25 * airframe.gravity_mps2), rel=1e-4, abs=1e-9)
        assert imu.gyro_radps == pytest.approx(ZERO, abs=1e-12)


def exp_so3(v: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(v))
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]) / angle
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


def dcm_to_quat(r: np.ndarray) -> tuple[float, float, float, float]:
    w = 0.5 * math.sqrt(1.0 + r[0, 0] + r[1, 1] + r[2, 2])
    return (w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w))


@pytest.mark.parametrize("rate", [(0.0, 0.0, 1.0), (0.4, -0.7, 1.5), (3.0, 0.0, 0.0)])
def test_in_a_steady_turn_the_means_are_the_body_rate_and_force(rate):
    """Constant body rate w and constant body specific force f (a coordinated turn: the
    force turns with the body). The velocity change over T is R0 J f T + g T with
    J = int_0^T Exp(w s) ds / T in closed form; the sample gives w exactly and f to
    (|w| T)^2 / 24 of it."""
    w = np.array(rate)
    f = np.array([1.2, -0.6, -10.4])
    r0 = exp_so3(np.array([0.1, -0.2, 0.9]))
    g = np.array([0.0, 0.0, 9.81])
    for dt in (0.004, 0.02):
        angle = float(np.linalg.norm(w)) * dt
        k = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]) / np.linalg.norm(w)
        j = (np.eye(3) * dt + (1 - math.cos(angle)) / np.linalg.norm(w) * k
             + (dt - math.sin(angle) / np.linalg.norm(w)) * k @ k)
        v0 = np.array([3.0, -1.0, 0.5])
        v1 = v0 + r0 @ j @ f + g * dt
        r1 = r0 @ exp_so3(w * dt)
        force, gyro = interval_means(dcm_to_quat(r0), tuple(v0), dcm_to_quat(r1), tuple(v1), dt, 9.81)
        assert gyro == pytest.approx(tuple(w), rel=1e-9, abs=1e-9)
        assert np.linalg.norm(np.array(force) - f) <= (angle * angle / 24 + 1e-9) * np.linalg.norm(f)
