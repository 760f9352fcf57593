"""The measurement rows of a delayed GPS fix, on the current error state.

A fix is valid at ``t_v`` and fused at ``t = t_v + tau`` (GPS latency, 120 ms by default).
Its innovation is formed against the state at ``t_v``, rebuilt as the current state less
the motion the prediction integrated since (:func:`hexlink.estimation.propagation.motion_since`),
so it measures the error state at ``t_v``, ``dx(t_v)``; the filter corrects the current
state with the current covariance, so the row ``H`` it fuses must say how ``dx(t_v)``
depends on the current error: ``z = H dx(t_v) = H Phi^-1 dx(t)``, with ``Phi`` the error
transition over the delay. That is the delayed-measurement update of Larsen, Andersen,
Ravn and Poulsen, "Incorporation of time delayed measurements in a discrete-time Kalman
filter" (IEEE CDC 1998; the measurement related to the present state through the
transition over the delay) without their extrapolation of the process noise, which is
small beside the GPS's over 0.1-0.3 s (velocity random walk 0.035 m/s/sqrt(Hz): 0.012 m/s
over 120 ms against the 0.3 m/s measurement noise). PX4's EKF2 reaches the same end by
running the whole filter on a delayed time horizon with an output predictor in front.

Over the delay, from Sola's error dynamics (2017, eq. 270) with the world-frame attitude
error ``phi = R dtheta`` (``R`` body to NED) held, and ``dv_sf``, ``dp_sf`` the specific
force's velocity and position increments over the delay (NED, gravity taken out of the
integrated motion):

```
dv(t) = dv(t_v) - [dv_sf]x phi - R da_b tau
dp(t) = dp(t_v) + dv(t_v) tau - [dp_sf]x phi - 1/2 R da_b tau^2
```

so

```
dv(t_v) = dv(t) + [dv_sf]x R dtheta + tau R da_b
dp(t_v) = dp(t) - tau dv(t) + ([dp_sf]x - tau [dv_sf]x) R dtheta - 1/2 tau^2 R da_b
```

The attitude column is the one that matters: while the vehicle accelerates hard (the
``stabilize`` baseline at full tilt: 5-10 m/s^2), the velocity change over 120 ms is about
1 m/s, and a heading or tilt error turns it by its angle; a row without that column
(``H = [0 I 0 ...]``, the current velocity) credits the current velocity's whole
correlation with the attitude to a measurement 120 ms old, which corrects the attitude by
the wrong amount, the wrong way once the acceleration has turned. The gyro bias' effect is
of order ``tau^2`` and left out, as is the attitude error's change over the delay.
"""

from __future__ import annotations

from typing import NamedTuple

from hexlink.estimation.nominal import dcm_rows

__all__ = ["DelayRows", "delay_rows"]

Row = tuple[tuple[int, float], ...]  # (state index, coefficient) beside the measured state's 1


class DelayRows(NamedTuple):
    """The extra entries of each GPS row: ``velocity[k]`` of velocity component k (NED),
    ``position[k]`` of position component k; the measured state's own 1 not included."""

    velocity: tuple[Row, Row, Row]
    position: tuple[Row, Row, Row]


NO_DELAY = DelayRows(((), (), ()), ((), (), ()))


def _cross_rows(c: tuple[float, float, float]) -> tuple[tuple[float, float, float], ...]:
    """The rows of [c]x."""
    return ((0.0, -c[2], c[1]), (c[2], 0.0, -c[0]), (-c[1], c[0], 0.0))


def delay_rows(quaternion: tuple[float, float, float, float], velocity_ned: tuple[float, float, float],
               motion: tuple[float, float, float, float, float, float], tau_s: float,
               gravity: float) -> DelayRows:
    """The rows (module docstring) for a fix ``tau_s`` old, from the current attitude and
    velocity and the ``motion`` the prediction integrated over the delay (displacement,
    velocity change: NED, gravity included). ``tau_s`` <= 0 gives :data:`NO_DELAY`."""
    if not tau_s > 0.0:
        return NO_DELAY
    r = dcm_rows(quaternion)
    rows = ((r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]))
    dn, de, dd, wn, we, wd = motion
    dv_sf = (wn, we, wd - gravity * tau_s)
    vv = (velocity_ned[0] - wn, velocity_ned[1] - we, velocity_ned[2] - wd)  # at t_v
    dp_sf = (dn - vv[0] * tau_s, de - vv[1] * tau_s, dd - vv[2] * tau_s - 0.5 * gravity * tau_s * tau_s)
    c_pos = (dp_sf[0] - tau_s * dv_sf[0], dp_sf[1] - tau_s * dv_sf[1], dp_sf[2] - tau_s * dv_sf[2])
    half_tau2 = 0.5 * tau_s * tau_s
    velocity: list[Row] = []
    position: list[Row] = []
    for k, (cv, cp) in enumerate(zip(_cross_rows(dv_sf), _cross_rows(c_pos))):
        # row k of [c]x R on dtheta (states 6-8); row k of R on the accelerometer bias (9-11)
        hv = [cv[0] * rows[0][j] + cv[1] * rows[1][j] + cv[2] * rows[2][j] for j in range(3)]
        hp = [cp[0] * rows[0][j] + cp[1] * rows[1][j] + cp[2] * rows[2][j] for j in range(3)]
        rk = rows[k]
        velocity.append(((6, hv[0]), (7, hv[1]), (8, hv[2]),
                         (9, tau_s * rk[0]), (10, tau_s * rk[1]), (11, tau_s * rk[2])))
        position.append(((3 + k, -tau_s), (6, hp[0]), (7, hp[1]), (8, hp[2]),
                         (9, -half_tau2 * rk[0]), (10, -half_tau2 * rk[1]), (11, -half_tau2 * rk[2])))
    return DelayRows((velocity[0], velocity[1], velocity[2]), (position[0], position[1], position[2]))
