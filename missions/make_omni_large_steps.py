"""Write ``missions/omni_large_steps.plan``: large attitude steps for the omni-hex.

Run ``python missions/make_omni_large_steps.py [OUT_FILE]`` (idempotent: the same file every
time). Fly it with::

    hexsim run missions/omni_large_steps.plan --airframe omni-hex --timed 10 --json

The mission climbs to 10 m level, then steps the attitude by 168 deg and by 179 deg about
body yaw (z), roll (x), pitch (y) and a mixed axis (1, -2, 0.5), each step from level
followed by the step back to level (the same angle about the same axis, reversed), all at
the same position. With ``--timed 10`` each item is commanded 10 s after the previous one as
a step at rest, as seed 001 commands its waypoints; the per-item ``segments`` of the JSON
give each step's settling time and overshoot. 168 deg is where ``lyapunov`` with the
bounded Gibbs error overshot by 7.2 % before the attitude shaper
(:mod:`hexlink.control.attitude_shaper`); 179 deg is as close to the Gibbs singularity as
a step has a well-defined axis.

Items are MAV_CMD_WAYPOINT_USER_1 (31000) as in ``seed001_mission.plan``: param1 hold s,
param2..4 roll/pitch/yaw deg (ZYX, body FRD to NED), frame 3 about the same home (ITA).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

from hexlink.geometry import Quat, ned_to_geodetic, quat_multiply, quat_to_euler
from hexlink.mission.files import format_mission
from hexlink.mission.items import (
    MAV_CMD_WAYPOINT_USER_1,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    Mission,
    MissionItem,
)

__all__ = ["ANGLES_DEG", "AXES", "HOLD_S", "HOME", "PLAN_PATH", "attitudes", "build_mission", "main", "plan_text"]

HOME = (-23.2105, -45.8753, 600.0)  # ITA, as missions/make_seed001.py
HOLD_S = 10.0  # the --timed period the mission is meant for (seed 001's)
POSITION_NED_M = (0.0, 0.0, -10.0)
ANGLES_DEG = (168.0, 179.0)
# Rotation axes in the body frame of the level attitude (FRD), named as the README lists them.
AXES: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("yaw", (0.0, 0.0, 1.0)),
    ("roll", (1.0, 0.0, 0.0)),
    ("pitch", (0.0, 1.0, 0.0)),
    ("mixed", (1.0, -2.0, 0.5)),
)
PLAN_PATH = Path(__file__).with_name("omni_large_steps.plan")
_LEVEL: Quat = (1.0, 0.0, 0.0, 0.0)


def _axis_angle(axis: Sequence[float], angle_rad: float) -> Quat:
    norm = math.sqrt(sum(a * a for a in axis))
    k = math.sin(0.5 * angle_rad) / norm
    return (math.cos(0.5 * angle_rad), k * axis[0], k * axis[1], k * axis[2])


def attitudes() -> list[tuple[str, Quat]]:
    """(label, body-to-NED quaternion) of every item: level, then for each angle and axis the
    stepped attitude and level again."""
    out: list[tuple[str, Quat]] = [("climb to 10 m, level", _LEVEL)]
    for angle in ANGLES_DEG:
        for name, axis in AXES:
            out.append((f"{angle:g} deg {name}", quat_multiply(_LEVEL, _axis_angle(axis, math.radians(angle)))))
            out.append((f"{angle:g} deg {name} back to level", _LEVEL))
    return out


def _clean(value: float, digits: int) -> float:
    rounded = round(value, digits)
    return 0.0 if rounded == 0.0 else rounded  # no "-0.0" in the file


def build_mission() -> Mission:
    """The mission (frame-3 attitude waypoints at 10 m over home)."""
    lat, lon, alt_amsl = ned_to_geodetic(*POSITION_NED_M, HOME)
    items = []
    for _, q in attitudes():
        roll, pitch, yaw = quat_to_euler(q)
        items.append(MissionItem(
            command=MAV_CMD_WAYPOINT_USER_1,
            frame=MAV_FRAME_GLOBAL_RELATIVE_ALT,
            x=_clean(lat, 10),
            y=_clean(lon, 10),
            z=_clean(alt_amsl - HOME[2], 4),
            param1=HOLD_S,
            param2=_clean(math.degrees(roll), 9),
            param3=_clean(math.degrees(pitch), 9),
            param4=_clean(math.degrees(yaw), 9),
        ))
    return Mission(tuple(items), HOME)


def plan_text() -> str:
    """The exact text of ``omni_large_steps.plan``."""
    return format_mission(build_mission(), "plan")


def main(argv: Sequence[str] | None = None) -> int:
    """Write the plan (to ``argv[0]`` if given, else next to this script)."""
    args = list(sys.argv[1:] if argv is None else argv)
    path = Path(args[0]) if args else PLAN_PATH
    path.write_text(plan_text(), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
