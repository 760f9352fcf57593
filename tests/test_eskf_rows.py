"""The rows the filter fuses: a delayed GPS fix's on the current error state
(hexlink.estimation.delay) and the magnetic heading's (hexlink.estimation.fusion.heading_row):
the first checked against two predictions that start apart by a small error and fly the
same IMU samples over the delay, the second against the derivative of the heading the
filter measures. The flight that needed both (stabilize at full tilt) is in
tests/test_estimate_mode.py.
"""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest

from hexlink.estimation.delay import NO_DELAY, delay_rows
from hexlink.estimation.nominal import Nominal, inject, propagate
from sim.imu_interval import rotation_vector

G = 9.81
DT = 0.004


def error(true: Nominal, estimate: Nominal) -> np.ndarray:
    """The error state true - estimate (p, v, dtheta body, a_b): the first 12 of 16."""
    return np.array([*np.subtract(true.position_ned_m, estimate.position_ned_m),
                     *np.subtract(true.velocity_ned_mps, estimate.velocity_ned_mps),
                     *rotation_vector(estimate.quaternion, true.quaternion),
                     *np.subtract(true.accel_bias_mps2, estimate.accel_bias_mps2)])


def row_times(row, k: int, dx: np.ndarray) -> float:
    return dx[k] + sum(c * dx[j] for j, c in row)


def fly_apart(offsets: list[float], steps: int):
    """(error at the start, error now, the rows): the truth started ``offsets`` off the
    estimate (p, v, dtheta, a_b), both flown on the same samples (hard acceleration, a turn
    in yaw and roll) for ``steps`` IMU periods."""
    estimate = Nominal((1.0, 2.0, -10.0), (4.0, -1.0, 0.5), (0.9, 0.1, -0.2, 0.37), (0.01, -0.02, 0.03),
                       (0.0, 0.0, 0.0), 0.0)
    q = np.array(estimate.quaternion)
    estimate = estimate._replace(quaternion=tuple(q / np.linalg.norm(q)))
    true = inject(estimate, offsets + [0.0] * 4)
    start_error = error(true, estimate)
    accel, gyro = (6.0, -4.0, -13.0), (0.3, -0.2, 0.9)
    history = [estimate]
    for _ in range(steps):
        estimate = propagate(estimate, accel, gyro, DT, G)[0]
        true = propagate(true, accel, gyro, DT, G)[0]
        history.append(estimate)
    v0, v1 = np.array(history[0].velocity_ned_mps), np.array(estimate.velocity_ned_mps)
    displacement = sum(0.5 * (np.array(a.velocity_ned_mps) + np.array(b.velocity_ned_mps)) * DT
                       for a, b in pairwise(history))
    motion = (*displacement, *(v1 - v0))
    return start_error, error(true, estimate), delay_rows(estimate.quaternion, estimate.velocity_ned_mps, motion,
                                                          steps * DT, G)


EPS = 1e-4


@pytest.mark.parametrize("steps", [30, 75])
def test_the_rows_carry_the_error_at_the_time_of_validity_to_now(steps):
    """The truth 1e-4 off in every position, velocity and attitude component: the rows turn
    the error now into the error at the time of validity to second order; the bare current
    error misses it by what the attitude error did to the velocity change (1e-4 rad times
    2-5 m/s)."""
    offsets = [EPS * c for c in (1.0, -2.0, 1.5, 0.7, -1.1, 2.0, 1.3, -0.9, 1.7)] + [0.0] * 3
    start_error, now_error, rows = fly_apart(offsets, steps)
    for k in range(3):
        assert row_times(rows.velocity[k], 3 + k, now_error) == pytest.approx(start_error[3 + k], abs=EPS * 1e-3)
        assert row_times(rows.position[k], k, now_error) == pytest.approx(start_error[k], abs=EPS * 1e-3)
    assert max(abs(now_error[3 + k] - start_error[3 + k]) for k in range(3)) > EPS * 0.1


@pytest.mark.parametrize("steps", [30, 75])
def test_the_accelerometer_bias_rows_to_the_turn_over_the_delay(steps):
    """The truth's accelerometer bias 1e-4 off: its velocity effect, tau R da_b, is taken
    with the current attitude, so it is right to the body's turn over the delay (0.12 s x
    1 rad/s: about a tenth of it at 75 steps)."""
    offsets = [0.0] * 9 + [EPS * c for c in (-1.2, 0.8, 1.4)]
    start_error, now_error, rows = fly_apart(offsets, steps)
    tau = steps * DT
    for k in range(3):
        assert row_times(rows.velocity[k], 3 + k, now_error) == pytest.approx(start_error[3 + k],
                                                                               abs=0.5 * tau * tau * 2 * EPS)
        assert now_error[3 + k] != pytest.approx(start_error[3 + k], abs=0.5 * tau * EPS)


def test_no_delay_no_rows():
    assert delay_rows((1.0, 0.0, 0.0, 0.0), (1.0, 2.0, 3.0), (0.1, 0.2, 0.3, 0.0, 0.0, 0.0), 0.0, G) == NO_DELAY


def test_at_rest_the_rows_are_the_tilts_and_the_bias():
    """Hovering still for the delay: the specific force's velocity change is -g tau up, so
    a tilt error about north turns it east (d v_e(t_v) = d v_e(t) - g tau phi_n), yaw not at
    all; the position's rows are -tau on the velocity and -1/2 g tau^2 times the tilt."""
    tau = 0.12
    rows = delay_rows((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), tau, G)
    v_east = dict(rows.velocity[1])
    assert v_east[6] == pytest.approx(-G * tau) and v_east[7] == 0.0 and v_east[8] == 0.0
    assert v_east[10] == pytest.approx(tau)
    p_east = dict(rows.position[1])
    assert p_east[4] == -tau
    assert p_east[6] == pytest.approx(-0.5 * G * tau * tau + G * tau * tau)  # [dp_sf]x - tau [dv_sf]x
    assert dict(rows.velocity[2])[6] == 0.0 and math.isclose(dict(rows.velocity[2])[11], tau)


# --- the heading's row ------------------------------------------------------------------------


def _body_field(q, field):
    from hexlink.estimation.nominal import dcm_rows
    r = np.array(dcm_rows(q)).reshape(3, 3)
    return tuple(r.T @ np.array(field))


@pytest.mark.parametrize("euler", [(0.0, 0.0, 0.4), (0.2, 0.45, 1.1), (-0.5, -0.3, -2.8), (0.05, 0.6, 3.0)])
def test_the_heading_row_is_the_measured_headings_derivative(euler):
    """The heading measured from the field levelled with the estimate's roll and pitch, as
    the attitude error moves the field the magnetometer sees: its derivative is the row
    (to 1e-5), and it has tilt columns wherever the field dips (a roll error reads as a
    heading error), which a row along the yaw alone does not have."""
    from hexlink.estimation.fusion import heading_row
    from hexlink.estimation.nominal import (
        _times_normalized,
        quat_from_rotation_vector,
        tilt_compensated_yaw,
    )
    from hexlink.geometry import euler_to_quat, quat_to_euler

    declination, inclination, strength = math.radians(3.0), math.radians(63.5), 0.48
    field = (strength * math.cos(inclination) * math.cos(declination),
             strength * math.cos(inclination) * math.sin(declination), strength * math.sin(inclination))
    q = euler_to_quat(*euler)
    roll, pitch, yaw = quat_to_euler(q)
    row = heading_row(q, roll, pitch, field)
    assert tilt_compensated_yaw(_body_field(q, field), roll, pitch, declination) == pytest.approx(yaw, abs=1e-12)
    h = 1e-6
    for j in range(3):
        d = [0.0, 0.0, 0.0]
        d[j] = h
        moved = _times_normalized(q, quat_from_rotation_vector(*d))
        slope = (tilt_compensated_yaw(_body_field(moved, field), roll, pitch, declination) - yaw) / h
        assert row[j] == pytest.approx(slope, abs=1e-5)
    # A rotation about the vertical is all heading; about the body's x (a roll) it reads as
    # about tan(dip) = 2 times its size in the heading's direction.
    vertical = np.array(_body_field(q, (0.0, 0.0, 1.0)))
    assert float(np.dot(row, vertical)) == pytest.approx(1.0, abs=1e-9)
    assert np.linalg.norm(row) > 1.5


# --- a clipped sample ------------------------------------------------------------------------


def test_a_clipped_sample_makes_the_velocity_uncertain_by_the_rail():
    """A touchdown's stop beyond the accelerometer's 16 g (docs/sensors.md): the clipped
    axis's velocity variance grows by (range dt)^2, so the next GPS velocity is inside its
    gate; an unclipped sample of the same size less adds only the process noise. The gyro
    likewise on the attitude."""
    import eskf_flights

    from hexlink.estimation.filter import Eskf
    from hexlink.estimation.settings import EskfSettings
    from hexlink.measurements import ImuSample

    flight = eskf_flights.make_flight("hover", 4.0, seed=2)
    memory = eskf_flights.fly(flight).memories[-1]
    eskf = Eskf(eskf_flights.ORIGIN, EskfSettings())
    t = memory.time_s + 0.004
    rail = EskfSettings().accel_range_mps2
    inside = eskf.predict(memory, ImuSample(t, (0.0, 0.0, -0.99 * rail), (0.0, 0.0, 0.0)))
    beyond = eskf.predict(memory, ImuSample(t, (0.0, 0.0, -5.0 * rail), (0.0, 0.0, 40.0)))
    grown = np.diag(beyond.covariance) - np.diag(inside.covariance)
    assert beyond.accel_clipped == inside.accel_clipped + 1
    level_down = abs(np.array(beyond.covariance)[5, 5] - np.array(inside.covariance)[5, 5])
    assert level_down == pytest.approx((rail * 0.004) ** 2, rel=0.05)  # body z is down, the hover level
    assert grown[8] == pytest.approx((EskfSettings().gyro_range_radps * 0.004) ** 2, rel=0.05)
    assert abs(grown[3]) < 1e-3 * level_down and abs(grown[6]) < 1e-3 * grown[8]
