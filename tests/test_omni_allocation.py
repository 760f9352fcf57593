"""Seed 001 allocation (hexlink/control/omni_allocation.py): eqs. 7-9, reversible rotors,
saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hexlink.airframe import load_airframe
from hexlink.control.omni_allocation import (
    allocate,
    gamma_frd,
    gamma_frd_inverse,
    gamma_paper,
    thrust_to_rotor_speed,
)
from sim.omni_hex import wrench_from_thrusts, wrench_from_thrusts_paper

PARAMS = load_airframe("omni-hex")
ARM = PARAMS.arm_m
K = PARAMS.torque_coeff / PARAMS.thrust_coeff


def _unit(i):
    u = [0.0] * 6
    u[i] = 1.0
    return u


def test_gamma_is_eq8_and_matches_the_plant_geometry_exactly():
    gp = gamma_paper(ARM, K)
    assert gp[3] == (0.0, 0.0, K, -K, -ARM, ARM)  # eq. 8 row 4
    assert gp[4] == (-ARM, ARM, 0.0, 0.0, K, -K)
    assert gp[5] == (K, -K, ARM, -ARM, 0.0, 0.0)
    gf = gamma_frd(ARM, K)
    for i in range(6):
        fp, tp = wrench_from_thrusts_paper(_unit(i), PARAMS)
        assert [row[i] for row in gp] == [*fp, *tp]  # paper frame, exactly
        f, t = wrench_from_thrusts(_unit(i), PARAMS)
        assert [row[i] for row in gf] == [*f, *t]  # FRD, exactly


def test_inverse_residual_below_1e9():
    for arm, k in ((ARM, K), (0.4, 0.11)):
        g = np.array(gamma_frd(arm, k))
        inv = np.array(gamma_frd_inverse(arm, k))
        assert np.abs(g @ inv - np.eye(6)).max() < 1e-9
        assert np.abs(inv @ g - np.eye(6)).max() < 1e-9
        assert isinstance(gamma_frd_inverse(arm, k), tuple)
        assert all(isinstance(row, tuple) for row in gamma_frd_inverse(arm, k))


def test_hover_needs_rotors_1_and_2_at_half_weight():
    mg = PARAMS.mass_kg * PARAMS.gravity_mps2
    a = allocate((0.0, 0.0, -mg), (0.0, 0.0, 0.0), PARAMS)  # up is -z in FRD
    assert a.thrusts_n == pytest.approx((mg / 2, mg / 2, 0, 0, 0, 0), abs=1e-12)
    assert a.scale == 1.0 and not a.saturated


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_reversible_rotor_signs(sign):
    fwd = allocate((sign * 1.0, 0.0, 0.0), (0.0, 0.0, 0.0), PARAMS)
    assert fwd.thrusts_n == pytest.approx((0, 0, sign * 0.5, sign * 0.5, 0, 0), abs=1e-12)
    for i in (2, 3):
        assert math.copysign(1.0, fwd.rotor_speeds_radps[i]) == sign
        assert PARAMS.thrust_coeff * fwd.rotor_speeds_radps[i] * abs(fwd.rotor_speeds_radps[i]) == pytest.approx(
            fwd.thrusts_n[i])
    # Rotors 5 and 6 push along the paper's +y (left): a force to the right (+y FRD) reverses them.
    right = allocate((0.0, sign * 1.0, 0.0), (0.0, 0.0, 0.0), PARAMS)
    assert right.thrusts_n == pytest.approx((0, 0, 0, 0, -sign * 0.5, -sign * 0.5), abs=1e-12)
    assert all(math.copysign(1.0, w) == -sign for w in right.rotor_speeds_radps[4:])


def test_allocation_reproduces_the_wrench_when_it_fits():
    rng = np.random.default_rng(5)
    for _ in range(50):
        force = rng.uniform(-3, 3, size=3)
        torque = rng.uniform(-0.1, 0.1, size=3)
        a = allocate(tuple(force), tuple(torque), PARAMS)
        assert not a.saturated and a.scale == 1.0
        f, t = wrench_from_thrusts(a.thrusts_n, PARAMS)
        np.testing.assert_allclose(f, force, atol=1e-12)
        np.testing.assert_allclose(t, torque, atol=1e-12)
        speeds = [thrust_to_rotor_speed(th, PARAMS.thrust_coeff) for th in a.thrusts_n]
        assert a.rotor_speeds_radps == pytest.approx(speeds)


def test_saturation_keeps_the_weight_carried_and_scales_the_rest():
    """With the weight's support to keep, a wrench past the limits delivers that force whole
    plus the largest fitting share of the rest, every thrust inside the limits; a wrench that
    fits is allocated exactly as without; a kept force that cannot fit on its own falls back
    to scaling the whole wrench."""
    weight = (0.0, 0.0, -PARAMS.mass_kg * PARAMS.gravity_mps2)  # level: FRD up is -z
    force, torque = (60.0, -24.0, -11.0), (0.6, -0.2, 0.9)
    a = allocate(force, torque, PARAMS, weight)
    assert a.saturated and 0.0 < a.scale < 1.0
    assert all(PARAMS.thrust_min_n - 1e-12 <= th <= PARAMS.thrust_max_n + 1e-12 for th in a.thrusts_n)
    assert max(abs(th) for th in a.thrusts_n) == pytest.approx(PARAMS.thrust_max_n, abs=1e-12)
    f, t = wrench_from_thrusts(a.thrusts_n, PARAMS)
    rest = np.array([*force, *torque]) - np.array([*weight, 0.0, 0.0, 0.0])
    np.testing.assert_allclose([*f, *t], np.array([*weight, 0.0, 0.0, 0.0]) + a.scale * rest, atol=1e-12)
    uniform = allocate(force, torque, PARAMS)
    lift = -np.array(wrench_from_thrusts(uniform.thrusts_n, PARAMS)[0])[2]
    assert lift < 0.5 * -weight[2]  # the whole wrench scaled drops most of the weight's share
    fits = allocate((1.0, -0.5, -8.0), (0.01, 0.0, 0.02), PARAMS, weight)
    assert fits == allocate((1.0, -0.5, -8.0), (0.01, 0.0, 0.02), PARAMS)
    too_heavy = (0.0, 0.0, -20.0 * PARAMS.thrust_max_n)
    assert allocate(force, torque, PARAMS, too_heavy) == uniform


def test_saturation_keeps_the_wrench_direction_and_reports_scale():
    force, torque = (9.0, -4.0, -11.0), (0.6, -0.2, 0.9)
    a = allocate(force, torque, PARAMS)
    assert a.saturated and 0.0 < a.scale < 1.0
    assert max(abs(f) for f in a.thrusts_n) == pytest.approx(PARAMS.thrust_max_n, abs=1e-12)
    f, t = wrench_from_thrusts(a.thrusts_n, PARAMS)
    delivered = np.array([*f, *t])
    requested = np.array([*force, *torque])
    np.testing.assert_allclose(delivered, a.scale * requested, atol=1e-12)
    cosine = delivered @ requested / (np.linalg.norm(delivered) * np.linalg.norm(requested))
    assert cosine == pytest.approx(1.0, abs=1e-12)
    # The largest factor: any bigger one would break a limit.
    unscaled = np.array(a.thrusts_n) / a.scale
    assert a.scale == pytest.approx(PARAMS.thrust_max_n / np.abs(unscaled).max())
