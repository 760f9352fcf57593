"""The omni-hex flown on five rotors (issue 12, item 3): the references the controller flies
once a rotor has failed (hexlink.control.omni_fault_guidance), what the physics allows
(sim.five_rotor_envelope), and two flights with a rotor stopped, found by the detector and
landed on the rotors left."""

from __future__ import annotations

import itertools
import math

import pytest

from hexlink.airframe import OmniHexParams, load_airframe
from hexlink.control.lyapunov import LyapunovGains
from hexlink.control.omni_fault_guidance import (
    FIVE_ROTOR_LIMITS,
    FiveRotorMemory,
    attitude_reference,
    drag_acceleration,
    position_reference,
    recovery_gains,
)
from hexlink.flight_plan import Waypoint
from hexlink.geometry import euler_to_quat, quat_conjugate, quat_multiply
from sim.closed_loop import RunConfig, RunStatus, fly_omni
from sim.five_rotor_envelope import braking, envelope, torque_authority_nm
from sim.rotors import MotorFailure

P = OmniHexParams()
OMNI = load_airframe("omni-hex")
DT = 1.0 / 250.0
L = FIVE_ROTOR_LIMITS


def _angle(a, b) -> float:
    return 2.0 * math.acos(min(1.0, abs(quat_multiply(quat_conjugate(a), b)[0])))


def _run_position(memory: FiveRotorMemory, goal, steps: int, cap: float = math.inf):
    out = []
    for _ in range(steps):
        p, v, a, memory = position_reference(memory, goal, cap, DT, P)
        out.append((p, v, a))
    return out, memory


def test_at_cruise_the_position_reference_brakes_first_with_the_drag_and_comes_back_at_walking_pace():
    # Caught at 32 m/s north, 20 m up, with the landing point just behind.
    start = FiveRotorMemory(True, (50.0, 0.0, -20.0), (32.0, 0.0, 0.0))
    out, _ = _run_position(start, (49.0, 0.0, -2.0), 250 * 60)
    first = out[0][2]
    # The first deceleration: the rotors' 10 m/s^2 plus the drag's at 32 m/s (19.7 m/s^2).
    assert drag_acceleration((32.0, 0.0, 0.0), P) == pytest.approx(9.6e-3 * 32.0 ** 2 / 0.5)
    assert -first[0] == pytest.approx(L.horizontal_accel_mps2 + drag_acceleration((32.0, 0.0, 0.0), P), rel=1e-9)
    stopped = next(i for i, (_, v, _) in enumerate(out) if v[0] <= 0.0)
    assert stopped * DT < 2.5  # under 2.5 s to stop
    farthest = max(p[0] for p, _, _ in out)
    assert farthest - 50.0 < 35.0
    after = [(p, v) for p, v, _ in out[stopped:]]
    assert max(math.hypot(v[0], v[1]) for _, v in after) <= L.horizontal_speed_mps + 1e-9
    assert max(abs(v[2]) for _, v, _ in out) <= L.descent_mps + 1e-9
    end, v_end = out[-1][0], out[-1][1]
    assert end == pytest.approx((49.0, 0.0, -2.0), abs=1e-3) and max(abs(c) for c in v_end) < 1e-3
    # No overshoot on the way in: the last approach never goes past the goal.
    assert min(p[0] for p, _ in after) >= 49.0 - 1e-6
    assert max(p[2] for p, _, _ in out) <= -2.0 + 1e-6


def test_a_goal_on_the_ground_is_reached_at_the_touchdown_speed_and_pressed_on_boundedly():
    start = FiveRotorMemory(True, (0.0, 0.0, -2.0), (0.0, 0.0, 1.0))
    out, memory = _run_position(start, (0.0, 0.0, 0.0), 250 * 20)
    at_ground = next(v for p, v, _ in out if p[2] >= 0.0)
    assert at_ground[2] == pytest.approx(L.touchdown_mps, abs=0.01)
    # Below the ground it goes on down (a height estimate may be off), stopping at the margin.
    assert memory.position_ned_m[2] == pytest.approx(L.below_ground_m, abs=1e-3)
    assert abs(memory.velocity_ned_mps[2]) < 1e-3
    assert max(v[2] for _, v, _ in out) <= math.sqrt(L.touchdown_mps ** 2 + 2.0 * L.approach_accel_mps2 * 2.0) + 1e-9


def test_the_attitude_reference_turns_90_degrees_within_its_limits_and_stops_at_the_target():
    # Rotor 1 lost in a level hover: the target is the nose pitched 90 deg down.
    level = euler_to_quat(0.0, 0.0, 0.0)
    memory = FiveRotorMemory(True, target_quaternion=level, quaternion=level)
    weight = (0.0, 0.0, -P.mass_kg * P.gravity_mps2)
    angles, rates = [], []
    for _ in range(250):
        q, w, w_dot, memory = attitude_reference(memory, weight, 1, DT)
        angles.append(_angle(q, memory.target_quaternion))
        rates.append(math.sqrt(sum(c * c for c in w)))
        assert math.sqrt(sum(c * c for c in w_dot)) <= L.attitude_accel_radps2 * (1.0 + 1e-9)
    assert _angle(level, memory.target_quaternion) == pytest.approx(math.pi / 2.0, abs=1e-9)
    assert max(rates) <= L.attitude_rate_radps + 1e-9
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(angles))  # never past the target
    assert angles[-1] < math.radians(0.01) and rates[-1] < 0.01
    turned = next(i for i, a in enumerate(angles) if a < math.radians(2.0))
    assert turned * DT < 0.45  # 90 deg in under half a second


def test_the_physics_on_five_rotors():
    rows = {r["rotor"]: r for r in envelope(P)}
    weight = P.mass_kg * P.gravity_mps2
    # A hover on five rotors: 2 f_max sqrt(2) = 17 N at best (the weight on the intact pairs'
    # diagonal), 12 N on one pair, 20.8 N on six rotors; level only for rotors 3-6.
    assert rows[0]["best_hover_thrust_n"] == pytest.approx(24.0 / math.sqrt(3.0) * 1.5)
    assert rows[1]["best_hover_thrust_n"] == pytest.approx(12.0 * math.sqrt(2.0))
    assert [rows[r]["level_hover"] for r in range(1, 7)] == [False, False, True, True, True, True]
    # The torque about the broken pair's own turning axis rests on the survivor alone
    # (l f_max = 1.5 N m) and drags 1 / l = 4 N along the broken axis per N m.
    for rotor in range(1, 7):
        assert rows[rotor]["tied_n_per_nm"] == pytest.approx(1.0 / P.arm_m, rel=0.05)
        assert min(rows[rotor]["torque_nm"]) == pytest.approx(P.arm_m * P.thrust_max_n, rel=0.02)
    assert rows[1]["weak_axis"] == "y" and rows[3]["weak_axis"] == "z" and rows[5]["weak_axis"] == "x"
    assert torque_authority_nm(P, 1, (1.0, 0.0, 0.0)) == pytest.approx(2.0 * P.thrust_max_n * P.arm_m, rel=0.01)
    # Braking at 32 m/s with the weight held: the drag's 19.7 m/s^2 plus the rotors'.
    decel, distance, _ = braking(P, 0.0)
    assert decel == pytest.approx(9.6e-3 * 32.0 ** 2 / P.mass_kg) and distance == math.inf
    horizontal = math.sqrt(2.0 * 144.0 - weight * weight)
    assert rows[1]["braking_mps2"] == pytest.approx(decel + horizontal / P.mass_kg)
    # Against the rotors alone: (32 m/s)^2 / (2 F / m) = 15.8 m; the drag shortens it.
    assert rows[1]["stop_m"] < 32.0 ** 2 / (2.0 * horizontal / P.mass_kg)


def test_after_a_failure_the_position_loop_is_twice_as_fast():
    gains = recovery_gains(LyapunovGains())
    assert gains.position_stiffness == (4.0, 4.0, 4.0) and gains.velocity_damping == (4.0, 4.0, 4.0)
    assert gains.attitude_stiffness == 100.0


@pytest.mark.parametrize(("rotor", "waypoints", "fail_s"), [
    # A lifting rotor stopped in a hover 10 m up: a 90 deg pitch to the x pair, then down.
    (2, [Waypoint((0.0, 0.0, -10.0), hold_s=12.0)], 12.0),
    # Rotor 1 stopped mid-leg (9.5 m/s) on a 30 m leg 10 m up: braking, the turn, back, down.
    (1, [Waypoint((0.0, 0.0, -10.0)), Waypoint((30.0, 0.0, -10.0))], 6.4),
])
def test_a_stopped_lifting_rotor_found_by_the_detector_lands_softly_on_the_five_left(rotor, waypoints, fail_s):
    result = fly_omni(waypoints, "lyapunov-di", OMNI, RunConfig(motor_failures=(MotorFailure(rotor, fail_s, 0.0),)))
    figures = result.rotor_failure
    assert result.status is RunStatus.LANDED, result.reason
    # 52 ms with the detector's 15 m/s unknown-wind floor (44 ms at 10 m/s): the floor the
    # comparison sweep's gusts needed.
    assert figures.detection_source == "detected" and figures.detection_delay_s < 0.06
    assert (figures.mode, figures.action, figures.outcome) == ("five_rotors", "land", "landed")
    assert figures.touchdown_speed_mps <= 0.5
    assert figures.failure_to_touchdown_m < 2.0
    assert 85.0 < figures.max_tilt_deg < 115.0  # on its side: the broken z axis horizontal
