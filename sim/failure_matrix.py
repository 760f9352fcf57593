"""``hexsim failures``: the rotor-failure matrix of issue 12 (README, docs/airframes.md).

Airframe (seed 000's PNPNPN planar-hex, the PPNNPN planar-hex-ppnnpn, the omni-hex) x failed
rotor 1..6 x when: in a hover (5 s into a 20 s hold at the top of seed 000 test 2's climb,
30 m up) and mid-leg (as the vehicle passes the middle of test 2's 100 m leg at cruise).
Every run stops the rotor (E = 0) with the airframes' default rotor lag, and the
companion is not told: it must find the failure itself (hexlink.control.fault_detection).
Each row: the outcome (completed / landed / crashed, sim.failure_watch), the touchdown
vertical speed, the distance from the failure point to the touchdown point, the largest
tilt after the failure and the detection delay.

The mid-leg time comes from a flight without failure (the first state past the leg's middle),
so both flights are the same up to the failure. Runs go on a process pool (``-j``).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

from hexlink.airframe import OmniHexParams, load_airframe
from hexlink.flight_plan import Waypoint
from hexlink.mission.files import load_mission
from hexlink.navigation import flown_mission
from hexlink.params import Params
from sim.bundled_missions import missions_dir
from sim.closed_loop import RunConfig, RunResult, fly_omni, fly_planar
from sim.rotors import MotorFailure

__all__ = ["AIRFRAMES", "add_arguments", "fly_case", "matrix", "run"]

AIRFRAMES = ("planar-hex", "planar-hex-ppnnpn", "omni-hex")
_CONTROLLER = {"planar-hex": "path", "planar-hex-ppnnpn": "path", "omni-hex": "lyapunov-di"}
_HOLD_S = 20.0
_HOVER_FAIL_AFTER_S = 5.0


def _waypoints(kind: str, hover: bool) -> list[Waypoint]:
    """Test 2 as the vehicle flies it; ``hover``: a 20 s hold at the top of the climb."""
    waypoints = list(flown_mission(load_mission(missions_dir() / "seed000_test2.plan"), Params(airframe_kind=kind).nav_settings(),
                                   attitude_items=False))
    if hover:
        top = next(i for i, wp in enumerate(waypoints) if wp.position_ned_m[2] < -1.0)
        waypoints[top] = replace(waypoints[top], hold_s=_HOLD_S)
    return waypoints


def _fly(name: str, waypoints: list[Waypoint], config: RunConfig) -> RunResult:
    model = load_airframe(name)
    if isinstance(model, OmniHexParams):
        return fly_omni(waypoints, _CONTROLLER[name], model, config)
    return fly_planar(waypoints, _CONTROLLER[name], model, config)


def _failure_time(name: str, hover: bool) -> float:
    """When the rotor stops: 5 s into the hold (hover), or passing the leg's middle."""
    kind = "omni-hex" if name == "omni-hex" else "planar-hex"
    waypoints = _waypoints(kind, hover)
    result = _fly(name, waypoints, RunConfig())
    trace = result.trace
    if hover:
        top = next(i for i, wp in enumerate(waypoints) if wp.position_ned_m[2] < -1.0)
        # Route vertex i + 1 is waypoint i (vertex 0 is the start): the vehicle moves on to
        # the next vertex when the hold at the top is over.
        left = next(t for t, index in zip(trace.time_s, trace.target_index) if index > top + 1)
        return left - _HOLD_S + _HOVER_FAIL_AFTER_S
    start, end = waypoints[1].position_ned_m[0], waypoints[2].position_ned_m[0]
    middle = 0.5 * (start + end)
    return next(t for t, p in zip(trace.time_s, trace.position_ned_m) if p[0] >= middle)


def fly_case(case: tuple[str, int, bool, float]) -> dict:
    """One row: (airframe, rotor, hover, failure time) -> the run's figures as a dict."""
    name, rotor, hover, fail_s = case
    kind = "omni-hex" if name == "omni-hex" else "planar-hex"
    result = _fly(name, _waypoints(kind, hover), RunConfig(motor_failures=(MotorFailure(rotor, fail_s, 0.0),)))
    figures = result.rotor_failure
    row = {"airframe": name, "rotor": rotor, "when": "hover" if hover else "mid-leg",
           "status": result.status.value, "reason": result.reason}
    row.update(figures.as_dict() if figures is not None else {})
    return row


def matrix(airframes=AIRFRAMES, rotors=range(1, 7), jobs: int | None = None, progress=None) -> list[dict]:
    """Every row of the matrix (module docstring), in order."""
    times = {(name, hover): _failure_time(name, hover) for name in airframes for hover in (True, False)}
    cases = [(name, rotor, hover, times[(name, hover)]) for name in airframes for hover in (True, False)
             for rotor in rotors]
    rows: list[dict] = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for row in pool.map(fly_case, cases):
            rows.append(row)
            if progress is not None:
                progress(len(rows), len(cases))
    return rows


def _cell(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def markdown(rows: list[dict]) -> str:
    header = ("| airframe | when | rotor | outcome | mode, action | touchdown (m/s) | failure to touchdown (m) "
              "| max tilt (deg) | detected after (ms) |")
    lines = [header, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        detection = None if r.get("detection_delay_s") is None else 1000.0 * r["detection_delay_s"]
        lines.append(f"| {r['airframe']} | {r['when']} | {r['rotor']} | {r.get('outcome', r['status'])} "
                     f"| {r.get('mode') or '-'}, {r.get('action') or '-'} | {_cell(r.get('touchdown_speed_mps'), '.2f')} "
                     f"| {_cell(r.get('failure_to_touchdown_m'), '.1f')} | {_cell(r.get('max_tilt_deg'), '.0f')} "
                     f"| {_cell(detection, '.0f')} |")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--airframe", action="append", choices=AIRFRAMES,
                        help="only this airframe (repeatable; default: all three)")
    parser.add_argument("-j", "--jobs", type=int, default=None, metavar="N",
                        help="processes to fly on (default: all cores)")
    parser.add_argument("--json", action="store_true", help="print the rows as one JSON list instead of a table")


def run(args: argparse.Namespace) -> int:
    if args.jobs is not None and args.jobs < 1:
        print("hexsim failures: -j takes a number of processes, 1 or more", file=sys.stderr)
        return 2

    def progress(done: int, total: int) -> None:
        print(f"\rflown {done}/{total}", end="", file=sys.stderr, flush=True)

    rows = matrix(tuple(args.airframe or AIRFRAMES), jobs=args.jobs, progress=progress)
    print(file=sys.stderr)
    print(json.dumps(rows) if args.json else markdown(rows))
    return 0
