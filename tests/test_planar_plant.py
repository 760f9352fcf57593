"""Physics of the seed 000 plant (sim/planar_hex.py): hover, free fall, ground, geometry."""

import math

import numpy as np
import pytest

from hexlink.airframe import PlanarHexParams
from hexlink.geometry import quat_to_euler
from sim import planar_hex
from sim.wind import Wind

PARAMS = PlanarHexParams()
CONFIG = planar_hex.PlanarPlantConfig(PARAMS)
DT = 0.001


def fly(x, thrusts, seconds, config=CONFIG):
    for k in range(round(seconds / DT)):
        x = planar_hex.step(k * DT, x, thrusts, config, DT)
    return x


def test_hover_needs_mg_over_six_per_motor():
    hover = PARAMS.hover_thrust_n
    assert hover == pytest.approx(6.0 * 9.81 / 6.0)
    dx = planar_hex.derivative(0.0, planar_hex.initial_state((0, 0, -10)), [hover] * 6, CONFIG)
    assert max(abs(v) for v in dx) < 1e-12
    x = fly(planar_hex.initial_state((0, 0, -10)), [hover] * 6, 5.0)
    assert x[4] == pytest.approx(-10.0, abs=1e-9)  # still at 10 m after 5 s


def test_more_thrust_climbs_and_less_sinks():
    hover = PARAMS.hover_thrust_n
    up = planar_hex.derivative(0.0, planar_hex.initial_state((0, 0, -10)), [hover * 1.1] * 6, CONFIG)
    down = planar_hex.derivative(0.0, planar_hex.initial_state((0, 0, -10)), [hover * 0.9] * 6, CONFIG)
    assert up[5] == pytest.approx(-0.981)  # NED: negative down-acceleration is up
    assert down[5] == pytest.approx(0.981)


def test_free_fall_accelerates_at_g_and_drag_slows_it():
    dx = planar_hex.derivative(0.0, planar_hex.initial_state((0, 0, -100)), [0.0] * 6, CONFIG)
    assert dx[5] == pytest.approx(9.81)  # at rest: exactly g
    x = fly(planar_hex.initial_state((0, 0, -100)), [0.0] * 6, 1.0)
    # Then quadratic drag along body z: v(t) = sqrt(g m / c) tanh(t sqrt(g c / m)).
    c = -0.5 * PARAMS.air_density_kgpm3 * PARAMS.force_coeff_z * PARAMS.area_z_m2
    m, g = PARAMS.mass_kg, PARAMS.gravity_mps2
    expected = math.sqrt(g * m / c) * math.tanh(math.sqrt(g * c / m))
    assert x[5] == pytest.approx(expected, rel=1e-9)
    assert 9.7 < x[5] < 9.81


def test_ground_holds_a_landed_vehicle_and_lets_it_go():
    x = planar_hex.initial_state()
    x = fly(x, [PARAMS.hover_thrust_n * 0.5] * 6, 2.0)
    assert x[4] == 0.0 and x[5] == 0.0  # neither sinks nor moves
    x = fly(planar_hex.initial_state((0, 0, -1)), [0.0] * 6, 2.0)  # dropped from 1 m
    assert x[4] == 0.0 and x[5] == 0.0
    x = fly(x, [PARAMS.hover_thrust_n * 1.2] * 6, 1.0)
    assert x[4] < -0.5  # enough thrust lifts it off


def test_eq34_moments_match_the_motor_positions():
    """U2..U4 of eq. 3/34 equal r x F of motors at 30 + 60 (i - 1) deg (erratum 6)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        thrusts = rng.uniform(0, 25, 6)
        _, u2, u3, u4 = planar_hex.motor_moments(thrusts, PARAMS)
        roll = pitch = 0.0
        for i, t in enumerate(thrusts):
            az = math.radians(30 + 60 * i)
            x, y = PARAMS.arm_m * math.cos(az), PARAMS.arm_m * math.sin(az)
            # Force (0, 0, -t) in FRD at (x, y, 0): moment = (-y t, x t, 0).
            roll += -y * t
            pitch += x * t
        assert u4 == pytest.approx(roll)
        assert u3 == pytest.approx(pitch)
        assert u2 == pytest.approx(PARAMS.yaw_moment_arm_m * sum(t * (-1) ** i for i, t in enumerate(thrusts)))


def test_positive_pitch_moment_raises_the_nose():
    hover = PARAMS.hover_thrust_n
    front_heavy = [hover + 1, hover, hover - 1, hover - 1, hover, hover + 1]  # motors 1, 6 forward
    x = fly(planar_hex.initial_state((0, 0, -50)), front_heavy, 0.2)
    roll, pitch, _ = quat_to_euler(planar_hex.to_vehicle_state(0.2, x).quaternion)
    assert pitch > 0.05 and abs(roll) < 1e-6


def test_tilted_thrust_accelerates_the_way_the_vehicle_leans():
    x = planar_hex.initial_state((0, 0, -50))
    x[8] = math.radians(-10)  # nose down
    dx = planar_hex.derivative(0.0, x, [PARAMS.hover_thrust_n] * 6, CONFIG)
    assert dx[1] > 1.5  # north
    x = planar_hex.initial_state((0, 0, -50))
    x[10] = math.radians(10)  # right wing down
    dx = planar_hex.derivative(0.0, x, [PARAMS.hover_thrust_n] * 6, CONFIG)
    assert dx[3] > 1.5  # east


def test_drag_opposes_airspeed_in_any_direction():
    """Reading 16: quadratic drag on body airspeed, whatever the direction of flight."""
    for vel in [(5, 0, 0), (-5, 0, 0), (0, 5, 0), (0, 0, -5), (3, -4, 2)]:
        x = planar_hex.initial_state((0, 0, -50))
        x[1], x[3], x[5] = vel
        dx = planar_hex.derivative(0.0, x, [PARAMS.hover_thrust_n] * 6, CONFIG)
        acc = np.array([dx[1], dx[3], dx[5]])
        assert float(acc @ np.array(vel)) < 0.0
    # A wind is airspeed too: a vehicle at rest in a north wind is pushed north.
    windy = planar_hex.PlanarPlantConfig(PARAMS, Wind((5.0, 0.0, 0.0)))
    dx = planar_hex.derivative(0.0, planar_hex.initial_state((0, 0, -50)), [PARAMS.hover_thrust_n] * 6, windy)
    assert dx[1] > 0.0


def test_nan_or_excess_thrust_is_clamped_to_the_motor_limits():
    x = planar_hex.step(0.0, planar_hex.initial_state((0, 0, -50)), [math.nan, 1e6, -5, 10, 10, 10], CONFIG, DT)
    assert all(math.isfinite(v) for v in x)


def test_vehicle_state_round_trips_euler_rates():
    from hexlink.geometry import body_rates_to_euler_rates

    x = [1, 2, 3, 4, -5, 6, 0.3, 0.2, -0.2, 0.1, 0.25, -0.3]
    state = planar_hex.to_vehicle_state(1.5, x)
    roll, pitch, yaw = quat_to_euler(state.quaternion)
    assert (roll, pitch, yaw) == pytest.approx((0.25, -0.2, 0.3), abs=1e-12)
    rates = body_rates_to_euler_rates(roll, pitch, *state.body_rates_radps)
    assert rates == pytest.approx((-0.3, 0.1, 0.2), abs=1e-12)
    assert state.position_ned_m == (1, 3, -5) and state.velocity_ned_mps == (2, 4, 6)


def test_a_vehicle_holding_in_steady_wind_leans_into_it_by_the_drag_angle():
    """Hover in an 8 m/s wind towards the east: eq. 1's drag on the body's y airspeed pushes
    east with 1/2 rho C_y S_y w^2, and the thrust must tilt west by atan(drag / m g)."""
    from hexlink.flight_plan import Waypoint
    from sim.closed_loop import RunConfig, fly_planar

    w = 8.0
    drag_n = -0.5 * PARAMS.air_density_kgpm3 * PARAMS.force_coeff_y * PARAMS.area_y_m2 * w * w
    wps = [Waypoint((0.0, 0.0, -5.0), hold_s=30.0), Waypoint((0.0, 0.0, -5.5))]
    trace = fly_planar(wps, "path", PARAMS, RunConfig(wind=Wind((0.0, w, 0.0)))).trace
    window = [i for i, t in enumerate(trace.time_s) if 20.0 <= t < 30.0]  # the integral has settled
    roll = sum(trace.euler_rad[i][0] for i in window) / len(window)
    assert roll == pytest.approx(-math.atan(drag_n / (PARAMS.mass_kg * PARAMS.gravity_mps2)), rel=0.01)
    assert max(abs(trace.position_ned_m[i][1]) for i in window) < 0.01  # and holds its position
