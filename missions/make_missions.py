"""Write the bundled missions: seed 000's five tests and our own unseen ones.

Run from anywhere: ``python missions/make_missions.py [OUT_DIR]`` (default: this folder).
It is idempotent: the same inputs give byte-identical files, and a file whose text would
not change is left untouched.

Every mission is a list of paper-style waypoints ``(x, y, H, psi)``: x north m, y east m,
H altitude up m, psi heading rad (seed 000, Section 4). Each becomes a NAV_WAYPOINT in
frame 3 (global, altitude relative to home) with the heading in param 4 in degrees,
param 2 (acceptance radius) 0 = the controller's default and no hold. Latitude, longitude
and relative altitude come from ``ned_to_geodetic``, so converting back gives the offsets
to well under 1 mm (the relative altitude is not exactly H: over 100 m the Earth's
curvature drops the tangent plane by about 1 mm, and the file carries that).

Rounding: latitude/longitude to 1e-10 deg (about 10 um) and altitude to 1e-6 m, so the
files read well and do not change with the last bits of pymap3d's arithmetic.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from hexlink.geometry import ned_to_geodetic
from hexlink.mission.files import format_mission
from hexlink.mission.items import (
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    Mission,
    MissionItem,
)

Home = tuple[float, float, float]  # (lat_deg, lon_deg, alt_amsl_m)
PaperWaypoint = tuple[float, float, float, float]  # (x north m, y east m, H up m, psi rad)

MAI_HOME: Home = (55.8110, 37.5000, 180.0)  # Moscow Aviation Institute
SANTIAGO_HOME: Home = (-33.45, -70.66, 570.0)
TROMSO_HOME: Home = (69.6, 18.9, 100.0)

# Seed 000, Section 4, tests 1-5, as printed (psi in radians).
SEED000_TESTS: dict[int, list[PaperWaypoint]] = {
    1: [(0, 0, 0, 0), (20, 0, 20, 0)],
    2: [(0, 0, 0, 0), (0, 0, 30, 0), (100, 0, 30, 0), (120, 0, 0, 0)],
    3: [(0, 0, 30, 0), (50, 0, 30, 0), (50, 50, 30, 0)],
    4: [(0, 0, 0, 0), (80, 20, 30, 0.78), (110, 50, 33, -0.52), (40, 90, 15, -0.78),
        (90, 110, 20, 0.2), (0, 0, 0, 0)],
    5: [(0, 0, 0, 0), (0, 0, 30, -0.52), (50, 0, 30, 0), (65, 30, 35, 0.63), (50, 60, 30, 0),
        (0, 70, 20, -0.45), (0, 60, 0, 0)],
}


def _rad(degrees: float) -> float:
    """Degrees to radians (our missions are easier to read in degrees)."""
    return math.radians(degrees)


def _polyline(legs: list[tuple[float, float, float, float]]) -> list[PaperWaypoint]:
    """Waypoints from home on the ground along ``(course_deg, length_m, H_m, psi_deg)`` legs.

    ``length_m`` is the horizontal length; the course is clockwise from north.
    """
    north = east = 0.0
    points: list[PaperWaypoint] = [(0.0, 0.0, 0.0, 0.0)]
    for course_deg, length_m, height_m, psi_deg in legs:
        north += length_m * math.cos(math.radians(course_deg))
        east += length_m * math.sin(math.radians(course_deg))
        points.append((north, east, height_m, _rad(psi_deg)))
    return points


# Our own missions, never used for tuning. Each starts on the ground at home, has 4-8
# waypoints, legs of 15-80 m and altitudes of 5-40 m once airborne.
OWN_MISSIONS: dict[str, tuple[Home, list[PaperWaypoint]]] = {
    # Steep climbs and descents (51-60 deg) and two pure vertical legs (up 25 m, down 30 m).
    "climb_descent": (MAI_HOME, [
        (0, 0, 0, 0), (0, 0, 25, 0), (12, 0, 40, 0), (30, 5, 8, _rad(90)),
        (40, 20, 35, _rad(90)), (40, 20, 5, _rad(90)), (25, 35, 20, _rad(180)),
    ]),
    # After a vertical climb, corners whose inside angle is 45, 30, 0 (a 180 deg reversal
    # back along the previous leg) and 60 deg, all at 15 m.
    "sharp_corners": (MAI_HOME, _polyline([
        (0, 0, 15, 0), (0, 60, 15, 0), (135, 40, 15, 0), (345, 50, 15, 0), (165, 30, 15, 0),
        (45, 35, 15, 0),
    ])),
    # Headings that cross +-180 deg at every waypoint after the climb.
    "heading_wrap": (MAI_HOME, [
        (0, 0, 0, 0), (0, 0, 20, _rad(170)), (-40, 0, 20, _rad(-170)),
        (-40, -40, 25, _rad(175)), (-80, -40, 25, _rad(-175)), (-60, 10, 15, _rad(179)),
        (0, 0, 10, _rad(-150)),
    ]),
    # Southern and western hemisphere (Santiago de Chile): latitude and longitude negative.
    "south_west": (SANTIAGO_HOME, [
        (0, 0, 0, 0), (20, 20, 15, _rad(45)), (60, 40, 30, _rad(30)), (30, 80, 40, _rad(120)),
        (-20, 60, 20, _rad(-135)), (-10, 10, 10, _rad(-60)),
    ]),
    # Northern and eastern, high latitude (Tromso), where a metre east is many more
    # degrees of longitude than at the equator.
    "east_north": (TROMSO_HOME, [
        (0, 0, 0, 0), (0, 0, 15, _rad(90)), (0, 80, 15, _rad(90)), (50, 60, 25, 0),
        (70, -10, 30, _rad(-90)), (20, -20, 10, _rad(180)),
    ]),
}


def waypoint_item(waypoint: PaperWaypoint, home: Home) -> MissionItem:
    """A frame-3 NAV_WAYPOINT at a paper waypoint ``(x, y, H, psi)`` about ``home``."""
    north, east, height, psi = waypoint
    lat, lon, alt = ned_to_geodetic(north, east, -height, home)
    return MissionItem(
        command=MAV_CMD_NAV_WAYPOINT,
        frame=MAV_FRAME_GLOBAL_RELATIVE_ALT,
        x=round(lat, 10),
        y=round(lon, 10),
        z=round(alt - home[2], 6) + 0.0,  # + 0.0 turns -0.0 into 0.0
        param1=0.0,  # hold time s
        param2=0.0,  # acceptance radius m: 0 = controller default
        param3=0.0,  # pass radius (fixed wing only)
        param4=math.degrees(psi),
    )


def waypoint_mission(waypoints: list[PaperWaypoint], home: Home) -> Mission:
    """A mission flying ``waypoints`` in order, the first one included."""
    return Mission(items=tuple(waypoint_item(w, home) for w in waypoints), home=home)


def bundled_files() -> dict[str, str]:
    """File name -> text of every bundled mission."""
    files: dict[str, str] = {}
    for number, waypoints in SEED000_TESTS.items():
        mission = waypoint_mission(waypoints, MAI_HOME)
        files[f"seed000_test{number}.plan"] = format_mission(mission, "plan")
        if number == 2:
            files["seed000_test2.waypoints"] = format_mission(mission, "wpl")
    for name, (home, waypoints) in OWN_MISSIONS.items():
        files[f"{name}.plan"] = format_mission(waypoint_mission(waypoints, home), "plan")
    return files


def write_files(files: dict[str, str], out_dir: Path) -> None:
    """Write each file name -> text into ``out_dir`` (made if missing), leaving a file whose
    text would not change untouched, and say which were written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for file_name, text in files.items():
        path = out_dir / file_name
        if path.exists() and path.read_text(encoding="utf-8") == text:
            continue
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    """Write every bundled mission into ``argv[0]`` (default: this script's folder)."""
    args = sys.argv[1:] if argv is None else argv
    write_files(bundled_files(), Path(args[0]) if args else Path(__file__).resolve().parent)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
