"""Allocation of the planar hexrotor's U1..U4 to six motor thrusts (seed 000, eqs. 34-36).

Eq. 34 maps the six thrusts to total thrust U1 and the heading, pitch and roll moments
U2..U4; eq. 35 adds two constraints that make the map square. Eq. 36, the paper's printed
inverse, halves the U3 column (erratum 7: ``sqrt(3)/2 k_r U3`` must be ``sqrt(3) k_r U3``),
so the mixer inverts the matrix numerically once instead of trusting it.

Spin layouts (``PlanarHexParams.rotor_spin``, docs/airframes.md#spin-layouts): eq. 34's
heading row is ``k_r s_i`` with s_i = +1 for a ``P`` rotor, -1 for ``N``. Eq. 35's two rows
are orthogonal to all four rows of eq. 34 only for the alternating layouts (PNPNPN and its
mirror NPNPNP); then the U1..U4 columns of the inverse are the minimum-norm (Moore-Penrose)
pseudo-inverse of eq. 34 (numerically within 2e-15 on entries up to 2.1,
tests/test_spin_layouts.py). That inverse stays the mixer for ``PNPNPN``, bit for bit what it
was; every other layout uses the pseudo-inverse of its own eq. 34. Every valid layout has
three rotors of each sense, so the ones vector is orthogonal to the moment rows and the U1
column is 1/6 on every motor: :func:`desaturate`'s uniform thrust shift holds for all.

Saturation follows PX4's desaturation priorities: roll and pitch first (they keep the
vehicle upright), then total thrust, then heading moment, which is what gives way.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from hexlink.airframe import PlanarHexParams

__all__ = [
    "MixerRows",
    "allocation_matrix",
    "desaturate",
    "effectiveness_matrix",
    "mix",
    "mix_saturated",
    "mixer_matrix",
]

# Six rows (motors 1..6) of the U1..U4 weights.
MixerRows = tuple[tuple[float, float, float, float], ...]


def effectiveness_matrix(params: PlanarHexParams) -> np.ndarray:
    """Eq. 34 for the airframe's spin layout: (4, 6) matrix B with B @ T = (U1, U2, U3, U4).

    Rows: total thrust (N), heading, pitch and roll moments (N m) about FRD z, y, x; column
    i is motor i + 1. The heading row is ``k_r s_i`` (``PlanarHexParams.spin_signs``).
    """
    return allocation_matrix(params)[:4]


def allocation_matrix(params: PlanarHexParams) -> np.ndarray:
    """Eq. 34 stacked on eq. 35: (6, 6) matrix A with A @ T = (U1, U2, U3, U4, 0, 0).

    Eq. 34's heading row follows the spin layout; eq. 35's rows are the seed's, which make
    the inverse the minimum-norm allocation for the alternating layouts only (module docstring).
    """
    lr, kr = params.arm_m, params.yaw_moment_arm_m
    s = math.sqrt(3.0) / 2.0 * lr
    return np.array(
        [
            [1, 1, 1, 1, 1, 1],
            [kr * sign for sign in params.spin_signs],
            [s, 0, -s, -s, 0, s],
            [-0.5 * lr, -lr, -0.5 * lr, 0.5 * lr, lr, 0.5 * lr],
            [0.5, -1, 0.5, 0.5, -1, 0.5],
            [1, 0, -1, 1, 0, -1],
        ],
        dtype=float,
    )


@lru_cache(maxsize=8)
def mixer_matrix(params: PlanarHexParams) -> MixerRows:
    """The (6, 4) allocation that U1..U4 multiply: for ``PNPNPN`` the U1..U4 part of the
    inverse of :func:`allocation_matrix` (eq. 35, as always), for any other spin layout the
    pseudo-inverse of :func:`effectiveness_matrix`; both are the minimum-norm allocation.

    Returned as six row tuples of plain floats, the form the 250 Hz loop multiplies fastest.
    """
    if params.rotor_spin == "PNPNPN":
        inverse = np.linalg.inv(allocation_matrix(params))[:, :4]
    else:
        inverse = np.linalg.pinv(effectiveness_matrix(params))
    return tuple((float(r[0]), float(r[1]), float(r[2]), float(r[3])) for r in inverse)


def mix(u1: float, u2: float, u3: float, u4: float, params: PlanarHexParams) -> list[float]:
    """Six thrusts (N) that give U1..U4 exactly, limits ignored."""
    return [a * u1 + b * u2 + c * u3 + d * u4 for a, b, c, d in mixer_matrix(params)]


def mix_saturated(u1: float, u2: float, u3: float, u4: float, params: PlanarHexParams) -> list[float]:
    """Six thrusts within the motor limits, giving up heading, then thrust, then roll/pitch.

    1. Roll/pitch moments are kept unless their thrust spread alone exceeds the motors'
       range, in which case both are scaled down together (the tilt direction is kept).
    2. Total thrust is shifted by the least amount that fits the roll/pitch thrusts in the
       range.
    3. The heading moment is scaled down until every thrust fits.
    """
    return desaturate(u1, u2, u3, u4, mixer_matrix(params), params.thrust_min_n, params.thrust_max_n)


def desaturate(
    u1: float, u2: float, u3: float, u4: float, rows: MixerRows, low: float, high: float
) -> list[float]:
    """:func:`mix_saturated` with the mixer rows and limits given (the 250 Hz form)."""
    r0, r1, r2, r3, r4, r5 = rows
    e0 = r0[0] * u1 + r0[1] * u2 + r0[2] * u3 + r0[3] * u4
    e1 = r1[0] * u1 + r1[1] * u2 + r1[2] * u3 + r1[3] * u4
    e2 = r2[0] * u1 + r2[1] * u2 + r2[2] * u3 + r2[3] * u4
    e3 = r3[0] * u1 + r3[1] * u2 + r3[2] * u3 + r3[3] * u4
    e4 = r4[0] * u1 + r4[1] * u2 + r4[2] * u3 + r4[3] * u4
    e5 = r5[0] * u1 + r5[1] * u2 + r5[2] * u3 + r5[3] * u4
    # min() and max() of the six as chains of two-argument calls: the same values (NaN
    # included), which the compiled build compares unboxed.
    if (min(min(min(min(min(e0, e1), e2), e3), e4), e5) >= low
            and max(max(max(max(max(e0, e1), e2), e3), e4), e5) <= high):
        return [e0, e1, e2, e3, e4, e5]  # the usual case: nothing to give up
    # Roll/pitch part of each thrust.
    p0 = r0[2] * u3 + r0[3] * u4
    p1 = r1[2] * u3 + r1[3] * u4
    p2 = r2[2] * u3 + r2[3] * u4
    p3 = r3[2] * u3 + r3[3] * u4
    p4 = r4[2] * u3 + r4[3] * u4
    p5 = r5[2] * u3 + r5[3] * u4
    lo = min(min(min(min(min(p0, p1), p2), p3), p4), p5)
    hi = max(max(max(max(max(p0, p1), p2), p3), p4), p5)
    span = high - low
    if hi - lo > span:
        scale = span / (hi - lo)
        p0, p1, p2, p3, p4, p5 = p0 * scale, p1 * scale, p2 * scale, p3 * scale, p4 * scale, p5 * scale
        lo, hi = lo * scale, hi * scale
    # Each row's U1 weight is 1/6 (eq. 35 spreads thrust evenly), so a thrust shift is uniform.
    shared = r0[0] * u1
    if shared + lo < low:
        shared = low - lo
    elif shared + hi > high:
        shared = high - hi
    base = (p0 + shared, p1 + shared, p2 + shared, p3 + shared, p4 + shared, p5 + shared)
    yaw = (r0[1] * u2, r1[1] * u2, r2[1] * u2, r3[1] * u2, r4[1] * u2, r5[1] * u2)
    lam = 1.0
    for v, y in zip(base, yaw):
        if y > 0.0:
            if v + y > high:
                lam = min(lam, max(0.0, (high - v) / y))
        elif y < 0.0 and v + y < low:
            lam = min(lam, max(0.0, (low - v) / y))
    out = [v + lam * y for v, y in zip(base, yaw)]
    # Round-off can leave a thrust a hair outside the range.
    return [low if v < low else high if v > high else v for v in out]
