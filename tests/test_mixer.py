"""The planar mixer (eqs. 34-36): exact inverse, the printed eq. 36's slip, saturation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexlink.airframe import PlanarHexParams
from hexlink.control.mixer import allocation_matrix, desaturate, mix, mix_saturated, mixer_matrix
from sim.planar_hex import motor_moments

P = PlanarHexParams()


def test_mixer_is_the_inverse_of_eqs_34_35():
    a = allocation_matrix(P)
    inverse = np.array(mixer_matrix(P))
    residual = a @ inverse - np.eye(6)[:, :4]
    assert np.abs(residual).max() < 1e-9
    assert np.linalg.cond(a) < 100


def eq36_as_printed(u1, u2, u3, u4, lr=P.arm_m, kr=P.yaw_moment_arm_m):
    s = math.sqrt(3) / 2
    d = 6 * kr * lr
    return [
        (lr * u2 - kr * u4 + s * kr * u3 + kr * lr * u1) / d,
        -(2 * kr * u4 + lr * u2 - kr * lr * u1) / d,
        -(-lr * u2 + kr * u4 + s * kr * u3 - kr * lr * u1) / d,
        (-lr * u2 + kr * u4 - s * kr * u3 + kr * lr * u1) / d,
        (2 * kr * u4 + lr * u2 + kr * lr * u1) / d,
        (-lr * u2 + kr * u4 + s * kr * u3 + kr * lr * u1) / d,
    ]


def test_printed_eq36_halves_the_pitch_column_erratum_7():
    u = (58.86, 0.1, 0.5, -0.3)
    printed = eq36_as_printed(*u)
    ours = mix(*u, P)
    # U1, U2, U4 agree; the printed pitch moment comes out at half the command.
    assert motor_moments(ours, P) == pytest.approx(u, abs=1e-12)
    got = motor_moments(printed, P)
    assert got[0] == pytest.approx(u[0]) and got[1] == pytest.approx(u[1]) and got[3] == pytest.approx(u[3])
    assert got[2] == pytest.approx(u[2] / 2)


def test_hover_mix_is_mg_over_six_each():
    assert mix(P.mass_kg * P.gravity_mps2, 0, 0, 0, P) == pytest.approx([P.hover_thrust_n] * 6)


def test_unsaturated_mix_is_passed_through():
    u = (60.0, 0.05, 0.4, -0.2)
    assert mix_saturated(*u, P) == pytest.approx(mix(*u, P))


def test_saturation_gives_up_heading_before_roll_and_pitch():
    u1, u2, u3, u4 = 120.0, 3.0, 1.0, -1.0  # heading moment far beyond what fits
    out = mix_saturated(u1, u2, u3, u4, P)
    assert min(out) >= 0.0 and max(out) <= 25.0
    got = motor_moments(out, P)
    assert got[2] == pytest.approx(u3, abs=1e-9)  # pitch kept
    assert got[3] == pytest.approx(u4, abs=1e-9)  # roll kept
    assert got[0] == pytest.approx(u1, abs=1e-9)  # total thrust kept
    assert 0.0 <= got[1] < u2  # heading reduced, same sign


def test_saturation_shifts_thrust_to_keep_roll_pitch_near_the_floor():
    out = mix_saturated(5.0, 0.0, 2.0, 0.0, P)  # low thrust, large pitch: rear motors would go negative
    got = motor_moments(out, P)
    assert min(out) >= 0.0
    assert got[2] == pytest.approx(2.0, abs=1e-9)
    assert got[0] > 5.0  # total thrust raised just enough


def test_roll_pitch_beyond_the_motor_range_scale_together():
    out = mix_saturated(75.0, 0.0, 20.0, 10.0, P)
    got = motor_moments(out, P)
    assert min(out) >= -1e-12 and max(out) <= 25 + 1e-12
    assert got[2] / got[3] == pytest.approx(2.0, rel=1e-9)  # tilt direction kept


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0, 200), st.floats(-20, 20), st.floats(-30, 30), st.floats(-30, 30),
)
def test_saturated_mix_always_within_limits(u1, u2, u3, u4):
    out = desaturate(u1, u2, u3, u4, mixer_matrix(P), P.thrust_min_n, P.thrust_max_n)
    assert len(out) == 6
    assert all(P.thrust_min_n <= t <= P.thrust_max_n for t in out)
    exact = mix(u1, u2, u3, u4, P)
    if min(exact) >= 0.0 and max(exact) <= 25.0:
        assert out == pytest.approx(exact)
