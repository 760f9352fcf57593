"""``hexsim run MISSION``: fly a mission file in-process and report the papers' figures."""

from __future__ import annotations

import argparse
import json
import math
import sys

from hexlink.airframe import AirframeError, PlanarHexParams, load_airframe
from hexlink.cli_support import UserError
from hexlink.control.planar import PLANAR_CONTROLLERS
from hexlink.mission.files import load_mission
from hexlink.mission.items import MissionError, mission_to_waypoints
from sim.closed_loop import RunConfig, RunResult, fly_planar

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mission", metavar="MISSION", help="mission file: QGroundControl .plan or QGC WPL 110")
    parser.add_argument("--airframe", default="planar-hex",
                        help="planar-hex (seed 000) or a path to an airframe .toml (default: %(default)s)")
    parser.add_argument("--controller", default="path",
                        help="lelkov (seed 000's trajectory loop) or path (ours) (default: %(default)s)")
    parser.add_argument("--noise", type=int, metavar="SEED",
                        help="add seed 000 test 5's noise to the trajectory loop's outputs, drawn from SEED")
    parser.add_argument("--plot", metavar="FILE.png", help="draw path, offset and thrusts to FILE.png")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object as the last stdout line instead of the summary")
    parser.add_argument("--max-time", type=float, metavar="S",
                        help="give up after S seconds of sim time (default: from the route length)")


def _load_waypoints(path: str):
    try:
        mission = load_mission(path)
        waypoints = mission_to_waypoints(mission, attitude_items=False)
    except MissionError as exc:
        raise UserError(str(exc)) from None
    if len(waypoints) < 2:
        raise UserError(f"{path} has {len(waypoints)} waypoint(s); a run needs at least two")
    return waypoints


def _load_planar_airframe(name: str) -> PlanarHexParams:
    try:
        airframe = load_airframe(name)
    except AirframeError as exc:
        raise UserError(str(exc)) from None
    if not isinstance(airframe, PlanarHexParams):
        raise UserError(f"airframe {name} is not supported by hexsim run yet; use planar-hex")
    return airframe


def run(args: argparse.Namespace) -> int:
    if args.controller not in PLANAR_CONTROLLERS:
        raise UserError(f"unknown controller {args.controller!r}; choose {' or '.join(PLANAR_CONTROLLERS)}")
    if args.max_time is not None and not (math.isfinite(args.max_time) and args.max_time > 0):
        raise UserError("--max-time must be a positive number of seconds")
    airframe = _load_planar_airframe(args.airframe)
    waypoints = _load_waypoints(args.mission)
    config = RunConfig(noise_seed=args.noise, max_time_s=args.max_time)

    def progress(t_s: float, reached: int, total: int) -> None:
        print(f"\r  t = {t_s:7.1f} s   waypoint {min(reached + 1, total)} of {total}", end="", file=sys.stderr)

    result = fly_planar(waypoints, args.controller, airframe, config, None if args.json else progress)
    if not args.json:
        print("\r" + " " * 50 + "\r", end="", file=sys.stderr)
    if args.plot:
        from sim.plots import plot_run

        plot_run(result, args.plot, title=f"{args.mission} - {args.controller}")
    if args.json:
        print(json.dumps(result.summary_dict()))
    else:
        print(_summary_text(result, args))
    return 0 if result.status.value == "completed" else 1


def _summary_text(result: RunResult, args: argparse.Namespace) -> str:
    o = result.offset
    offset = "n/a" if o is None else f"mean {o.mean:.3f} m, std {o.std:.3f} m, max {o.max:.3f} m"
    lines = [
        f"{args.mission}: {result.status.value} ({result.reason})",
        f"  controller      {args.controller} on {args.airframe}" + (f", noise seed {args.noise}" if args.noise is not None else ""),
        f"  waypoints       {result.waypoints_reached} of {result.waypoints_total}",
        f"  flight time     {result.flight_time_s:.2f} s",
        f"  offset          {offset}",
        f"  motor thrust    {result.thrust_min_n:.2f} .. {result.thrust_max_n:.2f} N",
        f"  wall time       {result.wall_s:.2f} s ({result.realtime_factor:.0f}x real time)",
    ]
    if args.plot:
        lines.append(f"  plot            {args.plot}")
    return "\n".join(lines)
