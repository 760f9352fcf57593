"""Seed 000 locomotion loop: backstepping from desired velocities to U1..U4 (eqs. 8-33).

Inputs are the trajectory loop's desired NED velocities, a heading reference and its rate;
outputs are total thrust U1 and the heading, pitch and roll moments U2..U4 of eq. 3.
Errata applied (docs/errata.md#seed-000):

* 1 - eq. 16's damping is ``-n2 dz2/dt``, i.e. damping on the measured acceleration; the
  printed ``+n2`` makes the velocity loop unstable (gain k2 / (1 - n2) < 0).
* 2 - eq. 10's "integral" ``k2 z2`` is a proportional velocity term.
* 3 - k10 (and k8, k12) are positive: eq. 32 gives e'' + (k9 + k10) e' + (1 + k9 k10) e = 0.
* 4 - eq. 18's dz9/dt uses x10, not dx10/dt.
* 5 - heading uses I_z, roll I_x; the roll gyroscopic term divides by I_x.
* 9 - no velocity-product terms (the plant has none by default either).
* 10 - eq. 17 inverted for roll and pitch together, tilt limited.
* 11 - the heading error is wrapped to [-pi, pi).

The derivative of a desired angle (eq. 21's x_9d dot) is a choice the paper leaves open:
dropped by default, or a filtered finite difference (see ``LocomotionGains``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hexlink.airframe import PlanarHexParams
from hexlink.geometry import quat_to_euler, wrap_pi
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = [
    "LocomotionConstants",
    "LocomotionGains",
    "LocomotionMemory",
    "LocomotionOutput",
    "VelocityCommand",
    "initial_locomotion_memory",
    "locomotion_constants",
    "locomotion_step",
    "locomotion_values",
    "velocity_lag_s",
    "velocity_response_inverse",
    "velocity_response_inverse_lagged",
]


@dataclass(frozen=True)
class LocomotionGains:
    """Seed 000, Section 4 (units as printed there); tilt limit from erratum 10."""

    k2: float = 2.4
    n2: float = 1.35
    k4: float = 2.4
    n4: float = 1.35
    k6: float = 4.65
    k7: float = 3.15
    k8: float = 1.3
    k9: float = 3.15
    k10: float = 1.4
    k11: float = 3.15
    k12: float = 1.3
    max_tilt_rad: float = math.radians(40.0)
    # Eq. 21's derivative of the desired angle: None drops it, as the paper drops the
    # derivatives of commands elsewhere (x_2d dot in eq. 16, x_9d ddot in eq. 31); a number
    # is the time constant of a filtered finite difference. Dropping it flies the paper's
    # tests with less offset (test 1: 1.32 m max instead of 1.93 m).
    desired_rate_tau_s: float | None = None

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


def velocity_lag_s(gains: LocomotionGains) -> tuple[float, float, float]:
    """Time constants of the closed velocity loops (north, east, down), seconds.

    With damping on measured acceleration the horizontal loops are first order with
    a = k2 z2 / (1 + n2); the vertical loop of eq. 33 is a = k6 z6.
    """
    return ((1.0 + gains.n2) / gains.k2, (1.0 + gains.n4) / gains.k4, 1.0 / gains.k6)


def velocity_response_inverse(
    gains: LocomotionGains,
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
    """First three coefficients of the inverse of the closed velocity loops, ideal rotors.

    Linearised about hover, a horizontal channel is: attitude G(s) = (1 + k k') /
    (s^2 + (k + k') s + 1 + k k') (eq. 32 with the desired-rate term dropped), velocity
    loop a = G (k2 (v_cmd - v) - n2 a), so v_cmd / v = 1 + (s / k2) (1 / G + n2)
    = 1 + c1 s + c2 s^2 + c3 s^3 with c1 = (1 + n2) / k2, c2 = (k + k') / ((1 + k k') k2)
    and c3 = 1 / ((1 + k k') k2). The vertical channel (eq. 33) is first order: c1 = 1 / k6.
    Pitch (k9, k10) drives north at zero heading and roll (k11, k12) east; both are
    averaged per axis because heading mixes them.

    Returns ``(c1, c2, c3)`` per NED axis, in s, s^2 and s^3: command
    ``v + c1 a + c2 jerk + c3 snap`` to make the vehicle's velocity follow ``v``.
    :func:`velocity_response_inverse_lagged` is the same inverse with the rotors' lag.
    """
    c1, c2, c3, _ = velocity_response_inverse_lagged(gains, 0.0)
    return c1, c2, c3


def velocity_response_inverse_lagged(
    gains: LocomotionGains, motor_tau_s: float
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float],
           tuple[float, float, float]]:
    """The inverse of the closed velocity loops with rotors that lag, ``(c1, c2, c3, c4)``.

    Each rotor's thrust follows its command through ``1 / (tau s + 1)`` about hover
    (:mod:`sim.rotors`: the speed lags, and ``f = k w^2`` linearised is ``2 k w0 dw``), and
    U1..U4 are fixed sums of the six thrusts, so the thrust and the three moments lag alike.

    * Vertical (eq. 33): the loop asks for ``a = k6 (v_cmd - v)`` and gets it through the
      lag, ``(tau s + 1) s v = k6 (v_cmd - v)``: ``v_cmd / v = 1 + s / k6 + tau s^2 / k6``,
      so c1 = 1 / k6 and c2 = tau / k6.
    * Horizontal: the attitude loop's moment arrives through the lag, so eq. 32's
      characteristic polynomial gains a ``tau s^3`` term, ``1 / G = 1 + (k + k') / w2 s +
      s^2 / w2 + tau s^3 / w2`` (w2 = 1 + k k'; the attitude loop alone is stable while
      ``tau < (k + k') / w2``, 0.84 s with the paper's gains), and ``v_cmd / v = 1 +
      (s / k2) (1 / G + n2)`` adds c4 = tau / (w2 k2) on the fourth derivative of velocity
      to the ideal c1..c3. The
      horizontal acceleration is ``g`` times the tilt to first order, so the thrust's own
      lag does not enter it.

    ``motor_tau_s = 0`` gives :func:`velocity_response_inverse`'s coefficients and
    ``c4 = 0``, with c2's vertical entry 0.0, exactly. Units: s, s^2, s^3, s^4.
    """
    def channel(k2: float, n2: float, k: float, kk: float) -> tuple[float, float, float, float]:
        w2 = 1.0 + k * kk  # 1 / G = 1 + (k + k') / w2 s + s^2 / w2 + tau s^3 / w2
        return (1.0 + n2) / k2, (k + kk) / (w2 * k2), 1.0 / (w2 * k2), motor_tau_s / (w2 * k2)

    g = gains
    pitch_n = channel(g.k2, g.n2, g.k9, g.k10)
    roll_n = channel(g.k2, g.n2, g.k11, g.k12)
    pitch_e = channel(g.k4, g.n4, g.k9, g.k10)
    roll_e = channel(g.k4, g.n4, g.k11, g.k12)
    c1 = (0.5 * (pitch_n[0] + roll_n[0]), 0.5 * (pitch_e[0] + roll_e[0]), 1.0 / g.k6)
    c2 = (0.5 * (pitch_n[1] + roll_n[1]), 0.5 * (pitch_e[1] + roll_e[1]), motor_tau_s / g.k6)
    c3 = (0.5 * (pitch_n[2] + roll_n[2]), 0.5 * (pitch_e[2] + roll_e[2]), 0.0)
    c4 = (0.5 * (pitch_n[3] + roll_n[3]), 0.5 * (pitch_e[3] + roll_e[3]), 0.0)
    return c1, c2, c3, c4


class VelocityCommand(NamedTuple):
    """What the trajectory loop asks of the locomotion loop (NED m/s, rad, rad/s)."""

    velocity_ned_mps: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_radps: float


class LocomotionMemory(NamedTuple):
    """What the loop remembers between steps (all from its own previous step)."""

    velocity_ned_mps: tuple[float, float, float]
    pitch_d: float
    roll_d: float
    pitch_d_rate: float
    roll_d_rate: float
    started: bool


class LocomotionOutput(NamedTuple):
    """U1 (N) and U2..U4 (N m) of eq. 3, and the desired attitude (rad) for logs and plots."""

    u1: float
    u2: float
    u3: float
    u4: float
    roll_d: float
    pitch_d: float


def initial_locomotion_memory() -> LocomotionMemory:
    return LocomotionMemory((0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, False)


class LocomotionConstants(NamedTuple):
    """Gains and model numbers the loop multiplies, flattened once per controller.

    The loop runs at 250 Hz; looking these up through two dataclasses every step costs
    more than the arithmetic.
    """

    k2: float
    n2: float
    k4: float
    n4: float
    k6: float
    k7: float
    k8: float
    k9: float
    k10: float
    k11: float
    k12: float
    sin_max_tilt: float
    desired_rate_tau_s: float | None
    mass_kg: float
    gravity_mps2: float
    drag_x: float  # 1/2 rho C_T S per axis, N/(m/s)^2 (negative: it opposes motion)
    drag_y: float
    drag_z: float
    moment_x: float  # eq. 1 arm factor times 1/2 rho C_R S_a l_r^3, N m/(rad/s)^2
    moment_y: float
    moment_z: float
    inertia_x: float
    inertia_y: float
    inertia_z: float
    rotor_inertia: float
    u1_min_n: float
    u1_max_n: float


def locomotion_constants(gains: LocomotionGains, model: PlanarHexParams) -> LocomotionConstants:
    """Flatten ``gains`` and ``model`` for :func:`locomotion_step`."""
    g, m = gains, model
    half_rho = 0.5 * m.air_density_kgpm3
    k_m = half_rho * m.area_moment_m2 * m.arm_m ** 3
    weight = m.mass_kg * m.gravity_mps2
    return LocomotionConstants(
        g.k2, g.n2, g.k4, g.n4, g.k6, g.k7, g.k8, g.k9, g.k10, g.k11, g.k12,
        math.sin(g.max_tilt_rad), g.desired_rate_tau_s, m.mass_kg, m.gravity_mps2,
        half_rho * m.force_coeff_x * m.area_x_m2,
        half_rho * m.force_coeff_y * m.area_y_m2,
        half_rho * m.force_coeff_z * m.area_z_m2,
        k_m * m.moment_coeff_x,
        2.0 * (math.sqrt(3.0) / 4.0) * k_m * m.moment_coeff_y,
        k_m * m.moment_coeff_z,
        m.inertia_x_kgm2, m.inertia_y_kgm2, m.inertia_z_kgm2, m.rotor_inertia_kgm2,
        0.05 * weight, 6.0 * m.thrust_max_n,
    )


def locomotion_step(
    state: VehicleState,
    command: VelocityCommand,
    memory: LocomotionMemory,
    k: LocomotionConstants,
    dt_s: float,
    rotor_balance_radps: float = 0.0,
) -> tuple[LocomotionOutput, LocomotionMemory]:
    """One step of the locomotion loop (eqs. 8-33 with the errata above).

    ``rotor_balance_radps`` is G_r of eq. 1 for the thrusts last applied (the rotors' net
    spin), for the gyroscopic terms of eqs. 32-33.
    """
    (u1, u2, u3, u4, roll_d, pitch_d), new_memory = locomotion_values(state, command, memory, k, dt_s,
                                                                      rotor_balance_radps)
    return LocomotionOutput(u1, u2, u3, u4, roll_d, pitch_d), new_memory


def locomotion_values(
    state: VehicleState,
    command: VelocityCommand,
    memory: LocomotionMemory,
    k: LocomotionConstants,
    dt_s: float,
    rotor_balance_radps: float = 0.0,
) -> tuple[tuple[float, float, float, float, float, float], LocomotionMemory]:
    """:func:`locomotion_step` with its output as six plain floats (U1..U4, roll_d,
    pitch_d), the form the 250 Hz controller unpacks: compiled, a NamedTuple is made by a
    call through Python."""
    m = k.mass_kg
    roll, pitch, yaw = quat_to_euler(state.quaternion)
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    # Body rates to Euler rates (geometry.body_rates_to_euler_rates, inlined: same trig).
    p, q, r = state.body_rates_radps
    qr = q * sr + r * cr
    roll_rate = p + qr * sp / cp
    pitch_rate = q * cr - r * sr
    yaw_rate = qr / cp
    vn, ve, vd = state.velocity_ned_mps

    # Aerodynamic terms A1..A6 (eq. 4, our drag reading 16) from ground velocity: the
    # companion does not know the wind.
    r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    r20, r21, r22 = -sp, cp * sr, cp * cr
    ub = r00 * vn + r10 * ve + r20 * vd
    vb = r01 * vn + r11 * ve + r21 * vd
    wb = r02 * vn + r12 * ve + r22 * vd
    fx = k.drag_x * ub * abs(ub)
    fy = k.drag_y * vb * abs(vb)
    fz = k.drag_z * wb * abs(wb)
    a1 = r00 * fx + r01 * fy + r02 * fz
    a2 = r10 * fx + r11 * fy + r12 * fz
    a3 = r20 * fx + r21 * fy + r22 * fz
    a4 = k.moment_z * yaw_rate * abs(yaw_rate)
    a5 = k.moment_y * pitch_rate * abs(pitch_rate)
    a6 = k.moment_x * roll_rate * abs(roll_rate)

    # Measured acceleration: finite difference of velocity between control steps.
    started = memory.started
    if started:
        pv = memory.velocity_ned_mps
        acc_n, acc_e = (vn - pv[0]) / dt_s, (ve - pv[1]) / dt_s
    else:
        acc_n = acc_e = 0.0

    vn_d, ve_d, vd_d = command.velocity_ned_mps
    # Velocity loops (eqs. 8-16, errata 1 and 2): desired acceleration k z - n * measured.
    a_n = k.k2 * (vn_d - vn) - k.n2 * acc_n
    a_e = k.k4 * (ve_d - ve) - k.n4 * acc_e
    # Altitude channel (eq. 33, U1), with the actual tilt.
    tilt_cos = cp * cr
    if tilt_cos < 0.2:
        tilt_cos = 0.2
    u1 = (m * k.gravity_mps2 + a3 - m * k.k6 * (vd_d - vd)) / tilt_cos
    u1 = k.u1_min_n if u1 < k.u1_min_n else k.u1_max_n if u1 > k.u1_max_n else u1

    # Thrust direction the horizontal accelerations need (eqs. 15-16), and its inversion
    # to roll and pitch together (erratum 10), tilt limited.
    ux = (a1 - m * a_n) / u1
    uy = (m * a_e - a2) / u1
    horizontal = math.sqrt(ux * ux + uy * uy)
    limit = k.sin_max_tilt
    if horizontal > limit:
        ux *= limit / horizontal
        uy *= limit / horizontal
    roll_d = math.asin(sy * ux + cy * uy)
    pitch_d = math.asin((cy * ux - sy * uy) / math.cos(roll_d))

    # Desired angle rates for eq. 21: dropped, or filtered finite differences.
    tau = k.desired_rate_tau_s
    if started and tau is not None:
        alpha = dt_s / (tau + dt_s)
        pitch_d_rate = memory.pitch_d_rate + alpha * ((pitch_d - memory.pitch_d) / dt_s - memory.pitch_d_rate)
        roll_d_rate = memory.roll_d_rate + alpha * ((roll_d - memory.roll_d) / dt_s - memory.roll_d_rate)
    else:
        pitch_d_rate = roll_d_rate = 0.0

    ix, iy, iz = k.inertia_x, k.inertia_y, k.inertia_z
    ir_gr = k.rotor_inertia * rotor_balance_radps
    # Attitude channels (eqs. 18-32): z = angle error, z' = its rate error, and the
    # virtual rate error z_next = (desired rate + k z) - rate.
    z9 = pitch_d - pitch
    dz9 = pitch_d_rate - pitch_rate
    z10 = pitch_d_rate + k.k9 * z9 - pitch_rate
    u3 = iy * (z9 + k.k9 * dz9 + k.k10 * z10) - a5 - yaw_rate * roll_rate * (iz - ix) + ir_gr * roll_rate
    z11 = roll_d - roll
    dz11 = roll_d_rate - roll_rate
    z12 = roll_d_rate + k.k11 * z11 - roll_rate
    u4 = ix * (z11 + k.k11 * dz11 + k.k12 * z12) - a6 - pitch_rate * yaw_rate * (iy - iz) - ir_gr * pitch_rate
    z7 = wrap_pi(command.yaw_rad - yaw)
    dz7 = command.yaw_rate_radps - yaw_rate
    z8 = command.yaw_rate_radps + k.k7 * z7 - yaw_rate
    u2 = iz * (z7 + k.k7 * dz7 + k.k8 * z8) - a4 - roll_rate * pitch_rate * (ix - iy)

    new_memory = LocomotionMemory((vn, ve, vd), pitch_d, roll_d, pitch_d_rate, roll_d_rate, True)
    return (u1, u2, u3, u4, roll_d, pitch_d), new_memory
