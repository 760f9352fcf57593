"""Seed 001 control allocation: body wrench to six signed rotor thrusts (eqs. 7-9).

Eq. 8 gives Gamma in the paper's body frame (x forward, y left, z up). hexlink's body frame
is FRD, 180 deg about x from the paper's, so ``Gamma_FRD = diag(C, C) Gamma`` with
C = diag(1, -1, -1): the same rotors, the wrench rows expressed in FRD. Gamma is
non-singular (det = 8 (k^3 + l^3)), so eq. 9 is an exact inverse, computed once per
(l, k) by Gauss-Jordan elimination and kept as a tuple of tuples; the per-call work is a
pure-Python 6x6 multiply (this runs at 250 Hz next to the controller).

The rotors are reversible (seed 001 erratum 4, docs/errata.md): a negative thrust is a negative
rotor speed, ``w = sign(f) sqrt(|f| / k_f)``, where eq. 9 writes ``sqrt(f / k_f)``.

Saturation: when a thrust would leave ``[thrust_min_n, thrust_max_n]``, the wrench is
scaled by the largest factor that brings every thrust inside. Thrusts are linear in the
wrench, so the wrench direction (force and torque together) is kept and only its size
shrinks; :attr:`Allocation.scale` reports the factor. Given the force that holds the
vehicle's weight (``keep_force_body_n``), only the rest of the wrench is scaled and the
weight stays carried, as PX4's multicopter position control gives the vertical thrust
priority and the horizontal what is left (``PositionControl``, MPC_THR_XY_MARG): scaling
the whole wrench at the limits of a long horizontal step scales the weight's share too,
and the vehicle sinks while it accelerates (paper test 4's 143 m last step: 8 m/s down).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import NamedTuple

from hexlink.airframe import OmniHexParams

__all__ = [
    "Allocation",
    "allocate",
    "gamma_frd",
    "gamma_frd_inverse",
    "gamma_paper",
    "thrust_to_rotor_speed",
]

Matrix = tuple[tuple[float, ...], ...]


class Allocation(NamedTuple):
    """Result of :func:`allocate`.

    Fields
    ------
    thrusts_n : (6,) signed rotor thrusts in N, inside the thrust limits
    rotor_speeds_radps : (6,) signed rotor speeds in rad/s (negative = reversed)
    scale : factor in (0, 1] applied to the requested wrench (1 when it fits)
    saturated : True when ``scale < 1``
    """

    thrusts_n: tuple[float, ...]
    rotor_speeds_radps: tuple[float, ...]
    scale: float
    saturated: bool


def gamma_paper(arm_m: float, torque_ratio_m: float) -> Matrix:
    """Gamma of eq. 8, exactly as printed: rows (f_x, f_y, f_z, tau_x, tau_y, tau_z) in the
    paper's body frame, columns rotors 1..6; ``torque_ratio_m`` is k = k_tau / k_f."""
    k, ell = torque_ratio_m, arm_m
    return (
        (0.0, 0.0, 1.0, 1.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
        (1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
        (0.0, 0.0, k, -k, -ell, ell),
        (-ell, ell, 0.0, 0.0, k, -k),
        (k, -k, ell, -ell, 0.0, 0.0),
    )


# diag(C, C) with C = diag(1, -1, -1): the paper's body frame to FRD, row by row.
_ROW_SIGNS_FRD = (1.0, -1.0, -1.0, 1.0, -1.0, -1.0)


@lru_cache(maxsize=16)
def gamma_frd(arm_m: float, torque_ratio_m: float) -> Matrix:
    """Gamma expressed in FRD: ``diag(C, C) Gamma`` (eq. 8 rotated to hexlink's body frame)."""
    return tuple(
        tuple(s * g for g in row) for s, row in zip(_ROW_SIGNS_FRD, gamma_paper(arm_m, torque_ratio_m))
    )


def _invert(matrix: Matrix) -> Matrix:
    """Inverse of a non-singular square matrix by Gauss-Jordan with partial pivoting."""
    n = len(matrix)
    work = [list(row) + [1.0 if i == j else 0.0 for j in range(n)] for i, row in enumerate(matrix)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(work[r][col]))
        if abs(work[pivot][col]) < 1e-12:
            raise ValueError("allocation matrix is singular")
        work[col], work[pivot] = work[pivot], work[col]
        inv_p = 1.0 / work[col][col]
        work[col] = [v * inv_p for v in work[col]]
        for r in range(n):
            if r != col and work[r][col] != 0.0:
                factor = work[r][col]
                work[r] = [a - factor * b for a, b in zip(work[r], work[col])]
    return tuple(tuple(row[n:]) for row in work)


@lru_cache(maxsize=16)
def gamma_frd_inverse(arm_m: float, torque_ratio_m: float) -> Matrix:
    """The exact inverse of :func:`gamma_frd` (eq. 9), precomputed and cached."""
    return _invert(gamma_frd(arm_m, torque_ratio_m))


def thrust_to_rotor_speed(thrust_n: float, thrust_coeff: float) -> float:
    """Signed rotor speed of a reversible rotor, ``sign(f) sqrt(|f| / k_f)`` (erratum 4).

    The plant has its own copy of the rotor model (``sim.omni_hex``): the companion never
    imports the plant (docs/architecture.md#import-rules).
    """
    return math.copysign(math.sqrt(abs(thrust_n) / thrust_coeff), thrust_n)


def allocate(
    force_body_n: Sequence[float], torque_body_nm: Sequence[float], params: OmniHexParams,
    keep_force_body_n: Sequence[float] | None = None,
) -> Allocation:
    """Rotor thrusts for an FRD body wrench (eq. 9), scaled to fit the thrust limits.

    Parameters
    ----------
    force_body_n : (3,) force in N, FRD
    torque_body_nm : (3,) torque in N m, FRD
    params : OmniHexParams (arm, k_tau / k_f, k_f, thrust limits; needs min <= 0 <= max)
    keep_force_body_n : (3,) force in N, FRD, kept whole under saturation (the weight's
        support, module docstring); None, or a force that does not fit on its own: the
        whole wrench is scaled

    Returns
    -------
    Allocation. Under saturation every thrust is multiplied by the same ``scale`` < 1, the
    largest that fits, so the delivered wrench is ``scale`` times the requested one; with
    ``keep_force_body_n`` it is the kept force plus ``scale`` times the rest.
    """
    inv = gamma_frd_inverse(params.arm_m, params.torque_coeff / params.thrust_coeff)
    thrusts = _thrusts(inv, force_body_n, torque_body_nm)
    hi, lo = params.thrust_max_n, params.thrust_min_n
    scale = _fitting_scale([0.0] * len(thrusts), thrusts, lo, hi)
    if scale < 1.0:
        kept = None if keep_force_body_n is None else _thrusts(inv, keep_force_body_n, (0.0, 0.0, 0.0))
        if kept is not None and all(lo <= k <= hi for k in kept):
            rest = [f - k for f, k in zip(thrusts, kept)]
            scale = _fitting_scale(kept, rest, lo, hi)
            thrusts = [k + scale * r for k, r in zip(kept, rest)]
        else:
            thrusts = [f * scale for f in thrusts]
    kf = params.thrust_coeff
    speeds = tuple(math.copysign(math.sqrt(abs(f) / kf), f) for f in thrusts)
    return Allocation(tuple(thrusts), speeds, scale, scale < 1.0)


def _thrusts(inv: Matrix, force: Sequence[float], torque: Sequence[float]) -> list[float]:
    """Eq. 9: the six thrusts (N) of a body wrench, by the inverse ``inv``."""
    w0, w1, w2 = force[0], force[1], force[2]
    w3, w4, w5 = torque[0], torque[1], torque[2]
    return [r[0] * w0 + r[1] * w1 + r[2] * w2 + r[3] * w3 + r[4] * w4 + r[5] * w5 for r in inv]


def _fitting_scale(base: Sequence[float], extra: Sequence[float], lo: float, hi: float) -> float:
    """The largest s in [0, 1] with every ``base + s extra`` inside [lo, hi] (each base inside)."""
    scale = 1.0
    for b, e in zip(base, extra):
        f = b + e
        if f > hi:
            scale = min(scale, (hi - b) / e)
        elif f < lo:
            scale = min(scale, (lo - b) / e)
    return scale
