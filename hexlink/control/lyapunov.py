"""Seed 001 controllers: the Lyapunov inverse-dynamics PD law (eq. 29) and a variant with a
disturbance estimate.

Controllers
-----------
``lyapunov``
    :func:`lyapunov_wrench`, eq. 29 of seed 001 with the errata of docs/errata.md#seed-001:

    * erratum 1 (eq. 25 and g_2): the feed-forward terms are ``-v_bar_dot``,
      ``-D~ w_bar_dot`` and ``[w~ x] D~ w_bar``; the printed derivatives of the errors make
      the law an algebraic loop;
    * erratum 2 (eq. 21): ``w~ = w - D~ w_bar`` (the only reading for which eq. 26 holds);
    * erratum 3: ``B^-1 = diag(m D, J)`` uses the ABSOLUTE attitude D = D^{b/g};
    * erratum 5: the force command is a 3-vector, g = 9.81 (the airframe's gravity);
    * erratum 6: the attitude error is taken from quaternions on the short way and its
      Gibbs vector is bounded (below).
``lyapunov-di``
    :func:`lyapunov_di_step`, the same law plus a momentum-style disturbance observer on the
    translational and rotational accelerations (explicit memory :class:`LyapunovDIMemory`).

Frames
------
The paper writes the law in a z-up ground frame with passive attitude matrices. hexlink's
NED/FRD frames are the paper's rotated 180 deg about x (``sim.omni_hex.PAPER_TO_NED``), a
proper rotation C. Every term of eq. 29 is a vector, cross product or rotation, and the
gains are diagonal, so ``C u_paper(x_paper) = u_FRD(x_FRD)``: the law is written here
directly in NED/FRD (the tests check this against an independent numpy evaluation in the
paper's frame). In quaternion form ``D~ = D^{b/g} D^{g/b_bar}`` is ``R(q_e)^T`` with
``q_e = q_bar^* q`` (body relative to the desired body), and its Gibbs vector is
``sigma~ = q_e,vec / q_e,w`` (eq. 15 with Shuster's passive convention).

Gibbs singularity (erratum 6) -- the choice made here
-----------------------------------------------------
sigma = tan(theta/2) n grows without bound as the error angle theta -> 180 deg, and the
torque term ``M(sigma)^T K sigma = (k/2)(1 + |sigma|^2) sigma`` grows like |sigma|^3. The law
uses ``sigma_s = sigma min(1, s_max / |sigma|)`` in place of sigma (in M too), with
``s_max = gains.gibbs_limit = tan(60 deg)``. Below 120 deg (every step the paper flies is at
most 90 deg) nothing changes. Above, the attitude feedback has the constant size
``(k/2) s_max (1 + s_max^2)`` along the short-way axis. Because the attitude stiffness is
isotropic (k I3, as the paper's 3 I3), this feedback is exactly ``M(sigma)^T grad U`` of
the radial potential ``U(s) = k s^2/2`` for s <= s_max and
``k s_max^2/2 + k s_max (1 + s_max^2)(atan s - atan s_max)`` beyond, which is bounded
(it is the paper's potential wherever the paper's is finite). So eq. 32 with U in place of
``k |sigma|^2 / 2`` is still a Lyapunov function with ``dV/dt = -x2~^T K2 x2~`` (eq. 34),
and LaSalle's argument of Theorem 1 goes through unchanged for every error below 180 deg.
:func:`lyapunov_value` returns that V.

Everything is plain floats (no numpy): this runs at 250 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hexlink.airframe import OmniHexParams
from hexlink.geometry import Quat, Vec3
from hexlink.pickling import reduce_by_init
from hexlink.state import VehicleState

__all__ = [
    "LyapunovDIMemory",
    "LyapunovGains",
    "PoseCommand",
    "attitude_error",
    "hold_force_ned",
    "lyapunov_di_step",
    "lyapunov_value",
    "lyapunov_wrench",
]

_ZERO3: Vec3 = (0.0, 0.0, 0.0)


class PoseCommand(NamedTuple):
    """The state command x_bar of seed 001 (Section 3), in NED/FRD.

    Fields
    ------
    position_ned_m : r_bar, metres about home
    quaternion : desired attitude (w, x, y, z), body (FRD) to NED
    velocity_ned_mps : v_bar, m/s (the paper's mission: zero)
    body_rates_radps : w_bar, rad/s, in the DESIRED body frame (erratum 2)
    acceleration_ned_mps2 : v_bar_dot, m/s^2 (erratum 1)
    angular_acceleration_radps2 : w_bar_dot, rad/s^2, in the desired body frame
    """

    position_ned_m: Vec3
    quaternion: Quat
    velocity_ned_mps: Vec3 = _ZERO3
    body_rates_radps: Vec3 = _ZERO3
    acceleration_ned_mps2: Vec3 = _ZERO3
    angular_acceleration_radps2: Vec3 = _ZERO3


@dataclass(frozen=True)
class LyapunovGains:
    """Gains of eq. 29, diagonal; defaults are the paper's (Section 4).

    Attributes
    ----------
    position_stiffness : K1 position block, 1/s^2 per NED axis (paper: I3)
    attitude_stiffness : K1 attitude block k, K1 = k I3, 1/s^2 (paper: 3). A scalar because
        the bounded attitude potential (module docstring) needs an isotropic stiffness.
    velocity_damping : K2 velocity block, 1/s per NED axis (paper: 2 I3)
    rate_damping : K2 body-rate block, 1/s per FRD axis (paper: 2 I3)
    gibbs_limit : bound s_max on |sigma~| (not in the paper; erratum 6): tan(60 deg), so the
        law is the paper's for every attitude error below 120 deg
    observer_bandwidth_per_s : ``lyapunov-di`` only: bandwidth of the disturbance estimate,
        10x the position loop's 1 rad/s poles and 25x below the 250 Hz control rate
    """

    position_stiffness: Vec3 = (1.0, 1.0, 1.0)
    attitude_stiffness: float = 3.0
    velocity_damping: Vec3 = (2.0, 2.0, 2.0)
    rate_damping: Vec3 = (2.0, 2.0, 2.0)
    gibbs_limit: float = math.sqrt(3.0)
    observer_bandwidth_per_s: float = 10.0

    def __reduce__(self) -> tuple[type, tuple]:
        return reduce_by_init(self)  # picklable when compiled (hexlink.pickling)


def attitude_error(quaternion: Quat, desired: Quat) -> Quat:
    """Short-way error quaternion ``q_e = desired^* q`` with ``q_e,w >= 0``.

    ``R(q_e)^T`` is D~ of eq. 19: it maps desired-body components to body components.
    """
    w, x, y, z = quaternion
    dw, dx, dy, dz = desired
    ew = dw * w + dx * x + dy * y + dz * z
    ex = dw * x - w * dx - dy * z + dz * y
    ey = dw * y - w * dy - dz * x + dx * z
    ez = dw * z - w * dz - dx * y + dy * x
    if ew < 0.0:  # q and -q are one rotation: take the one that turns less than 180 deg
        return (-ew, -ex, -ey, -ez)
    return (ew, ex, ey, ez)


def _rotate_inverse(q: Quat, v: Vec3) -> Vec3:
    """``R(q)^T v`` for a unit quaternion q (active body-to-world R)."""
    w, x, y, z = q[0], -q[1], -q[2], -q[3]
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (
        v[0] + w * tx + y * tz - z * ty,
        v[1] + w * ty + z * tx - x * tz,
        v[2] + w * tz + x * ty - y * tx,
    )


def _rotate(q: Quat, v: Vec3) -> Vec3:
    """``R(q) v`` for a unit quaternion q."""
    return _rotate_inverse((q[0], -q[1], -q[2], -q[3]), v)


def hold_force_ned(accel_disturbance: Vec3, model: OmniHexParams) -> Vec3:
    """The force (NED, N) eq. 29 asks for with no error and no reference acceleration: the
    weight's support, less the estimated disturbance d_hat (``lyapunov-di``; zero for
    ``lyapunov``). The allocation keeps it whole at the thrust limits and scales the rest
    (:mod:`hexlink.control.omni_allocation`)."""
    m = model.mass_kg
    dn, de, dd = accel_disturbance
    return (-m * dn, -m * de, -m * (dd + model.gravity_mps2))


def _wrench(
    state: VehicleState,
    command: PoseCommand,
    model: OmniHexParams,
    gains: LyapunovGains,
    accel_disturbance: Vec3,
    angular_disturbance: Vec3,
) -> tuple[Vec3, Vec3]:
    """Eq. 29 (with errata 1-3, 5, 6) plus an estimated disturbance d_hat on x2~_dot.

    The model is ``x2_dot = g2 + B u + d``; inverse dynamics cancels ``g2 + d_hat``, so the
    closed loop is eq. 31 whenever ``d_hat = d`` (zero for an exact model).
    """
    pn, pe, pd = state.position_ned_m
    vn, ve, vd = state.velocity_ned_mps
    q = state.quaternion
    p, qr, r = state.body_rates_radps
    cn, ce, cd = command.position_ned_m
    cvn, cve, cvd = command.velocity_ned_mps
    an, ae, ad = command.acceleration_ned_mps2
    kp, kv = gains.position_stiffness, gains.velocity_damping
    dn, de, dd = accel_disturbance

    # Translation: a = v_bar_dot - K1 r~ - K2 v~ - d_hat; f_b = m D (a - g e3), where D is the
    # absolute attitude R^T (erratum 3) and e3 points down in NED (the paper's -g e3 up).
    m = model.mass_kg
    force_ned = (
        m * (an - kp[0] * (pn - cn) - kv[0] * (vn - cvn) - dn),
        m * (ae - kp[1] * (pe - ce) - kv[1] * (ve - cve) - de),
        m * (ad - kp[2] * (pd - cd) - kv[2] * (vd - cvd) - dd - model.gravity_mps2),
    )
    force_body = _rotate_inverse(q, force_ned)

    # Attitude error on the short way and its Gibbs vector, bounded at gibbs_limit.
    e = attitude_error(q, command.quaternion)
    ew, ex, ey, ez = e
    norm_v = math.sqrt(ex * ex + ey * ey + ez * ez)
    s_max = gains.gibbs_limit
    scale = s_max / norm_v if norm_v > s_max * ew else 1.0 / ew
    sx, sy, sz = ex * scale, ey * scale, ez * scale
    # M(sigma)^T (k sigma) = (k/2)(sigma sigma^T sigma - sigma x sigma + sigma)
    #                      = (k/2)(1 + |sigma|^2) sigma   (isotropic k).
    c = 0.5 * gains.attitude_stiffness * (1.0 + sx * sx + sy * sy + sz * sz)

    # w~ = w - D~ w_bar (erratum 2); feed-forward D~ w_bar_dot - w~ x D~ w_bar (erratum 1).
    wb = command.body_rates_radps
    wbd = command.angular_acceleration_radps2
    if wb[0] or wb[1] or wb[2]:
        bx, by, bz = _rotate_inverse(e, wb)
    else:
        bx = by = bz = 0.0
    ox, oy, oz = p - bx, qr - by, r - bz
    if wbd[0] or wbd[1] or wbd[2]:
        fx, fy, fz = _rotate_inverse(e, wbd)
    else:
        fx = fy = fz = 0.0
    fx -= oy * bz - oz * by
    fy -= oz * bx - ox * bz
    fz -= ox * by - oy * bx

    kw = gains.rate_damping
    hx, hy, hz = angular_disturbance
    jx, jy, jz = model.inertia_x_kgm2, model.inertia_y_kgm2, model.inertia_z_kgm2
    # tau = J (-M^T K sigma - K2 w~ + feed-forward - d_hat) + w x J w.
    torque_body = (
        jx * (-c * sx - kw[0] * ox + fx - hx) + (qr * jz * r - r * jy * qr),
        jy * (-c * sy - kw[1] * oy + fy - hy) + (r * jx * p - p * jz * r),
        jz * (-c * sz - kw[2] * oz + fz - hz) + (p * jy * qr - qr * jx * p),
    )
    return force_body, torque_body


def lyapunov_wrench(
    state: VehicleState, command: PoseCommand, model: OmniHexParams, gains: LyapunovGains
) -> tuple[Vec3, Vec3]:
    """Controller ``lyapunov``: the force and torque of eq. 29, seed 001, in FRD.

    ``u = -B^-1 (A^T K1 x1~ + K2 x2~ + g2)`` with errata 1-3, 5 and 6 (module docstring).

    Parameters
    ----------
    state : VehicleState (NED position/velocity, body-to-NED quaternion, FRD rates)
    command : PoseCommand
    model : OmniHexParams, the controller's model of the vehicle (m, J, g)
    gains : LyapunovGains

    Returns
    -------
    (force_body_n, torque_body_nm), two 3-tuples in FRD (N, N m).
    """
    return _wrench(state, command, model, gains, _ZERO3, _ZERO3)


def lyapunov_value(state: VehicleState, command: PoseCommand, gains: LyapunovGains) -> float:
    """V of eq. 32, ``x1~^T K1 x1~ / 2 + |x2~|^2 / 2``, with the bounded attitude potential.

    For |sigma~| <= gibbs_limit this is eq. 32 exactly; beyond, ``k |sigma|^2 / 2`` is
    replaced by the potential of the bounded law (module docstring), which is finite up
    to 180 deg. x2~ = (v~, w~) uses erratum 2.
    """
    pos = state.position_ned_m
    vel = state.velocity_ned_mps
    kp = gains.position_stiffness
    v = 0.0
    for i in range(3):
        dr = pos[i] - command.position_ned_m[i]
        dv = vel[i] - command.velocity_ned_mps[i]
        v += 0.5 * kp[i] * dr * dr + 0.5 * dv * dv
    e = attitude_error(state.quaternion, command.quaternion)
    norm_v = math.sqrt(e[1] * e[1] + e[2] * e[2] + e[3] * e[3])
    k, s_max = gains.attitude_stiffness, gains.gibbs_limit
    s = norm_v / e[0] if e[0] > 0.0 else math.inf
    if s <= s_max:
        v += 0.5 * k * s * s
    else:
        v += k * (0.5 * s_max * s_max + s_max * (1.0 + s_max * s_max) * (math.atan(s) - math.atan(s_max)))
    wb = _rotate_inverse(e, command.body_rates_radps)
    for i in range(3):
        dw = state.body_rates_radps[i] - wb[i]
        v += 0.5 * dw * dw
    return v


class LyapunovDIMemory(NamedTuple):
    """What ``lyapunov-di`` keeps between steps. ``LyapunovDIMemory()`` is a fresh start.

    Fields
    ------
    started : False until the first step has seeded the observer
    velocity_estimate_ned_mps : observer's predicted velocity, m/s
    rates_estimate_radps : observer's predicted body rates, rad/s (FRD)
    accel_disturbance_ned_mps2 : d_hat on dv/dt (NED), m/s^2
    angular_disturbance_radps2 : d_hat on dw/dt (FRD), rad/s^2
    force_body_n, torque_body_nm : the wrench commanded at the previous step
    quaternion, body_rates_radps : attitude and rates measured at the previous step
    """

    started: bool = False
    velocity_estimate_ned_mps: Vec3 = _ZERO3
    rates_estimate_radps: Vec3 = _ZERO3
    accel_disturbance_ned_mps2: Vec3 = _ZERO3
    angular_disturbance_radps2: Vec3 = _ZERO3
    force_body_n: Vec3 = _ZERO3
    torque_body_nm: Vec3 = _ZERO3
    quaternion: Quat = (1.0, 0.0, 0.0, 0.0)
    body_rates_radps: Vec3 = _ZERO3


def _gyroscopic(w: Vec3, model: OmniHexParams) -> Vec3:
    """``w x J w`` for the model's diagonal inertia."""
    p, q, r = w
    hx, hy, hz = model.inertia_x_kgm2 * p, model.inertia_y_kgm2 * q, model.inertia_z_kgm2 * r
    return (q * hz - r * hy, r * hx - p * hz, p * hy - q * hx)


def _observe(
    state: VehicleState, memory: LyapunovDIMemory, model: OmniHexParams, bandwidth: float, dt: float
) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """One step of the disturbance observer; returns (v_hat, w_hat, d_hat_v, d_hat_w).

    Momentum-observer form (a velocity is a momentum per unit mass): the model velocity
    ``v_hat`` integrates the model acceleration plus ``d_hat``, and ``d_hat = L (v - v_hat)``,
    so ``d_hat`` follows the true disturbance through a first-order lag of bandwidth L
    without differentiating a measurement. The force held in the body over the last
    period is rotated to NED at both ends and averaged (trapezoid), so with an exact model
    ``d_hat`` stays at the integration-error level.
    """
    if not memory.started:
        return state.velocity_ned_mps, state.body_rates_radps, _ZERO3, _ZERO3
    m, g = model.mass_kg, model.gravity_mps2
    f_prev = _rotate(memory.quaternion, memory.force_body_n)
    f_now = _rotate(state.quaternion, memory.force_body_n)
    h = 0.5 / m
    en, ee, ed = memory.velocity_estimate_ned_mps
    dn, de, dd = memory.accel_disturbance_ned_mps2
    v_hat = (
        en + dt * (h * (f_prev[0] + f_now[0]) + dn),
        ee + dt * (h * (f_prev[1] + f_now[1]) + de),
        ed + dt * (h * (f_prev[2] + f_now[2]) + g + dd),
    )
    vn, ve, vd = state.velocity_ned_mps
    d_v = (bandwidth * (vn - v_hat[0]), bandwidth * (ve - v_hat[1]), bandwidth * (vd - v_hat[2]))
    ga = _gyroscopic(memory.body_rates_radps, model)
    gb = _gyroscopic(state.body_rates_radps, model)
    tx, ty, tz = memory.torque_body_nm
    wx, wy, wz = memory.rates_estimate_radps
    hx, hy, hz = memory.angular_disturbance_radps2
    w_hat = (
        wx + dt * ((tx - 0.5 * (ga[0] + gb[0])) / model.inertia_x_kgm2 + hx),
        wy + dt * ((ty - 0.5 * (ga[1] + gb[1])) / model.inertia_y_kgm2 + hy),
        wz + dt * ((tz - 0.5 * (ga[2] + gb[2])) / model.inertia_z_kgm2 + hz),
    )
    p, q, r = state.body_rates_radps
    d_w = (bandwidth * (p - w_hat[0]), bandwidth * (q - w_hat[1]), bandwidth * (r - w_hat[2]))
    return v_hat, w_hat, d_v, d_w


def lyapunov_di_step(
    state: VehicleState,
    command: PoseCommand,
    memory: LyapunovDIMemory,
    model: OmniHexParams,
    gains: LyapunovGains,
    dt: float,
) -> tuple[Vec3, Vec3, LyapunovDIMemory]:
    """Controller ``lyapunov-di``: eq. 29 (as :func:`lyapunov_wrench`) plus a disturbance
    estimate, so that a wrong mass or inertia leaves no steady offset.

    The paper's model ``x2~_dot = g2 + B u`` (eq. 23) becomes ``g2 + B u + d`` with d an
    unknown acceleration (translational, NED) and angular acceleration (FRD); a mass or
    inertia error, a payload or a steady wind all show up as d. The observer
    (:func:`_observe`) estimates d, and the inverse dynamics cancels ``g2 + d_hat`` instead
    of g2. With an exact model d = 0 and d_hat stays ~0, so the response is the paper's.

    Parameters
    ----------
    state, command, model, gains : as :func:`lyapunov_wrench`
    memory : LyapunovDIMemory from the previous step (``LyapunovDIMemory()`` to start)
    dt : time since the previous step, s (the control period)

    Returns
    -------
    (force_body_n, torque_body_nm, memory). The observer assumes the returned wrench is
    delivered; when the allocation scales it down, the shortfall is seen as disturbance.
    """
    v_hat, w_hat, d_v, d_w = _observe(state, memory, model, gains.observer_bandwidth_per_s, dt)
    force, torque = _wrench(state, command, model, gains, d_v, d_w)
    new_memory = LyapunovDIMemory(
        started=True,
        velocity_estimate_ned_mps=v_hat,
        rates_estimate_radps=w_hat,
        accel_disturbance_ned_mps2=d_v,
        angular_disturbance_radps2=d_w,
        force_body_n=force,
        torque_body_nm=torque,
        quaternion=state.quaternion,
        body_rates_radps=state.body_rates_radps,
    )
    return force, torque, new_memory
