"""The error state's covariance: its layout, its propagation and one scalar fusion (numpy).

Sixteen error states, in this order (Sola 2017, eq. 268, plus the barometer's offset):

====== ============= ======================================
index  error         units
====== ============= ======================================
0-2    dp            m, NED
3-5    dv            m/s, NED
6-8    dtheta        rad, local (body frame) angle error
9-11   da_b          m/s^2, accelerometer bias, body
12-14  dw_b          rad/s, gyro bias, body
15     db_baro       m, barometer offset
====== ============= ======================================

Gravity is not a state (Sola's eq. 268 estimates it; here it is known).

Speed: a 250 Hz step may spend about 20 us in the filter, and each numpy call costs about a
microsecond whatever its size, so every function here makes as few calls as it can: the
transition matrix is the identity with its 33 variable entries written by one ``put`` at
precomputed flat indices, and a fusion is one outer product.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "N_STATES",
    "fuse",
    "initial_covariance",
    "process_noise_density",
    "propagate",
    "transition_entries",
]

N_STATES = 16
P, V, TH, AB, WB, BB = 0, 3, 6, 9, 12, 15


def _flat(row: int, col: int) -> int:
    return row * N_STATES + col


def _block(row: int, col: int) -> list[int]:
    return [_flat(row + i, col + j) for i in range(3) for j in range(3)]


# The entries of F_x (Sola eq. 269) that are not those of the identity, in the order
# transition_entries() gives their values.
_VARIABLE = np.array(
    [_flat(P + i, V + i) for i in range(3)]
    + _block(V, TH) + _block(V, AB) + _block(TH, TH)
    + [_flat(TH + i, WB + i) for i in range(3)],
    dtype=np.intp,
)
_IDENTITY = np.eye(N_STATES)


def initial_covariance(sigmas: list[float]) -> Any:
    """A diagonal covariance from 16 standard deviations."""
    return np.diag(np.square(np.asarray(sigmas, dtype=float)))


def process_noise_density(accel: float, gyro: float, accel_bias: float, gyro_bias: float,
                          baro_bias: float) -> Any:
    """Q per second of propagation (Sola eqs. 262, 269), diagonal, from the noise
    densities: velocity random walk ``accel^2``, angle random walk ``gyro^2``, the biases'
    random walks. The position error has none of its own (it integrates dv). Isotropic
    noise, so rotating it into NED (F_i Q_i F_i^T) changes nothing."""
    diag = [0.0, 0.0, 0.0] + [accel * accel] * 3 + [gyro * gyro] * 3 + [accel_bias * accel_bias] * 3 \
        + [gyro_bias * gyro_bias] * 3 + [baro_bias * baro_bias]
    return np.diag(np.asarray(diag, dtype=float))


def transition_entries(period: float, rotation: tuple[float, ...], dv_ned: tuple[float, float, float],
                       dtheta: tuple[float, float, float]) -> list[float]:
    """The 33 variable entries of F_x over ``period`` seconds (Sola eq. 269 with a
    covariance step that spans one or more IMU samples):

    * dp / dv = I T;
    * dv / dtheta = -R [a_m - a_b]_x T = -[dv_ned]_x R, where dv_ned is the specific-force
      velocity increment summed in NED over the step (R [a]_x = [R a]_x R);
    * dv / da_b = -R T;
    * dtheta / dtheta = R{(w_m - w_b) T}^T, the transpose of the rotation of the summed
      body rotation vector ``dtheta``;
    * dtheta / dw_b = -I T.

    ``rotation`` is R{q} (body to NED) by rows at the end of the step.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation
    x, y, z = dv_ned
    t = period
    # -[dv]_x R: [dv]_x = [[0, -z, y], [z, 0, -x], [-y, x, 0]]
    vt = [z * r10 - y * r20, z * r11 - y * r21, z * r12 - y * r22,
          x * r20 - z * r00, x * r21 - z * r01, x * r22 - z * r02,
          y * r00 - x * r10, y * r01 - x * r11, y * r02 - x * r12]
    va = [-r00 * t, -r01 * t, -r02 * t, -r10 * t, -r11 * t, -r12 * t, -r20 * t, -r21 * t, -r22 * t]
    # R{dtheta}^T from the rotation's quaternion (Sola eq. 115, transposed)
    a, b, c = dtheta
    angle2 = a * a + b * b + c * c
    if angle2 < 1.0e-18:
        w, qx, qy, qz = 1.0, 0.5 * a, 0.5 * b, 0.5 * c
    else:
        angle = math.sqrt(angle2)
        s = math.sin(0.5 * angle) / angle
        w, qx, qy, qz = math.cos(0.5 * angle), a * s, b * s, c * s
    tt = [1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + w * qz), 2.0 * (qx * qz - w * qy),
          2.0 * (qx * qy - w * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + w * qx),
          2.0 * (qx * qz + w * qy), 2.0 * (qy * qz - w * qx), 1.0 - 2.0 * (qx * qx + qy * qy)]
    return [t, t, t, *vt, *va, *tt, -t, -t, -t]


def propagate(covariance: Any, entries: list[float], noise: Any, symmetrize: bool = True) -> Any:
    """P <- F P F^T + Q (Sola eq. 269), made exactly symmetric again if ``symmetrize``;
    ``noise`` is Q over the step. A new array: the one given is left as it was."""
    f = _IDENTITY.copy()
    f.put(_VARIABLE, entries)
    # ndarray.dot: the same BLAS product as ``@`` (the same numbers), without the matmul
    # ufunc's dispatch, which costs about as much as a 16 x 16 product itself.
    p = f.dot(covariance).dot(f.T) + noise
    return (p + p.T) * 0.5 if symmetrize else p


def fuse(covariance: Any, pht: Any, innovation_variance: float, innovation: float) -> tuple[Any, list[float]]:
    """One scalar measurement fused (Sola eqs. 274-276): K = P H^T / S, dx = K y,
    P <- P - K S K^T = P - (P H^T)(P H^T)^T / S, written with the outer product of P H^T
    with itself (scaled by 1/sqrt(S) on both sides), so that a symmetric P stays symmetric
    to the last bit.

    ``pht`` is P H^T (a 16-vector), ``innovation_variance`` S = H P H^T + R. Returns the
    new covariance and the error state's mean dx (16 floats).
    """
    # u u^T with u = P H^T / sqrt(S) is the outer product above, symmetric by construction
    u = pht * (1.0 / math.sqrt(innovation_variance))
    dx: list[float] = (pht * (innovation / innovation_variance)).tolist()
    return covariance - u[:, None] * u, dx
