"""The planar feed-forward with rotor lag (issue 12 item 1; hexlink/control/backstepping.py
``velocity_response_inverse_lagged``, hexlink/control/path.py "Rotor lag").

With a first-order thrust lag tau the closed velocity loops' inverse gains c2 = tau / k6
(vertical) and c4 = tau / ((1 + k k') k2) (horizontal, on the fourth derivative of
velocity). Checked on the lagging plant (sim/plant_model.py), not on the formula: the
inverse makes the locomotion loop's velocity follow a sine as closely as with ideal rotors,
the ideal-rotor inverse does not; ``path`` tracks its reference better with the lag-aware
plan; its reference waits for rotors spinning up from rest. tau = 0 is the ideal loop.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hexlink.airframe import PlanarHexParams
from hexlink.control import path as path_loop
from hexlink.control.backstepping import (
    LocomotionGains,
    VelocityCommand,
    initial_locomotion_memory,
    locomotion_constants,
    locomotion_step,
    velocity_response_inverse,
    velocity_response_inverse_lagged,
)
from hexlink.control.mixer import desaturate, mixer_matrix
from hexlink.control.path import PathGains, make_path_plan
from hexlink.control.planar import PlanarController
from hexlink.control.route import build_route
from hexlink.flight_plan import Waypoint
from hexlink.metrics import polyline_distance
from hexlink.mission.files import load_mission
from hexlink.navigation import mission_to_waypoints
from sim import planar_hex
from sim.closed_loop import PlantStart, RunConfig, RunStatus, fly_planar
from sim.plant_model import PlantModel
from sim.rotors import ideal_rotors

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
GAINS = LocomotionGains()
LAGGING = PlanarHexParams()  # the airframe's default rotor lag
TAU = LAGGING.motor_time_constant_s
IDEAL = ideal_rotors(LAGGING)
DT = 0.004


def test_the_default_lag_is_the_one_these_figures_are_for():
    assert TAU == 0.05


def test_without_lag_the_inverse_is_the_ideal_one_to_the_bit():
    c1, c2, c3, c4 = velocity_response_inverse_lagged(GAINS, 0.0)
    assert (c1, c2, c3) == velocity_response_inverse(GAINS)
    assert c4 == (0.0, 0.0, 0.0) and c2[2] == 0.0


def test_the_lag_adds_tau_over_k6_and_tau_times_c3():
    c1, c2, c3, c4 = velocity_response_inverse_lagged(GAINS, TAU)
    i1, i2, i3 = velocity_response_inverse(GAINS)
    assert (c1, c2[:2], c3) == (i1, i2[:2], i3)
    assert c2[2] == pytest.approx(TAU / GAINS.k6)
    assert c4[:2] == pytest.approx((TAU * c3[0], TAU * c3[1]))
    assert c4[2] == 0.0


def _hover_plant(model: PlanarHexParams) -> PlantModel:
    """At 50 m, rotors at hover speed (the inverse is about hover)."""
    w0 = math.sqrt(model.hover_thrust_n / model.thrust_coeff_n_per_radps2)
    return PlantModel(model, state=planar_hex.initial_state((0.0, 0.0, -50.0)), rotor_speeds_radps=[w0] * 6)


def _sine_error(model: PlanarHexParams, axis: int, w: float, coefficients, amplitude: float = 0.5) -> float:
    """Largest velocity error (m/s) after the transient when the locomotion loop is fed
    ``v + sum c_n v^(n)`` for ``v = amplitude sin(w t)`` on ``axis``."""
    def derivative(t: float, n: int) -> float:
        return amplitude * w ** n * math.sin(w * t + n * math.pi / 2.0)

    plant = _hover_plant(model)
    memory = initial_locomotion_memory()
    constants = locomotion_constants(GAINS, model)
    rows = mixer_matrix(model)
    worst = 0.0
    while plant.time_s < 16.0:
        state = plant.vehicle_state()
        t = state.time_s
        if t > 8.0:
            worst = max(worst, abs(state.velocity_ned_mps[axis] - derivative(t, 0)))
        v = [0.0, 0.0, 0.0]
        v[axis] = derivative(t, 0) + sum(c[axis] * derivative(t, n + 1) for n, c in enumerate(coefficients))
        out, memory = locomotion_step(state, VelocityCommand(tuple(v), 0.0, 0.0), memory, constants, DT)
        plant.advance(desaturate(out.u1, out.u2, out.u3, out.u4, rows, model.thrust_min_n, model.thrust_max_n), 4)
    return worst


def test_the_lag_aware_inverse_makes_the_horizontal_loop_follow_as_with_ideal_rotors():
    """3 rad/s north: the c4 term removes two thirds of the error the lag adds."""
    lagged = velocity_response_inverse_lagged(GAINS, TAU)
    ideal_error = _sine_error(IDEAL, 0, 3.0, velocity_response_inverse(GAINS))
    without = _sine_error(LAGGING, 0, 3.0, lagged[:3])
    with_c4 = _sine_error(LAGGING, 0, 3.0, lagged)
    assert without > 2.5 * with_c4
    assert with_c4 < 1.25 * ideal_error  # about 0.04 m/s both


def test_the_lag_aware_inverse_makes_the_vertical_loop_follow():
    """8 rad/s down: without c2 = tau / k6 the lag leaves 0.2 m/s, with it 0.02 m/s."""
    lagged = velocity_response_inverse_lagged(GAINS, TAU)
    without = _sine_error(LAGGING, 2, 8.0, lagged[:1])
    with_c2 = _sine_error(LAGGING, 2, 8.0, lagged[:2])
    assert without > 0.15 and with_c2 < 0.03


class _Recorder:
    """A PlanarController that remembers, per step, the vehicle's position and the
    reference the path loop tracks (its second stage with lag, its first without)."""

    def __init__(self, controller: PlanarController):
        self.controller = controller
        self.route = controller.route  # the runner's ground-contact rule reads the route flown
        self.samples: list[tuple[tuple[float, ...], tuple[float, ...]]] = []

    def initial_memory(self, state):
        return self.controller.initial_memory(state)

    def step(self, state, memory, disturbance=None):
        thrusts, memory, info = self.controller.step(state, memory, disturbance)
        guidance = memory.guidance
        tracked = guidance.lag_stage[0] if self.controller._path_plan.motor_tau_s > 0.0 else guidance.smooth[0]
        self.samples.append((state.position_ned_m, tracked))
        return thrusts, memory, info


def _fly_in_air(model_for_controller: PlanarHexParams):
    """Corners and a climb from a hover at 20 m (rotors at speed: no take-off) on the
    lagging plant, with the controller believing ``model_for_controller``."""
    w0 = math.sqrt(LAGGING.hover_thrust_n / LAGGING.thrust_coeff_n_per_radps2)
    start = PlantStart(0, tuple(planar_hex.initial_state((0.0, 0.0, -20.0))), (w0,) * 6)
    legs = [(30.0, 0.0, -20.0), (30.0, 30.0, -20.0), (0.0, 30.0, -35.0), (0.0, 0.0, -20.0)]
    waypoints = [Waypoint(p, seq=i) for i, p in enumerate(legs)]
    recorders = []

    def factory(route):
        recorders.append(_Recorder(PlanarController("path", model_for_controller, route)))
        return recorders[-1]

    result = fly_planar(waypoints, "path", LAGGING, RunConfig(), controller_factory=factory, start=start)
    assert result.status is RunStatus.COMPLETED
    positions, tracked = (np.array(a) for a in zip(*recorders[0].samples))
    return result, positions, tracked


def test_path_tracks_its_reference_better_knowing_the_lag():
    aware, aware_p, aware_ref = _fly_in_air(LAGGING)
    _, naive_p, naive_ref = _fly_in_air(IDEAL)
    error_aware = np.linalg.norm(aware_p - aware_ref, axis=1)
    error_naive = np.linalg.norm(naive_p - naive_ref, axis=1)
    # The rms vehicle-to-reference distance: 9.8 mm knowing the lag, 15.5 mm not.
    assert np.sqrt(np.mean(error_aware ** 2)) < 0.75 * np.sqrt(np.mean(error_naive ** 2))
    assert error_aware.max() < 0.85 * error_naive.max()
    # And it flies closer to the line: 3.7 cm against 5.1 cm.
    vertices = np.array(aware.route.vertices)
    assert polyline_distance(aware_p, vertices).max() < 0.85 * polyline_distance(naive_p, vertices).max()


def test_the_reference_waits_for_rotors_spinning_up_from_rest():
    route = build_route((0.0, 0.0, 0.0), [Waypoint((10.0, 0.0, -10.0))])
    plan = make_path_plan(route, PathGains(), GAINS, TAU)
    # (1 - exp(-t / tau))^2 = 0.95 of a thrust command from rest: 3.68 tau.
    assert plan.spin_up_s == pytest.approx(-TAU * math.log(1.0 - math.sqrt(0.95)))
    assert make_path_plan(route, PathGains(), GAINS).spin_up_s == 0.0
    state = planar_hex.to_vehicle_state(2.0, planar_hex.initial_state())
    memory = path_loop.initial_path_memory(route, state)
    for k in range(1, 60):
        _, memory = path_loop.path_guidance_step(state._replace(time_s=2.0 + k * DT), plan, memory, DT)
        if k * DT < plan.spin_up_s - 1e-9:
            assert memory.p_ref == (0.0, 0.0, 0.0) and memory.v_ref == (0.0, 0.0, 0.0)
    assert memory.v_ref != (0.0, 0.0, 0.0)  # and then it leaves


def test_test1_takes_off_on_the_line_with_the_default_lag():
    """Seed 000 test 1 (a 45 deg climb from the ground): 8.1 cm from the line before the lag
    was known (the vehicle sat on the ground spinning up while the reference left), 2.1 cm
    now (ideal rotors: 3.4 cm)."""
    waypoints = mission_to_waypoints(load_mission(MISSIONS / "seed000_test1.plan"), attitude_items=False)
    result = fly_planar(waypoints, "path", LAGGING)
    assert result.status is RunStatus.COMPLETED
    assert result.offset.max < 0.03


def test_a_negative_or_nan_time_constant_is_refused():
    route = build_route((0.0, 0.0, 0.0), [Waypoint((1.0, 0.0, -1.0))])
    for bad in (-0.01, math.nan):
        with pytest.raises(ValueError, match="rotor time constant"):
            make_path_plan(route, PathGains(), GAINS, bad)


def test_with_ideal_rotors_the_path_loop_is_the_one_before_rotor_dynamics():
    """tau = 0: no second stage, no wait; the plan is the plan of the loop without the
    argument, and its step leaves the second stage untouched."""
    route = build_route((0.0, 0.0, 0.0), [Waypoint((10.0, 0.0, -10.0)), Waypoint((10.0, 10.0, -10.0))])
    assert make_path_plan(route, PathGains(), GAINS, 0.0) == make_path_plan(route, PathGains(), GAINS)
    plan = make_path_plan(route, PathGains(), GAINS, 0.0)
    assert (plan.motor_tau_s, plan.spin_up_s, plan.c4) == (0.0, 0.0, (0.0, 0.0, 0.0))
    state = planar_hex.to_vehicle_state(0.0, planar_hex.initial_state())
    memory = path_loop.initial_path_memory(route, state)
    for k in range(1, 200):
        _, memory = path_loop.path_guidance_step(state._replace(time_s=k * DT), plan, memory, DT)
    assert memory.lag_stage == path_loop.initial_path_memory(route, state).lag_stage


@pytest.mark.parametrize(("mission", "offset_max", "offset_mean", "thrust_sum"), [
    ("seed000_test1.plan", 0.03425868685811091, 0.009828753256513719, 161193.51297136446),
    ("sharp_corners.plan", 0.03056537141124036, 0.003921745305543564, 1352970.1785154198),
])
def test_with_ideal_rotors_whole_flights_are_the_ones_before_the_lag_was_known(mission, offset_max, offset_mean,
                                                                               thrust_sum):
    """The figures of these flights at commit 93b4e82 (before the feed-forward knew the lag),
    with the papers' ideal rotors: a closed loop turns any changed bit into a changed figure."""
    waypoints = mission_to_waypoints(load_mission(MISSIONS / mission), attitude_items=False)
    result = fly_planar(waypoints, "path", IDEAL)
    assert result.offset.max == pytest.approx(offset_max, rel=1e-12)
    assert result.offset.mean == pytest.approx(offset_mean, rel=1e-12)
    assert sum(sum(t) for t in result.trace.thrusts_n) == pytest.approx(thrust_sum, rel=1e-12)
