"""Seed 000 planar hexrotor dynamics: eq. 1 / eq. 5 with the errata of docs/errata.md#seed-000.

State (eq. 2, the paper's order), plain floats::

    x = [n, vn, e, ve, d, vd, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate]

NED metres and m/s; ZYX Euler angles (psi, theta, gamma) and their time derivatives in
rad and rad/s. The angular equations of eq. 5 drive the Euler angles' second derivatives
directly (the paper's model); :func:`to_vehicle_state` converts to quaternion and body rates
with the exact kinematics so that every consumer sees the same :class:`VehicleState`.

Input ``u``: the six motor thrusts in newtons, motors at azimuth 30 + 60 (i - 1) deg
(eq. 34's geometry; erratum 6).

Errata applied (numbers as in docs/errata.md#seed-000):

* 5 - heading uses I_z, roll I_x; the roll gyroscopic term divides by I_x.
* 6 - roll arm from eq. 34 (l_r/2 and l_r), not sqrt(3)/2 l_r.
* 8 - moment coefficients C_Rz S_a, C_Ry S_a, C_Rx S_a as eq. 1 writes them.
* 9 - the velocity-product terms m (theta_dot z_dot - ...) of eq. 1 are not forces in an
  inertial frame; off unless ``PlanarPlantConfig.velocity_product_terms``.
* 16 (ours) - eq. 1 writes every aerodynamic force as W_a^2 along a fixed body axis, which
  pushes the same way whatever the direction of flight. We read it as per-axis quadratic
  drag on the body components of airspeed, F_i = 1/2 rho C_Ti S_i u_i |u_i| (C_Ti < 0, so
  it opposes motion), and the moments likewise on the rotation speed at the arm,
  M = 1/2 rho C_R S_a l_r (l_r w)|l_r w| with eq. 1's arm factors (1/2, sqrt(3)/4, 1/2).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from hexlink.airframe import PlanarHexParams
from hexlink.geometry import euler_rates_to_body_rates, euler_to_quat
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState
from sim.motors import clamp_thrusts
from sim.wind import CALM, Wind

__all__ = [
    "STATE_SIZE",
    "PlanarPlantConfig",
    "apply_ground",
    "derivative",
    "derivative_from_wrench",
    "initial_state",
    "motor_moments",
    "rotor_wrench",
    "step",
    "step_held",
    "step_lagging",
    "to_vehicle_state",
]

STATE_SIZE = 12
Wrench = tuple[float, float, float, float, float]  # U1 (N), U2..U4 (N m), G_r (rad/s)
_SQRT3_2 = math.sqrt(3.0) / 2.0
_SQRT3_4 = math.sqrt(3.0) / 4.0


@dataclass(frozen=True)
class PlanarPlantConfig:
    """Everything the plant's derivative needs besides state and input."""

    airframe: PlanarHexParams = field(default_factory=PlanarHexParams)
    wind: Wind = CALM
    velocity_product_terms: bool = False  # erratum 9: off by default, kept for study
    # What the derivative multiplies, flattened once in __post_init__ (fixed-size tuples:
    # the compiled build keeps them as plain floats).
    _k: tuple[float, float, float, float, float, float, float, float, float, float, float, float] = field(
        init=False, repr=False, compare=False)
    # The rotors: spin signs (six), thrust coefficient, arm l_r, yaw moment arm k_r; and the
    # thrust limits and the weight (N) the ground test compares the lift with.
    _rotors: tuple[float, float, float, float, float, float, float, float, float] = field(
        init=False, repr=False, compare=False)
    _limits: tuple[float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The derivative runs 4000 times per simulated second: flatten what it multiplies.
        p = self.airframe
        half_rho = 0.5 * p.air_density_kgpm3
        k_m = half_rho * p.area_moment_m2 * p.arm_m ** 3
        object.__setattr__(self, "_k", (
            p.mass_kg, p.gravity_mps2,
            half_rho * p.force_coeff_x * p.area_x_m2,
            half_rho * p.force_coeff_y * p.area_y_m2,
            half_rho * p.force_coeff_z * p.area_z_m2,
            k_m * p.moment_coeff_z,  # eq. 1 arm factors: 1/2 heading, sqrt(3)/4 pitch, 1/2 roll,
            2.0 * _SQRT3_4 * k_m * p.moment_coeff_y,  # on 1/2 rho C S_a l_r^3 w|w| (reading 16)
            k_m * p.moment_coeff_x,
            p.inertia_x_kgm2, p.inertia_y_kgm2, p.inertia_z_kgm2, p.rotor_inertia_kgm2,
        ))
        s1, s2, s3, s4, s5, s6 = p.spin_signs
        object.__setattr__(self, "_rotors", (s1, s2, s3, s4, s5, s6, p.thrust_coeff_n_per_radps2, p.arm_m,
                                             p.yaw_moment_arm_m))
        object.__setattr__(self, "_limits", (p.thrust_min_n, p.thrust_max_n, p.mass_kg * p.gravity_mps2))

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


def motor_moments(t: Sequence[float], params: PlanarHexParams) -> tuple[float, float, float, float]:
    """Eq. 3 / eq. 34: total thrust U1 (N) and the heading, pitch and roll moments U2..U4 (N m).

    The heading moment is ``k_r sum s_i T_i`` with the airframe's spin signs (+1 for a ``P``
    rotor; ``PlanarHexParams.rotor_spin``). Multiplying by +-1.0 and adding a negated term
    are exact, so for ``PNPNPN`` this is bit for bit eq. 34's ``k_r (T1 - T2 + ... - T6)``.
    """
    t1, t2, t3, t4, t5, t6 = t
    s1, s2, s3, s4, s5, s6 = params.spin_signs
    lr = params.arm_m
    u1 = t1 + t2 + t3 + t4 + t5 + t6
    u2 = params.yaw_moment_arm_m * (s1 * t1 + s2 * t2 + s3 * t3 + s4 * t4 + s5 * t5 + s6 * t6)
    u3 = _SQRT3_2 * lr * (t1 - t3 - t4 + t6)
    u4 = lr * (0.5 * (t4 + t6 - t1 - t3) + (t5 - t2))
    return u1, u2, u3, u4


def rotor_wrench(u: Sequence[float], params: PlanarHexParams) -> Wrench:
    """U1..U4 of eq. 3 and the gyroscopic G_r of eq. 1 (rad/s) for six thrusts."""
    t1, t2, t3, t4, t5, t6 = u
    s1, s2, s3, s4, s5, s6 = params.spin_signs
    kt = params.thrust_coeff_n_per_radps2
    # Rotor speeds from thrust; a P rotor (+k_r yaw reaction) spins about -z, so it counts
    # negative (the seed's odd rotors; exact sign flips, so PNPNPN is bit for bit as before).
    gr = (
        -s1 * math.sqrt(t1 / kt) - s2 * math.sqrt(t2 / kt) - s3 * math.sqrt(t3 / kt)
        - s4 * math.sqrt(t4 / kt) - s5 * math.sqrt(t5 / kt) - s6 * math.sqrt(t6 / kt)
    )
    return (*motor_moments(u, params), gr)


def derivative(t_s: float, x: Sequence[float], u: Sequence[float], config: PlanarPlantConfig) -> list[float]:
    """dx/dt of eq. 5 (seed 000) with errata 5, 6, 8, 9 and our drag reading 16.

    ``u`` are six motor thrusts in N, already within the motor limits.
    """
    t1, t2, t3, t4, t5, t6 = u
    return derivative_from_wrench(t_s, _as_list(x), _wrench(t1, t2, t3, t4, t5, t6, config), config)


def derivative_from_wrench(t_s: float, x: list[float], wrench: Wrench, config: PlanarPlantConfig) -> list[float]:
    """:func:`derivative` with the rotors' ``(U1, U2, U3, U4, G_r)`` already summed: they
    are constant over an RK4 step, so :func:`step` sums them once, not four times. The
    equations (errata 5, 8, 9, reading 16) are :func:`_rates`'s."""
    _, vn, _, ve, _, vd, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate = x
    u1, u2, u3, u4, gr = wrench
    wn, we, wd = _wind(t_s, config)
    return list(_rates(vn, ve, vd, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate, u1, u2, u3, u4, gr,
                       wn, we, wd, config))


def _wind(t_s: float, config: PlanarPlantConfig) -> tuple[float, float, float]:
    """The wind (NED m/s) at ``t_s``; still air is zero (``v - 0.0`` is ``v`` to the bit)."""
    if config.wind is CALM:
        return 0.0, 0.0, 0.0
    return config.wind.at(t_s)


# dx/dt as twelve floats, in the state's order: what the integrator adds up.
Rates = tuple[float, float, float, float, float, float, float, float, float, float, float, float]
_NAN12: Rates = (math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan,
                 math.nan, math.nan, math.nan)


def _rates(
    vn: float, ve: float, vd: float, yaw: float, yaw_rate: float, pitch: float, pitch_rate: float, roll: float,
    roll_rate: float, u1: float, u2: float, u3: float, u4: float, gr: float, wn: float, we: float, wd: float,
    config: PlanarPlantConfig,
) -> Rates:
    """dx/dt of eq. 5 (the module docstring) from the state's components that it depends on,
    the rotors' wrench and the wind (NED m/s): plain floats in and out, so that the compiled
    integrator (:func:`_rk4`) never boxes one."""
    m, g, drag_x, drag_y, drag_z, mom_z, mom_y, mom_x, ix, iy, iz, ir = config._k
    if math.isinf(yaw) or math.isinf(pitch) or math.isinf(roll):
        # Diverged (an airframe or gains the integrator cannot follow): math.cos would
        # raise; NaN reaches the flight judge instead, which ends the run as diverged.
        return _NAN12

    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    # Body-to-NED rotation (ZYX), columns = body axes in NED.
    r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    r20, r21, r22 = -sp, cp * sr, cp * cr

    an, ae, ad = vn - wn, ve - we, vd - wd  # airspeed (eq. 1 reading 16)
    ub = r00 * an + r10 * ae + r20 * ad
    vb = r01 * an + r11 * ae + r21 * ad
    wb = r02 * an + r12 * ae + r22 * ad
    fx = drag_x * ub * abs(ub)
    fy = drag_y * vb * abs(vb)
    fz = drag_z * wb * abs(wb)

    # Thrust acts along -z_body: the third column of R, times -U1 (eq. 1).
    acc_n = (-u1 * r02 + r00 * fx + r01 * fy + r02 * fz) / m
    acc_e = (-u1 * r12 + r10 * fx + r11 * fy + r12 * fz) / m
    acc_d = g + (-u1 * r22 + r20 * fx + r21 * fy + r22 * fz) / m
    if config.velocity_product_terms:
        acc_n += pitch_rate * vd - ve * yaw_rate
        acc_e += roll_rate * vd - vn * yaw_rate
        acc_d += pitch_rate * vn - roll_rate * ve

    a4 = mom_z * yaw_rate * abs(yaw_rate)
    a5 = mom_y * pitch_rate * abs(pitch_rate)
    a6 = mom_x * roll_rate * abs(roll_rate)
    yaw_acc = (u2 + a4 + roll_rate * pitch_rate * (ix - iy)) / iz
    pitch_acc = (u3 + a5 + yaw_rate * roll_rate * (iz - ix) - ir * roll_rate * gr) / iy
    roll_acc = (u4 + a6 + pitch_rate * yaw_rate * (iy - iz) + ir * pitch_rate * gr) / ix
    return (vn, acc_n, ve, acc_e, vd, acc_d, yaw_rate, yaw_acc, pitch_rate, pitch_acc, roll_rate, roll_acc)


def initial_state(position_ned_m: Sequence[float] = (0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> list[float]:
    """At rest, level, at ``position_ned_m`` (landed when down = 0)."""
    n, e, d = position_ned_m
    return [n, 0.0, e, 0.0, d, 0.0, yaw_rad, 0.0, 0.0, 0.0, 0.0, 0.0]


def apply_ground(x: list[float], u: Sequence[float], config: PlanarPlantConfig) -> list[float]:
    """The ground at down = 0: the vehicle cannot sink below it and rests on it.

    While the thrust's lifting component does not exceed the weight, a vehicle on the
    ground is landed: it stands level on its legs, with no velocity (friction) and no
    rotation. Heading is kept.
    """
    if x[4] < 0.0:
        return x
    p = config.airframe
    x[4] = 0.0
    if x[5] > 0.0:
        x[5] = 0.0
    lift = sum(u) * math.cos(x[8]) * math.cos(x[10])
    if lift <= p.mass_kg * p.gravity_mps2:
        x[1] = x[3] = x[5] = 0.0
        x[7] = x[8] = x[9] = x[10] = x[11] = 0.0
    return x


def step(t_s: float, x: Sequence[float], u: Sequence[float], config: PlanarPlantConfig, dt_s: float) -> list[float]:
    """Advance one fixed RK4 step with the thrusts ``u`` clamped to the motor limits."""
    return step_held(t_s, x, u, config, dt_s, 1)


def step_held(
    t_s: float, x: Sequence[float], u: Sequence[float], config: PlanarPlantConfig, dt_s: float, steps: int
) -> list[float]:
    """``steps`` RK4 steps with the thrusts ``u`` held (a control period of a slower
    controller), summing the rotors' wrench once: the same numbers as ``steps`` calls of
    :func:`step`, in less time."""
    low, high, _ = config._limits
    thrusts = clamp_thrusts(u, low, high)
    t1, t2, t3, t4, t5, t6 = thrusts
    u1, u2, u3, u4, gr = _wrench(t1, t2, t3, t4, t5, t6, config)
    y = _as_list(x)
    s: State = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11])
    for k in range(steps):
        s = _rk4(t_s + k * dt_s, s, u1, u2, u3, u4, gr, config, dt_s)
        if math.isinf(s[6]) or math.isinf(s[8]) or math.isinf(s[10]):
            return [math.nan] * 12  # diverged: NaN for the judge, not inf for math.cos
        if not s[4] < 0.0:
            s = _on_ground(s, thrusts, config)
    return list(s)


def step_lagging(
    t_s: float, x: Sequence[float], speeds_radps: Sequence[float], targets_radps: Sequence[float], gain: float,
    thrust_coeff: float, config: PlanarPlantConfig, dt_s: float, steps: int,
) -> tuple[list[float], list[float]]:
    """``steps`` physics steps with rotors that lag (:mod:`sim.rotors`): each first moves
    every rotor's speed (rad/s) towards its target by ``gain`` (``w + (c - w) gain``), then
    takes one RK4 step under the thrusts ``k w |w|`` of those speeds (clamped to the motor
    limits). The same numbers as :func:`step_held` called once per physics step with those
    thrusts. Returns the state and the rotor speeds at the end."""
    low, high, _ = config._limits
    w1, w2, w3, w4, w5, w6 = speeds_radps
    c1, c2, c3, c4, c5, c6 = targets_radps
    y = _as_list(x)
    s: State = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11])
    k = thrust_coeff
    for j in range(steps):
        w1, w2, w3 = w1 + (c1 - w1) * gain, w2 + (c2 - w2) * gain, w3 + (c3 - w3) * gain
        w4, w5, w6 = w4 + (c4 - w4) * gain, w5 + (c5 - w5) * gain, w6 + (c6 - w6) * gain
        t1, t2, t3 = _clamp(k * w1 * abs(w1), low, high), _clamp(k * w2 * abs(w2), low, high), _clamp(
            k * w3 * abs(w3), low, high)
        t4, t5, t6 = _clamp(k * w4 * abs(w4), low, high), _clamp(k * w5 * abs(w5), low, high), _clamp(
            k * w6 * abs(w6), low, high)
        u1, u2, u3, u4, gr = _wrench(t1, t2, t3, t4, t5, t6, config)
        s = _rk4(t_s + j * dt_s, s, u1, u2, u3, u4, gr, config, dt_s)
        if math.isinf(s[6]) or math.isinf(s[8]) or math.isinf(s[10]):
            s = _NAN12  # diverged: NaN for the judge, not inf for math.cos
        elif not s[4] < 0.0:
            s = _on_ground(s, [t1, t2, t3, t4, t5, t6], config)
    return list(s), [w1, w2, w3, w4, w5, w6]


State = Rates  # the twelve state variables, in the module docstring's order


def _clamp(thrust: float, low: float, high: float) -> float:
    """One thrust as :func:`sim.motors.clamp_thrusts` clamps it (NaN becomes ``low``)."""
    if not thrust >= low:
        return low
    return high if thrust > high else thrust


def _wrench(t1: float, t2: float, t3: float, t4: float, t5: float, t6: float,
            config: PlanarPlantConfig) -> Wrench:
    """:func:`rotor_wrench` of six thrusts (N) already within the limits, from the
    flattened constants: the same arithmetic, without a call through the airframe."""
    s1, s2, s3, s4, s5, s6, kt, lr, kr = config._rotors
    gr = (
        -s1 * math.sqrt(t1 / kt) - s2 * math.sqrt(t2 / kt) - s3 * math.sqrt(t3 / kt)
        - s4 * math.sqrt(t4 / kt) - s5 * math.sqrt(t5 / kt) - s6 * math.sqrt(t6 / kt)
    )
    u1 = t1 + t2 + t3 + t4 + t5 + t6
    u2 = kr * (s1 * t1 + s2 * t2 + s3 * t3 + s4 * t4 + s5 * t5 + s6 * t6)
    u3 = _SQRT3_2 * lr * (t1 - t3 - t4 + t6)
    u4 = lr * (0.5 * (t4 + t6 - t1 - t3) + (t5 - t2))
    return u1, u2, u3, u4, gr


def _on_ground(s: State, thrusts: list[float], config: PlanarPlantConfig) -> State:
    """:func:`apply_ground` for a state at or below the ground (down >= 0, or NaN)."""
    n, vn, e, ve, _, vd, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate = s
    if vd > 0.0:
        vd = 0.0
    lift = sum(thrusts) * math.cos(pitch) * math.cos(roll)
    if lift <= config._limits[2]:
        return (n, 0.0, e, 0.0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0, 0.0, 0.0)
    return (n, vn, e, ve, 0.0, vd, yaw, yaw_rate, pitch, pitch_rate, roll, roll_rate)


def _rk4(t: float, x: State, u1: float, u2: float, u3: float, u4: float, gr: float, config: PlanarPlantConfig,
         dt: float) -> State:
    """:func:`sim.integrate.rk4_step` of the plant's derivative, the same arithmetic in the
    same order (so the same numbers to the bit), written out on plain floats: compiled, a
    call through the generic integrator's callable, or a list per stage, boxes every number
    and costs several times the derivative's arithmetic."""
    h2 = 0.5 * dt
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = x
    # The wind at the step's start, middle and end (the two middle stages share theirs: the
    # same time, so the same wind).
    wn1, we1, wd1 = _wind(t, config)
    wn2, we2, wd2 = _wind(t + h2, config)
    wn4, we4, wd4 = _wind(t + dt, config)
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11 = _rates(
        x1, x3, x5, x6, x7, x8, x9, x10, x11, u1, u2, u3, u4, gr, wn1, we1, wd1, config)
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11 = _rates(
        x1 + h2 * a1, x3 + h2 * a3, x5 + h2 * a5, x6 + h2 * a6, x7 + h2 * a7, x8 + h2 * a8,
        x9 + h2 * a9, x10 + h2 * a10, x11 + h2 * a11, u1, u2, u3, u4, gr, wn2, we2, wd2, config)
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11 = _rates(
        x1 + h2 * b1, x3 + h2 * b3, x5 + h2 * b5, x6 + h2 * b6, x7 + h2 * b7, x8 + h2 * b8,
        x9 + h2 * b9, x10 + h2 * b10, x11 + h2 * b11, u1, u2, u3, u4, gr, wn2, we2, wd2, config)
    d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11 = _rates(
        x1 + dt * c1, x3 + dt * c3, x5 + dt * c5, x6 + dt * c6, x7 + dt * c7, x8 + dt * c8,
        x9 + dt * c9, x10 + dt * c10, x11 + dt * c11, u1, u2, u3, u4, gr, wn4, we4, wd4, config)
    h6 = dt / 6.0
    return (x0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0), x1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            x2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2), x3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            x4 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4), x5 + h6 * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
            x6 + h6 * (a6 + 2.0 * b6 + 2.0 * c6 + d6), x7 + h6 * (a7 + 2.0 * b7 + 2.0 * c7 + d7),
            x8 + h6 * (a8 + 2.0 * b8 + 2.0 * c8 + d8), x9 + h6 * (a9 + 2.0 * b9 + 2.0 * c9 + d9),
            x10 + h6 * (a10 + 2.0 * b10 + 2.0 * c10 + d10), x11 + h6 * (a11 + 2.0 * b11 + 2.0 * c11 + d11))


def to_vehicle_state(t_s: float, x: Sequence[float]) -> VehicleState:
    """The plant state as every controller reads it: NED, quaternion, body rates."""
    y = _as_list(x)  # indexed as a list: compiled, a generic sequence's items go through Python
    roll, pitch, yaw = y[10], y[8], y[6]
    rates = euler_rates_to_body_rates(roll, pitch, y[11], y[9], y[7])
    return VehicleState(
        t_s,
        (y[0], y[2], y[4]),
        (y[1], y[3], y[5]),
        euler_to_quat(roll, pitch, yaw),
        rates,
    )


def _as_list(x: Sequence[float]) -> list[float]:
    """The state as the list the integrator works on (the compiled build checks the type)."""
    return x if isinstance(x, list) else list(x)
