"""Seed 001's fully actuated hexarotor with one rotor lost: what five rotors still hold.

Derivation (FRD, :func:`sim.omni_hex.wrench_from_thrusts`, docs/airframes.md#omni-hex-with-five-rotors).
The six rotors come in three pairs along the body axes, (1, 2) along z, (3, 4) along x and
(5, 6) along y. With each pair's sum ``s_p`` and difference ``d_p`` (``s_12 = f1 + f2``,
``d_12 = f1 - f2``, ...) the wrench splits in two: the force depends on the sums alone,

    F = (s_34, -s_56, -s_12),   i.e.  s_p = F . a_p,   a_12 = -z, a_34 = +x, a_56 = -y,

and the torque on the differences alone, ``tau = T d`` with ``d = (d_12, d_34, d_56)`` and

    T = [[0, k, -l], [l, 0, -k], [-k, -l, 0]],   det T = k^3 + l^3 > 0,
    T^-1 = [[-k l, l^2, -k^2], [k^2, -k l, -l^2], [-l^2, -k^2, -k l]] / (k^3 + l^3),

(l the arm, k = k_tau / k_f). Six rotors give every (s, d), hence every wrench (eq. 9). When
rotor j of pair p stops, ``s_p = f_other = -d_p`` (j odd) or ``+d_p`` (j even): the sum and the
difference of that pair are one number. So the five rotors still give all three torques
(d is T^-1 tau, whatever it is) and any force in the plane of the two intact pairs' axes (their
sums are free), but the force along the broken pair's axis is tied to the torque demand:

    F . a_p = sigma_j (T^-1 tau)_p,   sigma_j = -1 for j odd, +1 for j even

(:func:`tied_force`). In particular, with no torque, no force at all along the broken axis.

To hold position the vehicle therefore needs an attitude that puts the desired force (the
weight plus what the position loop asks for) in the plane of the intact pairs: the broken
pair's axis perpendicular to it. :func:`freed_attitude` turns an attitude by the least
rotation that does this; the heading about the force is kept as far as that allows. The
controller keeps its result from step to step (:mod:`hexlink.control.omni_fault_guidance`),
so the attitude follows the force continuously. When the broken axis lies along the force
(losing rotor 1 or 2 in level hover, where the z pair carries the weight) every
perpendicular direction is equally near and the choice must not follow the position loop's
small horizontal demands around: within 20 deg of the force line the broken axis is turned
instead towards :data:`LANDING_TURN_AXIS_FRD`. For the z pair that is a 90 deg roll, and the
y pair (rotors 5 and 6) then carries the weight. Why a roll and not a pitch: the torque
about a body axis comes from one pair's differences (``tau = T d``: pitch from the z pair's,
yaw from the x pair's, roll from the y pair's, with only k / l = 8 % from the others). The
broken pair's difference is its survivor's thrust, which also pushes along the broken axis
(the tied force), so the torque about that axis is the one five rotors give poorly: pitch
when the z pair is broken. A roll turns on the y pair's differences, and ends with the body
y axis vertical, where it is the heading, which a hover does not need to move. (A pitch to
the x pair was flown before: it turns on the survivor, up to 6 N along the turning axis, and
leaves pitch, now a tilt, on it.) Losing rotor 3, 4, 5 or 6 in level hover needs no turn.

The wrench a five-rotor airframe can give is therefore a five-dimensional set; a wrench
is in it when its force along the broken axis is the tied force and the unique thrusts
that give it (:func:`five_rotor_thrusts`) are within the limits.

:func:`allocate_five` gives the thrusts: torques exact, the force's in-plane components by
least squares within the limits, the failed rotor at 0. Priority under saturation: the torque
first (the attitude is what points the force), scaled down as a whole only when it alone does
not fit; then each intact pair's sum is clamped into what its rotors can add beside their
difference (``2 lo + |d| <= s <= 2 hi - |d|``), which is the least-squares force for the
exact torque because the pairs' limits are independent.

Plain floats, no numpy: the lead runs these at 250 Hz after a failure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hexlink.airframe import OmniHexParams
from hexlink.geometry import Quat, Vec3, quat_multiply, quat_normalize, quat_to_dcm

__all__ = [
    "BROKEN_AXIS_FRD",
    "LANDING_TURN_AXIS_FRD",
    "allocate_five",
    "five_rotor_thrusts",
    "freed_attitude",
    "tied_force",
    "torque_differences",
    "wrench_of_thrusts",
]

# Body axis (FRD unit vector) of each rotor's pair, indexed by rotor number - 1: the pair's
# sum pushes along a_p (rotors 1, 2 up = -z; 3, 4 forward = +x; 5, 6 left = -y).
BROKEN_AXIS_FRD: tuple[Vec3, ...] = (
    (0.0, 0.0, -1.0), (0.0, 0.0, -1.0),
    (1.0, 0.0, 0.0), (1.0, 0.0, 0.0),
    (0.0, -1.0, 0.0), (0.0, -1.0, 0.0),
)
# The axis the broken one turns towards when it lies along the force (freed_attitude). For
# the z pair, x in the sense the survivor's own torque turns the body while it lifts: rotor
# 1 (forward arm) lost, rotor 2 (aft) pushing up pitches the nose down, towards -x; rotor 2
# lost, rotor 1 pitches it up. For the x and y pairs (whose axes are horizontal in level
# flight: this happens only under horizontal forces larger than the weight), the other
# horizontal axis, in the sense the vehicle already leans to: a turn about body z, which
# keeps the z pair lifting.
LANDING_TURN_AXIS_FRD: tuple[Vec3, ...] = (
    (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0), (0.0, 1.0, 0.0),
    (1.0, 0.0, 0.0), (1.0, 0.0, 0.0),
)
_DEGENERATE_COS = math.cos(math.radians(20.0))  # broken axis within 20 deg of the force line


def torque_differences(torque_frd: Sequence[float], params: OmniHexParams) -> Vec3:
    """``d = T^-1 tau``: the pair differences (f1 - f2, f3 - f4, f5 - f6) in N that give the
    FRD torque (N m), six rotors or five (module docstring)."""
    ell = params.arm_m
    k = params.torque_coeff / params.thrust_coeff
    tx, ty, tz = torque_frd[0], torque_frd[1], torque_frd[2]
    inv_det = 1.0 / (k * k * k + ell * ell * ell)
    return (
        (-k * ell * tx + ell * ell * ty - k * k * tz) * inv_det,
        (k * k * tx - k * ell * ty - ell * ell * tz) * inv_det,
        (-ell * ell * tx - k * k * ty - k * ell * tz) * inv_det,
    )


def wrench_of_thrusts(thrusts_n: Sequence[float], params: OmniHexParams) -> tuple[Vec3, Vec3]:
    """The FRD force (N) and torque (N m) six signed thrusts (N) give: ``F = (s_34, -s_56,
    -s_12)`` and ``tau = T d`` (module docstring; eq. 8's Gamma in FRD, written by pairs)."""
    ell = params.arm_m
    k = params.torque_coeff / params.thrust_coeff
    f1, f2, f3, f4, f5, f6 = thrusts_n[0], thrusts_n[1], thrusts_n[2], thrusts_n[3], thrusts_n[4], thrusts_n[5]
    d12, d34, d56 = f1 - f2, f3 - f4, f5 - f6
    return ((f3 + f4, -(f5 + f6), -(f1 + f2)),
            (k * d34 - ell * d56, ell * d12 - k * d56, -k * d12 - ell * d34))


def tied_force(torque_frd: Sequence[float], failed_rotor: int, params: OmniHexParams) -> float:
    """The force (N) along the broken pair's axis (:data:`BROKEN_AXIS_FRD`) that five rotors
    must give with this torque: ``sigma (T^-1 tau)_p``."""
    pair = _pair(failed_rotor)
    d = torque_differences(torque_frd, params)[pair]
    return -d if failed_rotor % 2 == 1 else d


def allocate_five(
    force_frd: Sequence[float], torque_frd: Sequence[float], failed_rotor: int, params: OmniHexParams
) -> list[float]:
    """Six signed thrusts (N), ``failed_rotor`` (1..6) at 0, for an FRD force (N) and torque
    (N m): torque exact, the force in the intact pairs' plane by least squares within the
    thrust limits, the force along the broken axis whatever the torque ties it to (module
    docstring for the priority). Needs ``thrust_min_n <= 0 <= thrust_max_n``."""
    pair = _pair(failed_rotor)
    lo, hi = params.thrust_min_n, params.thrust_max_n
    d0, d1, d2 = torque_differences(torque_frd, params)
    d = [d0, d1, d2]
    sigma = -1.0 if failed_rotor % 2 == 1 else 1.0
    # The largest share of the torque that fits: the survivor of the broken pair carries
    # sigma * d_p alone; an intact pair needs |d_q| <= hi - lo.
    scale = 1.0
    survivor = sigma * d[pair]
    if survivor > hi:
        scale = hi / survivor
    elif survivor < lo:
        scale = lo / survivor
    span = hi - lo
    for q in range(3):
        if q != pair and abs(d[q]) * scale > span:
            scale = span / abs(d[q])
    if scale < 1.0:
        d = [v * scale for v in d]
    fx, fy, fz = force_frd[0], force_frd[1], force_frd[2]
    wanted = (-fz, fx, -fy)  # s_12, s_34, s_56: the force along each pair's axis
    thrusts = [0.0] * 6
    for q in range(3):
        if q == pair:
            s = sigma * d[q]
        else:
            s = wanted[q]
            room = 2.0 * hi - abs(d[q])
            floor = 2.0 * lo + abs(d[q])
            s = room if s > room else floor if s < floor else s
        thrusts[2 * q] = 0.5 * (s + d[q])
        thrusts[2 * q + 1] = 0.5 * (s - d[q])
    thrusts[failed_rotor - 1] = 0.0  # exactly: (s + d) / 2 is 0 up to round-off
    return thrusts


def freed_attitude(attitude: Sequence[float], desired_force_ned: Sequence[float], failed_rotor: int) -> Quat:
    """``attitude`` (body to NED) turned by the least rotation that makes its broken-pair axis
    perpendicular to ``desired_force_ned`` (N, the force the rotors must give), so that five
    rotors can give that force with any torque near zero (module docstring).

    Kept from step to step (the caller passes the last target), the target follows the force
    continuously as it turns, through the vertical and beyond. Where the broken axis lies
    within 20 deg of the force line (the first step after a lifting rotor is lost in a
    hover), the least rotation is ill defined and would follow the position loop's small
    horizontal demands: the axis is turned instead towards :data:`LANDING_TURN_AXIS_FRD`
    (projected perpendicular to the force), on the side the vehicle already leans to. A zero
    force keeps ``attitude``."""
    pair = _pair(failed_rotor)
    fn, fe, fd = desired_force_ned[0], desired_force_ned[1], desired_force_ned[2]
    size = math.sqrt(fn * fn + fe * fe + fd * fd)
    q_prev = quat_normalize(attitude)
    if size == 0.0 or not math.isfinite(size):
        return q_prev
    f = (fn / size, fe / size, fd / size)
    r = quat_to_dcm(q_prev)
    broken = _rotate(r, _AXES[pair])
    along = _dot3(broken, f)
    if abs(along) <= _DEGENERATE_COS:
        target = _unit(_perpendicular(broken, f))
    else:
        target = _unit(_perpendicular(_rotate(r, LANDING_TURN_AXIS_FRD[failed_rotor - 1]), f))
        if pair > 0 and _dot3(_perpendicular(broken, f), target) < 0.0:
            target = (-target[0], -target[1], -target[2])  # the way the vehicle leans
    return quat_normalize(quat_multiply(_rotation_between(broken, target), q_prev))


def five_rotor_thrusts(
    force_frd: Sequence[float], torque_frd: Sequence[float], failed_rotor: int, params: OmniHexParams,
    tolerance_n: float = 1e-9,
) -> list[float] | None:
    """The thrusts (N, rotor ``failed_rotor`` at 0) that give exactly this FRD wrench (N, N m)
    on five rotors, or None when no thrusts within the limits do: the wrench-feasibility
    test of the five-rotor set (module docstring).

    The five thrusts are unique: the torque fixes the three pair differences
    (:func:`torque_differences`), the force the two intact pairs' sums, and the broken
    pair's sum is its difference, so the force along its axis must be
    :func:`tied_force` (within ``tolerance_n``)."""
    pair = _pair(failed_rotor)
    d = torque_differences(torque_frd, params)
    sigma = -1.0 if failed_rotor % 2 == 1 else 1.0
    sums = [-force_frd[2], force_frd[0], -force_frd[1]]  # s_12, s_34, s_56
    if abs(sums[pair] - sigma * d[pair]) > tolerance_n:
        return None
    sums[pair] = sigma * d[pair]
    thrusts = [0.0] * 6
    for q in range(3):
        thrusts[2 * q] = 0.5 * (sums[q] + d[q])
        thrusts[2 * q + 1] = 0.5 * (sums[q] - d[q])
    thrusts[failed_rotor - 1] = 0.0
    lo, hi = params.thrust_min_n - tolerance_n, params.thrust_max_n + tolerance_n
    if any(t < lo or t > hi for t in thrusts):
        return None
    return thrusts


_AXES: tuple[Vec3, Vec3, Vec3] = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))  # z, x, y


def _pair(failed_rotor: int) -> int:
    if not 1 <= failed_rotor <= 6:
        raise ValueError(f"failed_rotor must be 1..6, not {failed_rotor}")
    return (failed_rotor - 1) // 2


def _rotate(r: tuple[Vec3, Vec3, Vec3], v: Vec3) -> Vec3:
    return (_dot3(r[0], v), _dot3(r[1], v), _dot3(r[2], v))


def _dot3(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _perpendicular(v: Vec3, unit: Vec3) -> Vec3:
    along = _dot3(v, unit)
    return (v[0] - along * unit[0], v[1] - along * unit[1], v[2] - along * unit[2])


def _unit(v: Vec3) -> Vec3:
    n = math.sqrt(_dot3(v, v))
    return (v[0] / n, v[1] / n, v[2] / n)


def _rotation_between(a: Vec3, b: Vec3) -> Quat:
    """The least rotation (world frame) taking unit ``a`` to unit ``b`` (never opposite here:
    ``b`` is ``a``'s or a perpendicular axis's projection)."""
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    sin_angle = math.sqrt(cx * cx + cy * cy + cz * cz)
    angle = math.atan2(sin_angle, _dot3(a, b))
    if sin_angle == 0.0:
        return (1.0, 0.0, 0.0, 0.0)
    s = math.sin(0.5 * angle) / sin_angle
    return (math.cos(0.5 * angle), cx * s, cy * s, cz * s)
