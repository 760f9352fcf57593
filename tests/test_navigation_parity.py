"""One navigation for both runners: a mission flies the same track in-process (``hexsim
run``'s :mod:`sim.closed_loop`) and in the lockstep SITL pair (plant process, companion,
vehicle), including the legs the vehicle adds (NAV_TAKEOFF from where it stands, NAV_LAND
level then straight down with the slow last 2 m, the RTL item and RTL mode climbing to
RTL_RETURN_ALT). Before hexlink/navigation.py the two flew missions that end on the ground
differently.

Tracks are compared at the same plant times; the only difference the link makes is
float32 (well under a millimetre), so 1 cm is a wide bound that still catches a leg flown
differently (a diagonal instead of level-then-down is metres off).
"""

from __future__ import annotations

import contextlib
import math
import time

from sitl_helpers import free_udp_port

from hexlink.airframe import PlanarHexParams
from hexlink.companion.core import StepRecord
from hexlink.companion.loop import CompanionLoop, open_gcs_link, open_plant_link
from hexlink.companion.mission_start import MissionStarter
from hexlink.flight_plan import PlanKind
from hexlink.geometry import ned_to_geodetic
from hexlink.mission.items import (
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_MISSION,
    Mission,
    MissionItem,
)
from hexlink.navigation import flown_mission, return_plan
from hexlink.params import Params
from hexlink.state import VehicleState
from hexlink.vehicle import Vehicle
from sim.closed_loop import PlantStart, RunConfig, RunResult, fly_planar
from sim.sitl import PlantProcess, SitlOptions, fly_sitl

AIRFRAME = PlanarHexParams()
HOME = (47.397742, 8.545594, 488.0)
TOLERANCE_M = 0.01
DEADLINE_S = 120.0  # wall time for one lockstep flight on a loaded machine


def item(command: int, north: float = 0.0, east: float = 0.0, up: float = 0.0) -> MissionItem:
    if command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return MissionItem(command, MAV_FRAME_MISSION)
    lat, lon, _ = ned_to_geodetic(north, east, -up, HOME)
    return MissionItem(command, MAV_FRAME_GLOBAL_RELATIVE_ALT, lat, lon, up)


def settings():
    return Params(airframe_kind="planar-hex").nav_settings()


def in_process(mission: Mission) -> RunResult:
    """What ``hexsim run`` flies: the mission as navigation plans it, from landed at home."""
    return fly_planar(flown_mission(mission, settings(), attitude_items=False), "path", AIRFRAME, RunConfig())


def track(times_s, positions) -> dict[int, tuple[float, float, float]]:
    return {round(t * 1e6): tuple(p) for t, p in zip(times_s, positions)}


def assert_same_track(sitl: dict, reference: dict, what: str) -> None:
    common = sorted(set(sitl) & set(reference))
    # Both runs cover the same times, bar a period or two at the ends.
    assert len(common) >= 0.99 * max(len(sitl), len(reference)), what
    worst = max(math.dist(sitl[t], reference[t]) for t in common)
    assert worst <= TOLERANCE_M, f"{what}: tracks {worst:.4f} m apart"


def assert_flown_as_planned(reference: RunResult, lowest_down_m: float) -> None:
    """The legs the vehicle adds are really there (the parity is not of two wrong tracks)."""
    downs = [p[2] for p in reference.trace.position_ned_m]
    assert reference.status.value == "completed"
    assert min(downs) <= lowest_down_m + 0.1
    # Done at the touchdown point's acceptance radius, on the way down to the ground.
    assert abs(reference.trace.position_ned_m[-1][2]) <= settings().acceptance_radius_m + 0.01


def test_takeoff_then_nav_land_flies_the_same_track_in_process_and_in_the_pair():
    mission = Mission((item(MAV_CMD_NAV_TAKEOFF, up=4.0), item(MAV_CMD_NAV_WAYPOINT, 12.0, 0.0, 4.0),
                       item(MAV_CMD_NAV_LAND, 12.0, 6.0)), HOME)
    reference = in_process(mission)
    assert_flown_as_planned(reference, -4.0)
    # Level to above the landing point, then straight down: never lower than 4 m before it.
    for (n, e, d) in reference.trace.position_ned_m:
        if e < 5.5 and n > 11.0:
            assert d < -3.5
    sitl = fly_sitl(mission, AIRFRAME, "planar-hex", "path", SitlOptions(lockstep=True, gcs_port=free_udp_port()))
    assert sitl.result.waypoints_total == reference.waypoints_total
    assert_same_track(track(sitl.result.trace.time_s, sitl.result.trace.position_ned_m),
                      track(reference.trace.time_s, reference.trace.position_ned_m), "NAV_LAND")


def test_rtl_item_climbs_to_rtl_return_alt_in_both_runners():
    # Takeoff to 2 m, a waypoint at 2 m, RTL with RTL_RETURN_ALT 5: home at 5 m.
    mission = Mission((item(MAV_CMD_NAV_TAKEOFF, up=2.0), item(MAV_CMD_NAV_WAYPOINT, 15.0, 0.0, 2.0),
                       item(MAV_CMD_NAV_RETURN_TO_LAUNCH)), HOME)
    reference = in_process(mission)
    assert_flown_as_planned(reference, -settings().return_altitude_m)
    sitl = fly_sitl(mission, AIRFRAME, "planar-hex", "path", SitlOptions(lockstep=True, gcs_port=free_udp_port()))
    assert_same_track(track(sitl.result.trace.time_s, sitl.result.trace.position_ned_m),
                      track(reference.trace.time_s, reference.trace.position_ned_m), "RTL item")


class _ReturnAfterMission:
    """The pair's hooks: start the mission at the first state; at the first state after the
    mission completes, switch to RTL mode (as a ground station's RTL would); record every
    control step until the return is done."""

    def __init__(self, vehicle: Vehicle, mission: Mission):
        self.vehicle = vehicle
        self.starter = MissionStarter(vehicle, mission)
        self.mission_done = False
        self.returning = False
        self.finished = False
        self.steps: list[StepRecord] = []

    def on_state(self, state: VehicleState, now_s: float) -> None:
        if not self.starter.started:
            self.starter(state, now_s)
        elif self.mission_done and not self.returning:
            self.vehicle.observe(state, [0.0] * 6, None, now_s)  # the vehicle's position now
            assert self.vehicle.return_to_launch(now_s) is None
            self.returning = True

    def on_step(self, record: StepRecord) -> None:
        if record.info is None or self.finished:
            return
        self.steps.append(record)
        done = record.progress is not None and record.progress.done
        if record.plan.kind == PlanKind.MISSION and done:
            self.mission_done = True
        if record.plan.kind == PlanKind.RETURN and done:
            self.finished = True


def _fly_pair_with_rtl_mode(mission: Mission) -> _ReturnAfterMission:
    vehicle = Vehicle("planar-hex", HOME)
    hooks = _ReturnAfterMission(vehicle, mission)
    options = SitlOptions(lockstep=True, gcs_port=free_udp_port(), home=HOME)
    with contextlib.ExitStack() as stack:
        gcs = stack.enter_context(open_gcs_link(options.gcs_port))
        plant_link = stack.enter_context(open_plant_link())
        plant = stack.enter_context(PlantProcess("planar-hex", options))
        loop = CompanionLoop.build(vehicle, AIRFRAME, "path", plant_link=plant_link,
                                   plant_address=plant.start(), gcs_link=gcs,
                                   on_state=hooks.on_state, on_step=hooks.on_step)
        deadline = time.monotonic() + DEADLINE_S
        while not hooks.finished:
            assert time.monotonic() < deadline, "the pair did not finish the return in time"
            assert plant.exit_status() is None, "the plant process ended"
            loop.run_once(0.05)
    return hooks


def test_rtl_mode_after_a_mission_flies_the_same_track_in_process_and_in_the_pair():
    mission = Mission((item(MAV_CMD_NAV_TAKEOFF, up=3.0), item(MAV_CMD_NAV_WAYPOINT, 0.0, 18.0, 3.0)), HOME)
    first = in_process(mission)
    assert first.status.value == "completed"
    start = PlantStart.after(first)
    position = (start.state[0], start.state[2], start.state[4])  # the planar plant's n, e, d
    back = fly_planar(return_plan(position, settings()), "path", AIRFRAME, RunConfig(), start=start)
    assert_flown_as_planned(back, -settings().return_altitude_m)  # climbed from 3 m to 5 m

    pair = _fly_pair_with_rtl_mode(mission)
    sitl = track([r.state.time_s for r in pair.steps], [r.state.position_ned_m for r in pair.steps])
    reference = track(first.trace.time_s + back.trace.time_s,
                      first.trace.position_ned_m + back.trace.position_ned_m)
    assert_same_track(sitl, reference, "mission then RTL mode")
