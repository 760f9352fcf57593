"""The omni-hex's fully actuated baseline, controller ``geometric``: a position PID with
acceleration feed-forward and Lee, Leok and McClamroch's geometric attitude law on SO(3).

Reference: T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV
on SE(3)", 49th IEEE Conference on Decision and Control, 2010 (arXiv:1003.2005v1; equation
numbers below are that version's). Lee's frame is ours: e3 points down, gravity is
``+m g e3``, R maps body to world, Omega is in the body frame.

Attitude (Lee's Section III)
----------------------------
* eq. 10: ``e_R = 1/2 vee(R_d^T R - R^T R_d)``, a body-frame vector. For the error rotation
  ``R_d^T R`` = angle theta about n it is ``sin(theta) n``; with the error quaternion
  ``q_e = q_d^* q = (w, v)`` it is ``2 w v`` (the same for q_e and -q_e: no short-way choice
  is needed, unlike a quaternion law). :func:`so3_error`.
* eq. 11: ``e_Omega = Omega - R^T R_d Omega_d``, Omega_d in the desired body frame (as the
  :class:`~hexlink.control.lyapunov.PoseCommand` has it).
* eq. 16: ``M = -k_R e_R - k_Omega e_Omega + Omega x J Omega
  - J (Omega^ R^T R_d Omega_d - R^T R_d Omega_dot_d)``. Near the reference it makes
  ``J e_Omega_dot = -k_R e_R - k_Omega e_Omega``.

Translation: the quadrotor's thrust direction is not needed
------------------------------------------------------------
Lee's quadrotor can push only along its body axis, so eqs. 12-15 turn the desired force
``-k_x e_x - k_v e_v - m g e3 + m x_ddot_d`` into a thrust along ``R e3`` and a commanded
attitude that tilts towards it. The omni-hex pushes in every body direction (seed 001's
eq. 9 is an exact inverse), so here the same desired world force, plus an integral term,
is rotated into the body, ``f_b = R^T F``, and the commanded attitude is the mission's
(the reference's) untouched: position and attitude are tracked independently, as eq. 29
of seed 001 does.

Gains from the airframe
-----------------------
:class:`GeometricGains` holds natural frequencies and damping ratios, so its defaults suit
any airframe; the law multiplies them by the controller's model: ``k_x = m wn^2``,
``k_v = 2 zeta wn m``, ``k_i = m wn^2 a`` (a: the integral's rate, 1/s), and per body axis
``k_R = J_i wn_R^2``, ``k_Omega = 2 zeta_R wn_R J_i``. With this airframe's isotropic
inertia (J = 0.01 I kg m^2) these are Lee's scalar gains; an anisotropic J gets the same
closed-loop frequency on every axis (diagonal gains, which Lee's scalar proof does not
cover). The position loop's defaults are ``lyapunov``'s (K1 = 1, K2 = 2: wn = 1 rad/s,
zeta = 1); the attitude loop's are faster (wn_R = 6 rad/s, zeta_R = 1: k_R = 0.36 N m,
k_Omega = 0.12 N m s), well inside the 1.77 N m the allocation can add about any axis
(:func:`hexlink.control.attitude_shaper.torque_authority_nm`) and slow beside the rotors'
0.025 s lag (9 deg of phase at 6 rad/s).

Integral: the position error it integrates is clipped per axis to
``integral_error_limit_m`` (a 10 m step winds it by at most that much per second instead
of ten times as much), and the integral's acceleration is bounded by
``integral_limit_mps2``; both are anti-windup, and ``position_integral_per_s = 0`` makes
the loop a PD.

Plain floats, no numpy: this runs at 250 Hz (compiled with mypyc, setup.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from hexlink.airframe import OmniHexParams
from hexlink.control.lyapunov import (
    PoseCommand,
    _rotate_inverse,  # one R^T v for both omni laws
    attitude_error,
)
from hexlink.geometry import Quat, Vec3
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = [
    "GeometricGains",
    "geometric_wrench",
    "hold_force_ned",
    "so3_error",
]


@dataclass(frozen=True)
class GeometricGains:
    """Gains of ``geometric`` as frequencies and damping ratios (module docstring, "Gains from
    the airframe"); the law scales them by the model's mass and inertia.

    Attributes
    ----------
    position_natural_frequency_radps : wn of the position loop, rad/s (lyapunov's: 1)
    position_damping_ratio : zeta of the position loop (lyapunov's: 1)
    position_integral_per_s : a, the integral's rate, 1/s: ``k_i = m wn^2 a`` (0: PD)
    integral_error_limit_m : each axis of the integrated position error is clipped to this, m
    integral_limit_mps2 : bound on each axis of the integral's acceleration, m/s^2
    attitude_natural_frequency_radps : wn_R of the attitude loop, rad/s
    attitude_damping_ratio : zeta_R of the attitude loop
    """

    position_natural_frequency_radps: float = 1.0
    position_damping_ratio: float = 1.0
    position_integral_per_s: float = 0.1
    integral_error_limit_m: float = 0.25
    integral_limit_mps2: float = 2.0
    attitude_natural_frequency_radps: float = 6.0
    attitude_damping_ratio: float = 1.0

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


def so3_error(quaternion: Quat, desired: Quat) -> Vec3:
    """Lee's eq. 10, ``e_R = 1/2 vee(R_d^T R - R^T R_d)``, in the body frame (FRD).

    ``quaternion`` and ``desired`` are body (FRD) to NED; ``R_d^T R`` is the rotation of the
    error quaternion ``q_e = q_d^* q``, and for a rotation (w, v) the skew part's vee is
    ``2 w v`` (``sin(theta) n``): zero at the reference and at 180 deg from it."""
    ew, ex, ey, ez = attitude_error(quaternion, desired)
    k = 2.0 * ew
    return (k * ex, k * ey, k * ez)


def _clip(value: float, bound: float) -> float:
    return bound if value > bound else -bound if value < -bound else value


def hold_force_ned(integral_m_s: Vec3, model: OmniHexParams, gains: GeometricGains) -> Vec3:
    """The force (NED, N) :func:`geometric_wrench` asks for with no error and no reference
    acceleration: the weight's support and the integral's steady force. The allocation keeps
    it whole at the thrust limits and scales the rest (:mod:`hexlink.control.omni_allocation`)."""
    m, wn = model.mass_kg, gains.position_natural_frequency_radps
    ki = m * wn * wn * gains.position_integral_per_s
    return (-ki * integral_m_s[0], -ki * integral_m_s[1], -ki * integral_m_s[2] - m * model.gravity_mps2)


def geometric_wrench(
    state: VehicleState,
    command: PoseCommand,
    integral_m_s: Vec3,
    model: OmniHexParams,
    gains: GeometricGains,
    dt: float,
) -> tuple[Vec3, Vec3, Vec3]:
    """Controller ``geometric``: the body wrench for ``command`` and the new position integral.

    Parameters
    ----------
    state : VehicleState (NED position/velocity, body-to-NED quaternion, FRD rates)
    command : PoseCommand: position, attitude, velocity, acceleration feed-forward (NED) and
        the attitude's rate and angular acceleration in the desired body frame
    integral_m_s : the integral of the clipped position error so far, NED, m s
    model : the controller's model (m, J, g)
    gains : GeometricGains
    dt : the control period, s (the integral's step)

    Returns
    -------
    (force_body_n, torque_body_nm, integral_m_s): FRD force (N) and torque (N m), and the
    integral including this step's error.
    """
    m, g = model.mass_kg, model.gravity_mps2
    wn, zeta = gains.position_natural_frequency_radps, gains.position_damping_ratio
    kx, kv = m * wn * wn, 2.0 * zeta * wn * m
    rate = gains.position_integral_per_s
    ki = kx * rate
    # The integral state is bounded so that its acceleration k_i I / m stays within the limit.
    bound = gains.integral_limit_mps2 / (wn * wn * rate) if rate > 0.0 and wn > 0.0 else 0.0
    band = gains.integral_error_limit_m

    p, v = state.position_ned_m, state.velocity_ned_mps
    c, cv, ca = command.position_ned_m, command.velocity_ned_mps, command.acceleration_ned_mps2
    ex, ey, ez = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    evx, evy, evz = v[0] - cv[0], v[1] - cv[1], v[2] - cv[2]
    if ki > 0.0:
        # An axis moving faster than wn * band relative to the reference is in a transient,
        # not held off by a steady force: its error is not integrated (anti-windup).
        speed = wn * band
        ix = _clip(integral_m_s[0] + (dt * _clip(ex, band) if abs(evx) <= speed else 0.0), bound)
        iy = _clip(integral_m_s[1] + (dt * _clip(ey, band) if abs(evy) <= speed else 0.0), bound)
        iz = _clip(integral_m_s[2] + (dt * _clip(ez, band) if abs(evz) <= speed else 0.0), bound)
    else:
        ix = iy = iz = 0.0
    # The desired world force of Lee's eq. 12, -k_x e_x - k_v e_v - m g e3 + m x_ddot_d, plus
    # the integral; fully actuated, it is rotated into the body instead of tilted towards.
    force_ned = (
        m * ca[0] - kx * ex - kv * evx - ki * ix,
        m * ca[1] - kx * ey - kv * evy - ki * iy,
        m * ca[2] - kx * ez - kv * evz - ki * iz - m * g,
    )
    force_body = _rotate_inverse(state.quaternion, force_ned)

    # Eqs. 10-11: e_R, and e_Omega with R^T R_d = R(q_e)^T mapping desired-body to body.
    e = attitude_error(state.quaternion, command.quaternion)
    two_w = 2.0 * e[0]
    rx, ry, rz = two_w * e[1], two_w * e[2], two_w * e[3]
    wd = command.body_rates_radps
    wdd = command.angular_acceleration_radps2
    bx, by, bz = _rotate_inverse(e, wd) if (wd[0] or wd[1] or wd[2]) else (0.0, 0.0, 0.0)
    fx, fy, fz = _rotate_inverse(e, wdd) if (wdd[0] or wdd[1] or wdd[2]) else (0.0, 0.0, 0.0)
    op, oq, orr = state.body_rates_radps
    wx, wy, wz = op - bx, oq - by, orr - bz
    # Feed-forward of eq. 16: R^T R_d Omega_dot_d - Omega x (R^T R_d Omega_d).
    fx -= oq * bz - orr * by
    fy -= orr * bx - op * bz
    fz -= op * by - oq * bx
    jx, jy, jz = model.inertia_x_kgm2, model.inertia_y_kgm2, model.inertia_z_kgm2
    wr, zr = gains.attitude_natural_frequency_radps, gains.attitude_damping_ratio
    kr, kw = wr * wr, 2.0 * zr * wr  # per unit inertia: k_R = J wn_R^2, k_Omega = 2 zeta_R wn_R J
    torque_body = (
        jx * (-kr * rx - kw * wx + fx) + (oq * jz * orr - orr * jy * oq),
        jy * (-kr * ry - kw * wy + fy) + (orr * jx * op - op * jz * orr),
        jz * (-kr * rz - kw * wz + fz) + (op * jy * oq - oq * jx * op),
    )
    return force_body, torque_body, (ix, iy, iz)
