"""The vehicle state every controller reads, whatever plant or link produced it.

One shape for all sources (in-process plant, ODOMETRY over the plant link, a replayed log):
NED position and velocity, a body-to-NED quaternion and FRD body rates, all SI, stamped
with plant time. A NamedTuple, because it is built at 250 Hz and read field by field.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["VehicleState"]


class VehicleState(NamedTuple):
    """Truth or estimate of the vehicle at time ``time_s`` (plant time, seconds).

    Fields
    ------
    position_ned_m : (north, east, down), metres about home
    velocity_ned_mps : (vn, ve, vd), m/s
    quaternion : (w, x, y, z), Hamilton, body (FRD) to world (NED)
    body_rates_radps : (p, q, r), rad/s about body x, y, z

    The vectors are tuples of floats: the compiled build of the control laws (setup.py)
    checks that and raises TypeError for a list or an array.
    """

    time_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_mps: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    body_rates_radps: tuple[float, float, float]
