"""The seed 000 locomotion loop (backstepping, eqs. 8-33) on the plant, and its errata."""

import math

import pytest

from hexlink.airframe import PlanarHexParams
from hexlink.control.backstepping import (
    LocomotionGains,
    VelocityCommand,
    initial_locomotion_memory,
    locomotion_constants,
    locomotion_step,
    velocity_lag_s,
    velocity_response_inverse,
)
from hexlink.control.mixer import desaturate, mixer_matrix
from hexlink.geometry import quat_to_euler, wrap_pi
from sim import planar_hex

P = PlanarHexParams()
DT_CONTROL = 0.004


def hold_velocity(command_fn, seconds, start=(0.0, 0.0, -50.0), yaw=0.0, gains=None):
    """Fly the locomotion loop alone on the plant; returns the sampled (t, state) list."""
    config = planar_hex.PlanarPlantConfig(P)
    x = planar_hex.initial_state(start, yaw)
    memory = initial_locomotion_memory()
    k = locomotion_constants(gains or LocomotionGains(), P)
    rows = mixer_matrix(P)
    samples = []
    t = 0.0
    for _ in range(round(seconds / DT_CONTROL)):
        state = planar_hex.to_vehicle_state(t, x)
        samples.append((t, state))
        out, memory = locomotion_step(state, command_fn(t), memory, k, DT_CONTROL)
        thrusts = desaturate(out.u1, out.u2, out.u3, out.u4, rows, 0.0, 25.0)
        for _ in range(4):
            x = planar_hex.step(t, x, thrusts, config, 0.001)
            t += 0.001
    return samples


def settling_time(samples, axis, target, band):
    last_out = 0.0
    for t, s in samples:
        if abs(s.velocity_ned_mps[axis] - target) > band:
            last_out = t
    return last_out


def linear_settling_s(k2, n2, k, kk):
    """2 % settling of the linearised horizontal loop: attitude G(s) = w2 / (s^2 + (k + k') s
    + w2), w2 = 1 + k k' (eq. 32), velocity loop a = G (k2 z2 - n2 a) (eq. 16, erratum 1)."""
    import numpy as np
    import scipy.signal as sg

    w2 = 1 + k * kk
    den = [1.0, k + kk, w2 * (1 + n2), k2 * w2]
    t = np.linspace(0, 15, 15001)
    _, y = sg.step(([k2 * w2], den), T=t)
    return float(t[np.where(abs(y - 1) > 0.02)[0][-1]]), float(y.max())


@pytest.mark.parametrize("axis", [0, 1])
def test_horizontal_velocity_step_settles_as_the_linear_model_predicts(axis):
    """Erratum 1: with -n2 dz2/dt the velocity loop is stable; north runs through pitch
    (k9, k10), east through roll (k11, k12) at zero heading."""
    g = LocomotionGains()
    v = [0.0, 0.0, 0.0]
    v[axis] = 2.0
    cmd = VelocityCommand(tuple(v), 0.0, 0.0)
    samples = hold_velocity(lambda t: cmd, 10.0)
    final = samples[-1][1].velocity_ned_mps
    assert final[axis] == pytest.approx(2.0, abs=0.01)
    assert abs(final[1 - axis]) < 0.01 and abs(final[2]) < 0.01
    predicted, peak_model = linear_settling_s(g.k2, g.n2, g.k9, g.k10) if axis == 0 else \
        linear_settling_s(g.k4, g.n4, g.k11, g.k12)
    measured = settling_time(samples, axis, 2.0, 0.04)  # 2 % band
    assert measured == pytest.approx(predicted, rel=0.1)
    peak = max(s.velocity_ned_mps[axis] for _, s in samples)
    assert peak < 2.0 * (peak_model + 0.02)
    # Its first moment (the lag a ramp sees) is (1 + n2) / k2, which the path loop feeds forward.
    assert velocity_lag_s(g)[axis] == pytest.approx(2.35 / 2.4)


def test_printed_damping_sign_diverges_erratum_1():
    """As printed (+n2 dz2/dt) the same step runs away: gain k2 / (1 - n2) < 0."""
    bad = LocomotionGains(n2=-1.35, n4=-1.35)  # -(-n2) reproduces the printed sign
    cmd = VelocityCommand((1.0, 0.0, 0.0), 0.0, 0.0)
    samples = hold_velocity(lambda t: cmd, 6.0, gains=bad)
    _, pitch, _ = quat_to_euler(samples[-1][1].quaternion)
    worst = max(abs(s.velocity_ned_mps[0] - 1.0) for _, s in samples[-50:])
    assert worst > 1.0 or abs(pitch) > math.radians(35)


def test_vertical_velocity_step_settles_at_k6():
    cmd = VelocityCommand((0.0, 0.0, -2.0), 0.0, 0.0)
    samples = hold_velocity(lambda t: cmd, 3.0)
    # First order with 1 / k6 = 0.215 s: within 2 % after about 4 time constants.
    ts = settling_time(samples, 2, -2.0, 0.04)
    assert ts == pytest.approx(4 * (1 / 4.65), abs=0.15)


def test_heading_step_across_pi_turns_the_short_way():
    """Erratum 11: from +170 deg to -170 deg is 20 deg through 180, not 340 deg back."""
    start = math.radians(170.0)
    goal = math.radians(-170.0)
    cmd = VelocityCommand((0.0, 0.0, 0.0), goal, 0.0)
    samples = hold_velocity(lambda t: cmd, 8.0, yaw=start)
    yaws = [quat_to_euler(s.quaternion)[2] for _, s in samples]
    # Unwrap: the heading only ever increases through 180 deg.
    travelled = [wrap_pi(y - start) for y in yaws]
    assert min(travelled) > -math.radians(1.0)
    assert wrap_pi(yaws[-1] - goal) == pytest.approx(0.0, abs=math.radians(0.5))
    assert max(travelled) < math.radians(20.0 * 1.1)


def test_attitude_loop_characteristic_is_stable_with_positive_k10_erratum_3():
    """Eq. 32 gives e'' + (k9 + k10) e' + (1 + k9 k10) e = 0: both coefficients positive."""
    g = LocomotionGains()
    assert g.k9 + g.k10 > 0 and 1 + g.k9 * g.k10 > 0
    # The paper says k10 must be negative; with k10 = -1.4 the damping k9 + k10 stays
    # positive but 1 + k9 k10 < 0: a real root in the right half-plane.
    assert 1 + g.k9 * (-1.4) < 0


def test_velocity_response_inverse_predicts_the_loop():
    """The path loop's feed-forward: commanding v + c1 a + c2 j + c3 s makes the vehicle's
    velocity follow a smooth profile v(t) closely (here a 1 Hz-ish sine)."""
    c1, c2, c3 = velocity_response_inverse(LocomotionGains())
    w, amp = 1.0, 1.0

    def command(t):
        v = amp * math.sin(w * t)
        a = amp * w * math.cos(w * t)
        j = -amp * w * w * math.sin(w * t)
        s = -amp * w ** 3 * math.cos(w * t)
        return VelocityCommand((v + c1[0] * a + c2[0] * j + c3[0] * s, 0.0, 0.0), 0.0, 0.0)

    with_ff = hold_velocity(command, 20.0)
    without = hold_velocity(lambda t: VelocityCommand((amp * math.sin(w * t), 0.0, 0.0), 0.0, 0.0), 20.0)

    def error(samples):
        return max(abs(s.velocity_ned_mps[0] - amp * math.sin(w * t)) for t, s in samples if t > 10.0)

    assert error(with_ff) < 0.05
    assert error(without) > 0.5
