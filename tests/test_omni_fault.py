"""Seed 001's hexarotor on five rotors (hexlink.control.omni_fault), checked with the plant
(sim.omni_hex): torques exact, the force along the broken pair's axis tied to the torque,
and a hover at the freed attitude with no acceleration at all."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hexlink.airframe import OmniHexParams
from hexlink.control.omni_allocation import allocate
from hexlink.control.omni_fault import (
    BROKEN_AXIS_FRD,
    allocate_five,
    five_rotor_thrusts,
    freed_attitude,
    tied_force,
    torque_differences,
    wrench_of_thrusts,
)
from hexlink.geometry import euler_to_quat, quat_conjugate, quat_multiply, quat_to_dcm
from sim.omni_hex import OmniPlantConfig, derivative, wrench_from_thrusts

P = OmniHexParams()
WEIGHT = P.mass_kg * P.gravity_mps2
ROTORS = range(1, 7)


def _random_quaternion(rng):
    q = rng.normal(size=4)
    return tuple(q / np.linalg.norm(q))


def test_torque_differences_invert_the_torque_rows():
    rng = np.random.default_rng(1)
    for _ in range(100):
        tau = rng.normal(size=3) * 0.2
        d12, d34, d56 = torque_differences(tau, P)
        _, got = wrench_from_thrusts([d12, 0.0, d34, 0.0, d56, 0.0], P)  # sums do not matter
        assert got == pytest.approx(tau, abs=1e-12)


@pytest.mark.parametrize("failed", ROTORS)
def test_five_rotors_give_the_torque_exactly_and_the_force_in_the_intact_plane(failed):
    rng = np.random.default_rng(failed)
    axis = np.array(BROKEN_AXIS_FRD[failed - 1])
    for _ in range(200):
        tau = rng.normal(size=3) * 0.1
        force = rng.normal(size=3) * 2.0
        thrusts = allocate_five(force, tau, failed, P)
        assert thrusts[failed - 1] == 0.0
        assert all(P.thrust_min_n <= t <= P.thrust_max_n for t in thrusts)
        got_force, got_torque = wrench_from_thrusts(thrusts, P)
        assert got_torque == pytest.approx(tau, abs=1e-12)
        in_plane = force - (force @ axis) * axis
        assert np.array(got_force) - (np.array(got_force) @ axis) * axis == pytest.approx(in_plane, abs=1e-12)
        assert np.array(got_force) @ axis == pytest.approx(tied_force(tau, failed, P), abs=1e-12)


def test_with_six_rotors_the_same_split_is_eq_9():
    # The sums-and-differences algebra with no rotor lost gives eq. 9's inverse.
    rng = np.random.default_rng(2)
    for _ in range(50):
        force, tau = rng.normal(size=3), rng.normal(size=3) * 0.1
        d = torque_differences(tau, P)
        s = (-force[2], force[0], -force[1])
        thrusts = [0.5 * (s[0] + d[0]), 0.5 * (s[0] - d[0]), 0.5 * (s[1] + d[1]), 0.5 * (s[1] - d[1]),
                   0.5 * (s[2] + d[2]), 0.5 * (s[2] - d[2])]
        assert thrusts == pytest.approx(allocate(force, tau, P).thrusts_n, abs=1e-12)


def test_a_torque_beyond_the_limits_is_scaled_as_a_whole_and_the_force_clamped():
    tau = np.array([0.0, 4.0, 0.5])  # 4 N m of pitch: 16 N of difference on the z pair, 12 fit
    thrusts = allocate_five([0.0, 0.0, -WEIGHT], tau, 3, P)
    assert all(P.thrust_min_n <= t <= P.thrust_max_n for t in thrusts)
    got_force, got = wrench_from_thrusts(thrusts, P)
    assert got[0] == pytest.approx(0.0, abs=1e-12)
    ratio = got[1] / tau[1]
    assert got[2] / tau[2] == pytest.approx(ratio) and 0.0 < ratio < 1.0  # direction kept
    # The z pair spends its whole range on the torque: no lift left beside it.
    assert got_force[2] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("failed", ROTORS)
@pytest.mark.parametrize("yaw_deg", [0.0, 37.0])
def test_hover_at_the_freed_attitude_needs_no_acceleration(failed, yaw_deg):
    reference = euler_to_quat(0.0, 0.0, math.radians(yaw_deg))
    need = (0.0, 0.0, -WEIGHT)  # the rotors carry the weight
    q = freed_attitude(reference, need, failed)
    r = np.array(quat_to_dcm(q))
    assert abs(r @ np.array(BROKEN_AXIS_FRD[failed - 1]) @ np.array(need)) < 1e-9  # perpendicular
    body_force = r.T @ np.array(need)
    thrusts = allocate_five(body_force, (0.0, 0.0, 0.0), failed, P)
    x = [0.0, 0.0, -10.0, 0.0, 0.0, 0.0, *q, 0.0, 0.0, 0.0]
    dx = derivative(0.0, x, thrusts, OmniPlantConfig(P))
    assert np.abs(dx[3:6]).max() < 1e-9 and np.abs(dx[10:13]).max() < 1e-12
    # The two rotors of one intact pair share the weight: 2.45 N each, 3.55 N below the limit.
    loaded = sorted(abs(t) for t in thrusts)[-2:]
    assert loaded == pytest.approx([WEIGHT / 2.0] * 2, abs=1e-9)
    assert P.thrust_max_n - max(loaded) == pytest.approx(6.0 - WEIGHT / 2.0)


@pytest.mark.parametrize(("failed", "nose"), [(1, 1.0), (2, -1.0)])
def test_losing_a_lifting_rotor_in_level_hover_pitches_90_degrees_the_way_its_survivor_turns(failed, nose):
    # Rotor 1 (forward arm) lost: rotor 2 pushing up pitches the nose down, so the nose ends
    # pointing down (+1 in NED); rotor 2 lost: up.
    q = freed_attitude(euler_to_quat(0.0, 0.0, 0.0), (0.0, 0.0, -WEIGHT), failed)
    r = np.array(quat_to_dcm(q))
    assert r[:, 0] == pytest.approx([0.0, 0.0, nose], abs=1e-12)
    assert r[:, 2] == pytest.approx([-nose, 0.0, 0.0], abs=1e-12)  # the broken z axis horizontal
    # The survivor's thrust that lifts while the body turns this way gives the turn's torque.
    survivor = [0.0] * 6
    survivor[2 - failed] = 1.0  # rotor 2 if 1 failed, rotor 1 if 2 failed, pushing up
    _, torque = wrench_from_thrusts(survivor, P)
    assert math.copysign(1.0, torque[1]) == -nose  # FRD pitch: positive is nose up
    # The choice does not follow small horizontal demands around (within 20 deg of the line).
    for push in ((0.3, 0.0), (0.0, -0.3), (-0.2, 0.2)):
        near = freed_attitude(euler_to_quat(0.0, 0.0, 0.0), (*push, -WEIGHT), failed)
        assert _angle(near, q) < math.radians(5.0)


def test_kept_from_step_to_step_the_freed_attitude_follows_a_turning_force_without_a_jump():
    # Braking at cruise: the force turns from forward-up through vertical to backward-up and
    # back. The target turns with it in small steps and keeps the broken axis perpendicular.
    for failed in ROTORS:
        q = euler_to_quat(0.0, 0.0, 0.3)
        axis = np.array(BROKEN_AXIS_FRD[failed - 1])
        for k in range(1, 721):
            angle = math.radians(60.0) * math.sin(math.radians(k))
            need = (3.0 * math.sin(angle), 0.5, -WEIGHT * math.cos(angle))
            new = freed_attitude(q, need, failed)
            if k > 1:
                assert _angle(new, q) < math.radians(2.0)
            assert abs(np.array(quat_to_dcm(new)) @ axis @ np.array(need)) < 1e-9
            q = new


@pytest.mark.parametrize("failed", [3, 4, 5, 6])
def test_losing_a_side_rotor_in_level_hover_keeps_the_attitude(failed):
    reference = euler_to_quat(0.0, 0.0, 0.4)
    assert _angle(freed_attitude(reference, (0.0, 0.0, -WEIGHT), failed), reference) < 1e-12


def test_the_freed_attitude_is_the_least_rotation_away_from_the_force_line():
    rng = np.random.default_rng(5)
    for _ in range(300):
        failed = int(rng.integers(1, 7))
        reference = _random_quaternion(rng)
        need = rng.normal(size=3) * 5.0
        q = freed_attitude(reference, need, failed)
        r_ref, r = np.array(quat_to_dcm(reference)), np.array(quat_to_dcm(q))
        axis = np.array(BROKEN_AXIS_FRD[failed - 1])
        unit = need / np.linalg.norm(need)
        assert abs(r @ axis @ unit) < 1e-9
        cos_to_force = abs(r_ref @ axis @ unit)
        if cos_to_force <= math.cos(math.radians(21.0)):  # clear of the 20 deg rule
            # The least rotation that makes the axis perpendicular: 90 deg minus its angle to
            # the force line.
            assert _angle(q, reference) == pytest.approx(math.asin(cos_to_force), abs=1e-9)


def test_the_five_rotor_wrench_set_against_a_hand_computed_case():
    # Rotor 1 stopped; differences d = (-2, 0, 0) N, so tau = T d = (0, -2 l, 2 k) = (0, -0.5,
    # 0.04) N m, and the survivor, rotor 2, gives s_12 = -d_12 = 2 N: 2 N up (-z) whatever the
    # force asked for. With F = (3, -1, -2) N: f3 = f4 = 1.5 N, f5 = f6 = 0.5 N.
    torque = (0.0, -0.5, 0.04)
    assert tied_force(torque, 1, P) == pytest.approx(2.0)
    thrusts = five_rotor_thrusts((3.0, -1.0, -2.0), torque, 1, P)
    assert thrusts == pytest.approx([0.0, 2.0, 1.5, 1.5, 0.5, 0.5], abs=1e-12)
    assert wrench_from_thrusts(thrusts, P)[1] == pytest.approx(torque, abs=1e-12)
    # Any other force along z is outside the set; so is a force beyond the pairs' 12 N.
    assert five_rotor_thrusts((3.0, -1.0, -2.5), torque, 1, P) is None
    assert five_rotor_thrusts((12.5, -1.0, -2.0), torque, 1, P) is None
    # The weight on the x pair at zero torque: the pitched hover, 2.45 N on rotors 3 and 4.
    assert five_rotor_thrusts((WEIGHT, 0.0, 0.0), (0.0, 0.0, 0.0), 1, P) == pytest.approx(
        [0.0, 0.0, WEIGHT / 2.0, WEIGHT / 2.0, 0.0, 0.0])


def test_the_pairs_wrench_is_eq_8():
    rng = np.random.default_rng(3)
    for _ in range(50):
        thrusts = list(rng.normal(size=6) * 3.0)
        force, torque = wrench_of_thrusts(thrusts, P)
        got_force, got_torque = wrench_from_thrusts(thrusts, P)
        assert force == pytest.approx(got_force, abs=1e-12) and torque == pytest.approx(got_torque, abs=1e-12)


def test_a_zero_force_keeps_the_reference_and_a_bad_rotor_is_refused():
    reference = euler_to_quat(0.1, 0.2, 0.3)
    assert freed_attitude(reference, (0.0, 0.0, 0.0), 1) == pytest.approx(reference)
    with pytest.raises(ValueError, match="1..6"):
        allocate_five((0.0, 0.0, -WEIGHT), (0.0, 0.0, 0.0), 7, P)


def _angle(a, b) -> float:
    """Rotation angle between two attitudes (rad)."""
    w = abs(quat_multiply(quat_conjugate(a), b)[0])
    return 2.0 * math.acos(min(1.0, w))
