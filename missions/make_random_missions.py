"""Write random missions for tuning and for judging tuned gains on missions no tuning saw.

Run from anywhere: ``python missions/make_random_missions.py [OUT_DIR]`` (default:
``random/`` beside this script). Deterministic: mission ``train_K`` is drawn from seed
``K``, ``test_K`` from seed ``1000 + K``, so the files never change and the two sets never
share a draw. ``hexsim tune`` flies the ``train_*`` missions (with seed 000's five tests);
the ``test_*`` missions and the bundled missions of ``make_missions.py`` are held out.

Each mission, in the paper's waypoint form (x north, y east, H up, psi heading): from home
on the ground, a vertical climb to 5-30 m, then 3-5 legs of 15-90 m on any course, each
ending at 5-40 m with any heading, and half of them a last descent to the ground; the home
anywhere between 60 S and 70 N. The legs' shapes are what the bundled missions have (long
legs, climbs and descents along a leg, heading changes of up to 180 deg at a waypoint),
drawn instead of chosen, so gains tuned on them are not tuned on a few hand-made shapes.
"""

from __future__ import annotations

import math
import random
import sys
from pathlib import Path

from make_missions import Home, PaperWaypoint, waypoint_mission, write_files

from hexlink.mission.files import format_mission

TRAIN_COUNT = 5
TEST_COUNT = 10
TEST_SEED_OFFSET = 1000


def random_mission(seed: int) -> tuple[Home, list[PaperWaypoint]]:
    """The home and waypoints of the mission drawn from ``seed``."""
    draw = random.Random(seed)
    home: Home = (round(draw.uniform(-60.0, 70.0), 4), round(draw.uniform(-180.0, 180.0), 4),
                  round(draw.uniform(0.0, 1500.0), 1))
    north = east = 0.0
    psi = 0.0
    points: list[PaperWaypoint] = [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, round(draw.uniform(5.0, 30.0), 1), 0.0)]
    for _ in range(draw.randint(3, 5)):
        course = draw.uniform(0.0, 2.0 * math.pi)
        length = draw.uniform(15.0, 90.0)
        north = round(north + length * math.cos(course), 2)
        east = round(east + length * math.sin(course), 2)
        psi = round(draw.uniform(-math.pi, math.pi), 4)
        points.append((north, east, round(draw.uniform(5.0, 40.0), 1), psi))
    if draw.random() < 0.5:
        points.append((north, east, 0.0, psi))
    return home, points


def random_files() -> dict[str, str]:
    """File name -> text of every random mission."""
    files: dict[str, str] = {}
    for prefix, count, offset in (("train", TRAIN_COUNT, 0), ("test", TEST_COUNT, TEST_SEED_OFFSET)):
        for k in range(count):
            home, waypoints = random_mission(offset + k)
            files[f"{prefix}_{k}.plan"] = format_mission(waypoint_mission(waypoints, home), "plan")
    return files


def main(argv: list[str] | None = None) -> int:
    """Write every random mission into ``argv[0]`` (default: ``random/`` beside this script)."""
    args = sys.argv[1:] if argv is None else argv
    write_files(random_files(), Path(args[0]) if args else Path(__file__).resolve().parent / "random")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
