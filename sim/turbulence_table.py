"""``python -m sim.turbulence_table``: the README's turbulence table (issue 12).

Each controller flies its airframe's paper mission (planar: seed 000 test 2; omni: seed 001's
mission on the paper's 10 s schedule) in calm air and under light, moderate and severe Dryden
turbulence (sim.turbulence, MIL-F-8785C at 10 m, no mean wind), 10 turbulence seeds each,
with the airframes' default rotor lag. Printed: the offset mean / std / max over the runs
(the mean and std of each run's offset, averaged; the largest max), how many runs completed,
and how many the rotor-failure detector took for a failure (false alarms).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.mission.files import load_mission
from hexlink.navigation import flown_mission, mission_to_waypoints
from hexlink.params import Params
from sim.bundled_missions import missions_dir
from sim.closed_loop import RunConfig, fly_omni, fly_planar
from sim.turbulence import dryden
from sim.wind import CALM, Wind

__all__ = ["CASES", "LEVELS", "fly", "main"]

LEVELS = ("calm", "light", "moderate", "severe")
CASES = (("planar-hex", "path"), ("planar-hex", "lelkov"), ("omni-hex", "lyapunov"), ("omni-hex", "lyapunov-di"))


def fly(case: tuple[str, str, str, int]) -> tuple[float, float, float, bool, bool]:
    """(airframe, controller, level, seed) -> offset mean, std, max, completed, false alarm."""
    airframe, controller, level, seed = case
    wind = CALM if level == "calm" else Wind(turbulence=dryden(level, seed=seed))
    config = RunConfig(wind=wind)
    if airframe == "omni-hex":
        waypoints = mission_to_waypoints(load_mission(missions_dir() / "seed001_mission.plan"))
        result = fly_omni(waypoints, controller, OmniHexParams(), config, timed_s=10.0)
    else:
        waypoints = flown_mission(load_mission(missions_dir() / "seed000_test2.plan"),
                                  Params(airframe_kind="planar-hex").nav_settings(), attitude_items=False)
        result = fly_planar(waypoints, controller, PlanarHexParams(), config)
    # No rotor fails here: a failsafe landing (or a landing not finished in time) is the
    # detector's false alarm.
    alarm = result.status.value == "landed" or "failsafe" in result.reason
    offset = result.offset
    return offset.mean, offset.std, offset.max, result.status.value == "completed", alarm


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="turbulence seeds per level (default: 10)")
    parser.add_argument("-j", "--jobs", type=int, default=None, help="processes (default: all cores)")
    args = parser.parse_args(argv)
    cases = [(a, c, level, seed) for a, c in CASES for level in LEVELS
             for seed in (range(1) if level == "calm" else range(args.seeds))]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(fly, cases))
    rows = ["| airframe, controller | " + " | ".join(LEVELS) + " |", "|---|" + "---|" * len(LEVELS)]
    for a, c in CASES:
        cells = []
        for level in LEVELS:
            runs = [r for case, r in zip(cases, results) if case[:3] == (a, c, level)]
            n = len(runs)
            mean = sum(r[0] for r in runs) / n
            std = sum(r[1] for r in runs) / n
            worst = max(r[2] for r in runs)
            done = sum(r[3] for r in runs)
            alarms = sum(r[4] for r in runs)
            note = f" ({done}/{n} completed" + (f", {alarms} alarms" if alarms else "") + ")"
            cells.append(f"{mean:.3f} / {std:.3f} / {worst:.3f}{note}")
        rows.append(f"| {a}, {c} | " + " | ".join(cells) + " |")
    print("\n".join(rows))
    print(f"flew {len(cases)} runs", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
