"""Write ``missions/seed001_mission.plan``: the waypoint mission of seed 001, Section 4.

Run ``python missions/make_seed001.py`` (idempotent: the same file every time).

The paper's waypoints w^j = (x, y, z, phi1, phi2, phi3) are in its z-up ground frame with
attitude in Euler angles 123. How they become a QGroundControl mission:

* Ground frame. The paper's (x, y, z-up) is taken as (north, WEST, up): right-handed, and
  NED by a proper rotation of 180 deg about x (``sim.omni_hex.PAPER_TO_NED``), so
  ``(n, e, d) = (x, -y, -z)``. (x, y, z) -> (north, east, -z) would be a reflection. The
  same rotation takes the paper's body frame (forward, left, up) to FRD, so the paper's
  zero attitude is hexlink's level, north-facing attitude.
* Attitude. Euler-123 means x first (seed 001 erratum 7, docs/errata.md): the passive matrix is
  ``D = R3(phi3) R2(phi2) R1(phi1)``, so the active body-to-ground rotation is
  ``D^T = Rx(phi1) Ry(phi2) Rz(phi3)``, the quaternion ``qx(phi1) qy(phi2) qz(phi3)``.
  Conjugating by the 180 deg x rotation gives the body(FRD)-to-NED quaternion
  ``(w, x, -y, -z)``, stored as ZYX roll/pitch/yaw degrees in param2..4 of
  MAV_CMD_WAYPOINT_USER_1 (31000), as ATTITUDE reports them. The paper's phi3 = +pi/2 of
  w2 turns the nose from north to WEST (anticlockwise seen from above): NED yaw -90 deg.
* Timing. The paper steps the command every 10 s; each item holds 10 s (param1).
* Home: ITA, Sao Jose dos Campos (-23.2105, -45.8753, 600 m AMSL); positions go to
  lat/lon with :func:`hexlink.geometry.ned_to_geodetic`, altitude relative to home
  (frame 3, MAV_FRAME_GLOBAL_RELATIVE_ALT).
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

from hexlink.geometry import ned_to_geodetic, quat_multiply, quat_to_euler

__all__ = [
    "HOLD_S",
    "HOME",
    "PAPER_WAYPOINTS",
    "NedWaypoint",
    "build_plan",
    "main",
    "paper_waypoint_to_ned",
    "plan_text",
]

_PI = math.pi
# Seed 001, Section 4: w^1 .. w^5 (SI units, radians), commanded at t = 0, 10, 20, 30, 40 s.
PAPER_WAYPOINTS: tuple[tuple[float, ...], ...] = (
    (0.0, 0.0, 10.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, 10.0, 0.0, 0.0, _PI / 2),
    (0.0, 0.0, 10.0, _PI / 3, _PI / 3, 0.0),
    (10.0, 0.0, 10.0, _PI / 3, _PI / 3, 0.0),
    (10.0, 10.0, 10.0, _PI / 3, _PI / 3, 0.0),
)
HOLD_S = 10.0
HOME = (-23.2105, -45.8753, 600.0)  # ITA: lat deg, lon deg, alt m AMSL
PLAN_PATH = Path(__file__).with_name("seed001_mission.plan")
MAV_CMD_WAYPOINT_USER_1 = 31000
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


class NedWaypoint(NamedTuple):
    """A paper waypoint in hexlink's frames: NED metres, body-to-NED quaternion, ZYX rad."""

    position_ned_m: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


def _axis_quat(axis: int, angle: float) -> tuple[float, float, float, float]:
    q = [math.cos(0.5 * angle), 0.0, 0.0, 0.0]
    q[1 + axis] = math.sin(0.5 * angle)
    return (q[0], q[1], q[2], q[3])


def paper_waypoint_to_ned(waypoint: Sequence[float]) -> NedWaypoint:
    """Convert a paper waypoint ``(x, y, z_up, phi1, phi2, phi3)`` to hexlink's frames.

    Position: ``(n, e, d) = (x, -y, -z)``. Attitude: Euler 123, x first,
    ``D^{b/g} = R3(phi3) R2(phi2) R1(phi1)`` (seed 001 erratum 7, docs/errata.md), taken to a
    body(FRD)-to-NED quaternion and ZYX roll/pitch/yaw (see the module docstring).
    """
    x, y, z, phi1, phi2, phi3 = waypoint
    # Active body-to-ground rotation D^T = Rx(phi1) Ry(phi2) Rz(phi3), in the paper's frames.
    q_paper = quat_multiply(quat_multiply(_axis_quat(0, phi1), _axis_quat(1, phi2)), _axis_quat(2, phi3))
    # C q C^* with C = 180 deg about x: vector part (x, y, z) -> (x, -y, -z).
    w, qx, qy, qz = q_paper
    if w < 0.0:  # one sign convention for the file: scalar part non-negative
        w, qx, qy, qz = -w, -qx, -qy, -qz
    quaternion = (w, qx, -qy, -qz)
    roll, pitch, yaw = quat_to_euler(quaternion)
    return NedWaypoint((float(x), float(-y), float(-z)), quaternion, roll, pitch, yaw)


def _clean(value: float, digits: int) -> float:
    rounded = round(value, digits)
    return 0.0 if rounded == 0.0 else rounded  # no "-0.0" in the file


def build_plan(
    waypoints: Sequence[Sequence[float]] = PAPER_WAYPOINTS,
    home: tuple[float, float, float] = HOME,
    hold_s: float = HOLD_S,
) -> dict:
    """The QGroundControl .plan document (a dict) for paper waypoints about ``home``."""
    items = []
    for k, paper in enumerate(waypoints, start=1):
        ned = paper_waypoint_to_ned(paper)
        lat, lon, alt_amsl = ned_to_geodetic(*ned.position_ned_m, home)
        items.append(
            {
                "type": "SimpleItem",
                "command": MAV_CMD_WAYPOINT_USER_1,
                "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
                "params": [
                    hold_s,
                    _clean(math.degrees(ned.roll_rad), 9),
                    _clean(math.degrees(ned.pitch_rad), 9),
                    _clean(math.degrees(ned.yaw_rad), 9),
                    _clean(lat, 10),
                    _clean(lon, 10),
                    _clean(alt_amsl - home[2], 4),
                ],
                "autoContinue": True,
                "doJumpId": k,
            }
        )
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "hexlink",
        "mission": {
            "version": 2,
            "firmwareType": 12,
            "vehicleType": 13,
            "cruiseSpeed": 3,
            "hoverSpeed": 3,
            "items": items,
            "plannedHomePosition": list(home),
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


def plan_text() -> str:
    """The exact text of ``seed001_mission.plan``."""
    return json.dumps(build_plan(), indent=4) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Write the plan (to ``argv[0]`` if given, else next to this script)."""
    args = list(sys.argv[1:] if argv is None else argv)
    path = Path(args[0]) if args else PLAN_PATH
    path.write_text(plan_text())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
