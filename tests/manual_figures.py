"""The README's POSCTL / ALTCTL and Follow Me figures, in-process (deterministic): the real
plant, companion core and vehicle in one loop (tests/offboard_rig.py), a ground station's
MANUAL_CONTROL at 20 Hz and FOLLOW_TARGET at 1 Hz of sim time.

    python tests/manual_figures.py [--airframe planar-hex] [--controller path] [--wind 8]

Prints, after a takeoff to 5 m:
- POSCTL hold: the largest distance from where the vehicle was, over 10 s with the sticks
  centred, calm and in a steady wind east (``--wind`` m/s);
- POSCTL stick: the speed a full forward stick reaches in 6 s (MPC_VEL_MANUAL 10 m/s), and
  the distance from where it is centred to where the vehicle stops;
- ALTCTL: how far the same wind carries the vehicle in 10 s with the sticks centred;
- Follow Me: a target walking north at 1 and 2 m/s (position only, as MAVSDK sends it),
  followed from behind at FLW_TGT_DST 8 m and FLW_TGT_HT 8 m: the horizontal distance's
  mean and largest error, and the height's largest error, over 20 s once settled.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from offboard_rig import LoopRig
from pymavlink.dialects.v20 import common as mavlink2

from hexlink.geometry import ned_to_geodetic
from hexlink.vehicle import DEFAULT_HOME

NAN = math.nan


def _rig(airframe: str, controller: str | None, wind_east_mps: float) -> LoopRig:
    """A LoopRig whose plant blows ``wind_east_mps`` towards the east, hovering 5 m up."""
    import sim.plant
    from sim.wind import Wind

    plant_server = sim.plant.PlantServer
    sim.plant.PlantServer = functools.partial(plant_server, wind=Wind((0.0, wind_east_mps, 0.0)))  # type: ignore[misc]
    try:
        rig = LoopRig(airframe, controller)
    finally:
        sim.plant.PlantServer = plant_server  # type: ignore[misc]
    rig.take_off(5.0)
    return rig


class Sticks:
    """MANUAL_CONTROL at 20 Hz of sim time, after every control step."""

    def __init__(self) -> None:
        self.values = [0, 0, 500, 0]
        self._last = -1.0

    def __call__(self, rig: LoopRig) -> None:
        if rig.now_s - self._last >= 0.05 - 1e-9:
            self._last = rig.now_s
            rig.send(mavlink2.MAVLink_manual_control_message(1, *self.values, 0))


def _mode(rig: LoopRig, sticks: Sticks, main: int, sub: int = 0) -> None:
    sticks(rig)
    rig.send(mavlink2.MAVLink_command_long_message(1, 1, 176, 0, 1, main, sub, 0, 0, 0, 0))


def hold_drift(airframe: str, controller: str | None, wind: float, mode: int) -> float:
    rig, sticks = _rig(airframe, controller, wind), Sticks()
    _mode(rig, sticks, mode)
    rig.run(3.0, sticks)  # settle
    start = rig.state.position_ned_m
    worst = [0.0]

    def each(r: LoopRig) -> None:
        sticks(r)
        worst[0] = max(worst[0], math.dist(r.state.position_ned_m, start))

    rig.run(10.0, each)
    return worst[0]


def stick_and_stop(airframe: str, controller: str | None) -> tuple[float, float]:
    rig, sticks = _rig(airframe, controller, 0.0), Sticks()
    _mode(rig, sticks, 3)
    rig.run(1.0, sticks)
    sticks.values[0] = 1000
    rig.run(6.0, sticks)
    speed = rig.state.velocity_ned_mps[0]
    released = rig.state.position_ned_m[0]
    sticks.values[0] = 0
    rig.run(15.0, sticks)
    return speed, rig.state.position_ned_m[0] - released


def follow(airframe: str, controller: str | None, speed_mps: float) -> tuple[float, float, float]:
    rig = _rig(airframe, controller, 0.0)
    target = [10.0, 0.0]
    last = [-10.0]
    previous = [rig.now_s]
    errors: list[tuple[float, float]] = []
    settle_until = rig.now_s + 25.0

    def each(r: LoopRig) -> None:
        target[0] += speed_mps * (r.now_s - previous[0])
        previous[0] = r.now_s
        if r.now_s - last[0] >= 1.0 - 1e-9:
            last[0] = r.now_s
            lat, lon, alt = ned_to_geodetic(target[0], target[1], 0.0, DEFAULT_HOME)
            r.send(mavlink2.MAVLink_follow_target_message(
                0, 1, round(lat * 1e7), round(lon * 1e7), alt, [NAN] * 3, [NAN] * 3, [1.0, NAN, NAN, NAN],
                [NAN] * 3, [NAN] * 3, 0))
        if r.now_s > settle_until:
            n, e, d = r.state.position_ned_m
            errors.append((math.hypot(n - target[0], e - target[1]) - 8.0, -d - 8.0))

    rig.send(mavlink2.MAVLink_command_long_message(1, 1, 176, 0, 1, 4, 8, 0, 0, 0, 0))
    rig.run(45.0, each)
    mean = sum(d for d, _ in errors) / len(errors)
    return mean, max(abs(d) for d, _ in errors), max(abs(h) for _, h in errors)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--airframe", default="planar-hex")
    parser.add_argument("--controller", default=None)
    parser.add_argument("--wind", type=float, default=8.0, help="steady wind towards the east, m/s")
    args = parser.parse_args()
    a, c = args.airframe, args.controller
    print(f"{a}, {c or 'default'} controller", flush=True)
    print(f"POSCTL hold, 10 s: calm {hold_drift(a, c, 0.0, 3):.3f} m, "
          f"wind {args.wind:g} m/s {hold_drift(a, c, args.wind, 3):.3f} m", flush=True)
    speed, stop = stick_and_stop(a, c)
    print(f"POSCTL full forward stick, 6 s: {speed:.2f} m/s; centred: stops {stop:.2f} m on", flush=True)
    print(f"ALTCTL sticks centred, 10 s in wind {args.wind:g} m/s: {hold_drift(a, c, args.wind, 2):.3f} m",
          flush=True)
    for speed_mps in (1.0, 2.0):
        mean, worst, height = follow(a, c, speed_mps)
        print(f"Follow Me, target at {speed_mps:g} m/s: distance error mean {mean:+.2f} m, largest {worst:.2f} m; "
              f"height error largest {height:.3f} m", flush=True)


if __name__ == "__main__":
    main()
