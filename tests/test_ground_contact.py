"""Ground contact (hexlink.ground_contact): a descent onto a ground waypoint ends when the
vehicle behaves like one that stands on the ground, not when its estimated height says so.

* The stages (ground contact, maybe landed, landed) and how each is lost.
* The arrival: only at a route's last vertex on the ground, its hold waited out there.
* In-process: a vehicle whose estimate puts it 0.6 m above the ground (a barometer drift)
  used to end "stuck" on the ground under every planar controller; it now completes, down
  on the true ground.
* The companion's control step and the vehicle's land detector apply the same rule: the
  pair's mission completes, and a landing on such an estimate is seen as landed and disarms.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2
from udp_vehicle_server import Wire, state_at

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.control.route import build_route
from hexlink.controllers import control_step, planar_controller
from hexlink.flight_plan import FlightPlan, PlanKind, Waypoint
from hexlink.ground_contact import (
    AIRBORNE,
    BAND_TRIGGER_TIME_S,
    CONTACT_START,
    GROUND_CONTACT,
    MAYBE_LANDED,
    STAGE_S,
    Lift,
    contact_step,
    hover_thrust_n,
    touchdown_lift,
    touchdown_step,
)
from hexlink.ground_contact import LANDED as STAGE_LANDED
from hexlink.state import VehicleState
from hexlink.vehicle import Mode, Vehicle
from hexlink.vehicle.land_detector import LandDetector
from sim import closed_loop
from sim.closed_loop import RunConfig, fly_planar
from sim.onboard_navigation import EstimateErrors

AIRFRAME = PlanarHexParams()
HOVER_N = AIRFRAME.mass_kg * AIRFRAME.gravity_mps2
DT = 0.004
STILL = (0.0, 0.0, 0.0)


def _steps(memory, seconds, *, start=0.0, thrust=0.6, down=-0.6, velocity=STILL, rates=STILL):
    t = start
    for _ in range(round(seconds / DT)):
        memory = contact_step(memory, t, thrust, down, velocity, rates)
        t += DT
    return memory, t


# -- the stages ---------------------------------------------------------------------------


def test_the_three_stages_take_a_third_of_the_trigger_time_each():
    memory, entered, t = CONTACT_START, {}, 0.0
    for _ in range(round(1.2 / DT)):
        memory = contact_step(memory, t, 0.6, -0.6, STILL, STILL)
        entered.setdefault(memory.stage, t)
        t += DT
    assert entered[AIRBORNE] == 0.0  # the evidence starts, no stage yet
    for stage in (GROUND_CONTACT, MAYBE_LANDED, STAGE_LANDED):
        assert stage * STAGE_S <= entered[stage] <= stage * STAGE_S + stage * DT
    assert memory == (STAGE_LANDED, entered[STAGE_LANDED])  # and it stays landed


@pytest.mark.parametrize("kwargs", [{"thrust": 0.85}, {"velocity": (0.0, 0.0, 0.7)},  # past 2.5 x 0.25 m/s
                                    {"velocity": (1.6, 0.0, 0.0)}])
def test_no_contact_evidence_is_airborne_at_once(kwargs):
    landed, t = _steps(CONTACT_START, 1.2)
    assert landed.stage == STAGE_LANDED
    after, _ = _steps(landed, DT, start=t, **kwargs)
    assert after == CONTACT_START


def test_rotation_drops_back_to_ground_contact_and_limits_widen_once_maybe_landed():
    landed, t = _steps(CONTACT_START, 1.2)
    # Maybe landed: 2.5 times the vertical speed limit passes, rotation at 25 deg/s too.
    kept, t = _steps(landed, DT, start=t, velocity=(0.0, 0.0, 0.5), rates=(math.radians(25.0), 0.0, 0.0))
    assert kept.stage == STAGE_LANDED
    spun, _ = _steps(kept, DT, start=t, rates=(math.radians(60.0), 0.0, 0.0))
    assert spun.stage == GROUND_CONTACT
    # Not yet maybe landed: 25 deg/s keeps it at ground contact, 0.3 m/s is no contact.
    contact, t = _steps(CONTACT_START, STAGE_S + 0.01)
    assert contact.stage == GROUND_CONTACT
    still, _ = _steps(contact, STAGE_S + 0.01, start=t, rates=(math.radians(25.0), 0.0, 0.0))
    assert still.stage == GROUND_CONTACT


def test_an_estimate_on_the_ground_is_contact_at_hover_thrust_too():
    # Landed short of its waypoint, the controller holds the height at hover thrust; the
    # estimate, in the ground band, is still moving 0.3 m/s (the touchdown unseen by the IMU).
    # Resting takes BAND_TRIGGER_TIME_S (8 s): a vehicle skimming the ground reaches its
    # waypoint long before.
    drifting = (0.3, 0.0, 0.02)
    skimming, t = _steps(CONTACT_START, BAND_TRIGGER_TIME_S - 0.1, thrust=1.0, down=-0.05, velocity=drifting)
    assert skimming.stage == MAYBE_LANDED
    landed, _ = _steps(skimming, 0.2, start=t, thrust=1.0, down=-0.05, velocity=drifting)
    assert landed.stage == STAGE_LANDED
    aloft, _ = _steps(CONTACT_START, 9.0, thrust=1.0, down=-0.3, velocity=drifting)
    assert aloft == CONTACT_START  # hovering 0.3 m up: no evidence at all


def test_hover_thrust_is_the_planar_weight_and_none_for_the_omni_hex():
    assert hover_thrust_n(AIRFRAME) == pytest.approx(6.0 * 9.81)
    assert hover_thrust_n(OmniHexParams()) is None


# -- the arrival ----------------------------------------------------------------------------


def _on_ground_believed_up(t, down_m=-0.6):
    return VehicleState(t, (0.4, -0.3, down_m), STILL, (1.0, 0.0, 0.0, 0.0), STILL)


def _arrive(route, index, seconds, thrust_fraction=0.6):
    memory, t, arrived_at = CONTACT_START, 10.0, None
    thrusts = [thrust_fraction * HOVER_N / 6.0] * 6
    for _ in range(round(seconds / DT)):
        memory, arrived = touchdown_step(memory, route, index, _on_ground_believed_up(t), thrusts, Lift(HOVER_N))
        if arrived and arrived_at is None:
            arrived_at = t
        t += DT
    return arrived_at


def test_a_last_ground_vertex_is_arrived_at_by_contact_and_its_hold_waited_out():
    up = Waypoint((0.0, 0.0, -5.0))
    route = build_route((0.0, 0.0, 0.0), [up, Waypoint((0.0, 0.0, 0.0))])
    arrived_at = _arrive(route, 2, 2.0)
    assert arrived_at is not None and 11.0 <= arrived_at <= 11.02
    held = build_route((0.0, 0.0, 0.0), [up, Waypoint((0.0, 0.0, 0.0), hold_s=3.0)])
    arrived_at = _arrive(held, 2, 5.0)
    assert arrived_at is not None and 14.0 <= arrived_at <= 14.02
    assert _arrive(route, 2, 2.0, thrust_fraction=0.9) is None  # pushing up: not down
    assert _arrive(route, 1, 2.0) is None  # not the last vertex
    aloft = build_route((0.0, 0.0, 0.0), [up, Waypoint((0.0, 0.0, -0.5))])
    assert _arrive(aloft, 2, 2.0) is None  # the last vertex is not on the ground


def test_without_a_lift_only_resting_in_the_band_arrives():
    """With no lift to judge by (None), a last ground vertex is arrived at after resting in
    the ground band for BAND_TRIGGER_TIME_S, whatever the rotors are asked for; above the band
    it never is."""
    route = build_route((0.0, 0.0, 0.0), [Waypoint((0.0, 0.0, -5.0)), Waypoint((4.0, 0.0, 0.0))])
    thrusts = [3.0, -2.0, 1.0, 0.5, -1.5, 2.5]

    def arrive(down_m, seconds):
        memory, t = CONTACT_START, 10.0
        for _ in range(round(seconds / DT)):
            memory, arrived = touchdown_step(memory, route, 2, _on_ground_believed_up(t, down_m), thrusts, None)
            if arrived:
                return t
            t += DT
        return None

    arrived_at = arrive(-0.05, BAND_TRIGGER_TIME_S + 1.0)
    assert arrived_at is not None and arrived_at == pytest.approx(10.0 + BAND_TRIGGER_TIME_S, abs=0.02)
    assert arrive(-0.6, 2.0 * BAND_TRIGGER_TIME_S) is None


def test_the_omni_lift_is_the_upward_force_of_its_rotors():
    """touchdown_lift of the omni-hex: the hover allocation (rotors 1 and 2 at half the weight)
    lifts exactly the weight, level; tilted by 60 deg about north the same thrusts lift half
    of it; the planar hex's lift is its collective thrust."""
    from hexlink.control.omni_allocation import allocate

    omni = OmniHexParams()
    lift = touchdown_lift(omni)
    weight = omni.mass_kg * omni.gravity_mps2
    hover = allocate((0.0, 0.0, -weight), (0.0, 0.0, 0.0), omni).thrusts_n
    assert lift.fraction(hover, (1.0, 0.0, 0.0, 0.0)) == pytest.approx(1.0, abs=1e-12)
    half = math.radians(30.0)
    assert lift.fraction(hover, (math.cos(half), math.sin(half), 0.0, 0.0)) == pytest.approx(0.5, abs=1e-12)
    planar = touchdown_lift(AIRFRAME)
    assert planar.axes_frd is None and planar.fraction([HOVER_N / 6.0] * 6, (1.0, 0.0, 0.0, 0.0)) == pytest.approx(1.0)


def test_an_omni_on_the_ground_believed_up_ends_its_landing_on_contact():
    """Paper test 4 on the filter, sensor seed 0: lyapunov-di stands at its landing from 47.7 s
    while its estimate puts it 0.4 m up. Its observer winds the lift down; with the lift
    below 0.8 of the weight for the stages' second the landing is arrived at, where it used
    to be taken for a lost rotor 4 (the detector now waits below 1 m on the way to a ground
    waypoint), or, without the lift, to wait 34 s for the estimate to come down into the band."""
    from pathlib import Path

    from hexlink.mission.files import load_mission
    from hexlink.navigation import mission_to_waypoints
    from sim.closed_loop import fly_omni

    mission = load_mission(Path(__file__).resolve().parent.parent / "missions" / "seed000_test4.plan")
    run = fly_omni(mission_to_waypoints(mission), "lyapunov-di", OmniHexParams(),
                   RunConfig(state_source="estimate", sensor_seed=0))
    assert run.status.value == "completed", run.reason
    assert run.flight_time_s < 52.0


def test_an_omni_landing_short_of_its_waypoint_ends_on_the_ground():
    """Paper test 4's last step with a 10 % heavier plant: geometric's integral has not built
    up when its long step to the landing meets the ground 1.9 m short, and the ground holds
    it there. It used to wait there until the stuck rule ended the run; resting on the ground
    it has landed."""
    from pathlib import Path

    from hexlink.mission.files import load_mission
    from hexlink.navigation import mission_to_waypoints
    from sim.closed_loop import fly_omni

    mission = load_mission(Path(__file__).resolve().parent.parent / "missions" / "seed000_test4.plan")
    run = fly_omni(mission_to_waypoints(mission), "geometric", OmniHexParams(),
                   RunConfig(plant_mass_scale=1.1, plant_inertia_scale=1.2))
    assert run.status.value == "completed", run.reason
    assert run.end_plant_state[2] == pytest.approx(0.0, abs=0.01)
    assert math.hypot(run.end_plant_state[0], run.end_plant_state[1]) > 0.5  # short of it: the ground's rule


# -- in-process: a height estimate 0.6 m high -------------------------------------------------


class _HighEstimate:
    """The navigation of an estimate-mode run whose height drifts to 0.6 m too high over the
    first 10 s: the truth otherwise, so the flight is deterministic and quick."""

    def __init__(self) -> None:
        self.errors = EstimateErrors()
        self.alignment_s = 0.0
        self.position_ned_m = (0.0, 0.0, 0.0)
        self.height_sigma_m = 0.0  # sure of its height: the fixed band

    def estimate(self, plant, truth: VehicleState) -> VehicleState:
        p = truth.position_ned_m
        return truth._replace(position_ned_m=(p[0], p[1], p[2] - 0.6 * min(1.0, truth.time_s / 10.0)))

    def failure(self):
        return None


HOP = [Waypoint((0.0, 0.0, 0.0)), Waypoint((0.0, 0.0, -5.0)), Waypoint((3.0, 0.0, -5.0)),
       Waypoint((3.0, 0.0, 0.0))]


@pytest.mark.parametrize("controller", ["path", "lelkov", "px4", "stabilize"])
def test_a_flight_on_a_high_estimate_ends_on_the_ground(monkeypatch, controller):
    monkeypatch.setattr(closed_loop, "_navigation", lambda config, plant: _HighEstimate())
    run = fly_planar(HOP, controller, AIRFRAME, RunConfig(state_source="estimate", stuck_after_s=15.0))
    assert run.status.value == "completed", run.reason
    assert run.trace.position_ned_m[-1][2] == 0.0  # down on the true ground
    # It waited there for the evidence: about a second after touching down.
    touchdown = next(t for t, p in zip(run.trace.time_s, run.trace.position_ned_m) if p[2] == 0.0
                     and t > 5.0)
    assert 0.9 <= run.trace.time_s[-1] - touchdown <= 6.0


# -- the pair's side: the companion's control step and the vehicle's land detector -----------


def test_the_companions_control_step_completes_a_plan_on_contact():
    start = (0.4, -0.3, -0.6)
    route = build_route(start, [Waypoint((0.4, -0.3, 0.0))])
    controller = planar_controller("lelkov", AIRFRAME, route)
    plan = FlightPlan(3, PlanKind.MISSION, True, (Waypoint((0.4, -0.3, 0.0)),))
    memory = controller.initial_memory(_on_ground_believed_up(0.0))
    touchdown, done_at = CONTACT_START, None
    for k in range(round(3.0 / DT)):
        step = control_step(controller, memory, plan, _on_ground_believed_up(k * DT), touchdown, Lift(HOVER_N))
        memory, touchdown = step.memory, step.touchdown
        if step.progress.done:
            done_at = k * DT
            break
    assert done_at is not None and 1.0 <= done_at <= 2.5
    assert step.info.done and step.progress.reached == 1
    # Without a lift to judge by, resting in the ground band is the only evidence: 0.6 m up
    # is above it, so the plan is not done.
    memory, touchdown = controller.initial_memory(_on_ground_believed_up(0.0)), CONTACT_START
    for k in range(round(3.0 / DT)):
        step = control_step(controller, memory, plan, _on_ground_believed_up(k * DT), touchdown)
        memory, touchdown = step.memory, step.touchdown
    assert not step.progress.done


def test_the_land_detector_takes_contact_for_landed_only_while_descending():
    land = LandDetector(HOVER_N)
    land.armed()
    thrusts = [0.6 * HOVER_N / 6.0] * 6
    land.update(_on_ground_believed_up(0.0, down_m=-3.0)._replace(velocity_ned_mps=(0.0, 0.0, 0.5)), True, 0.0)
    assert not land.on_ground
    for k in range(round(1.2 / DT)):
        land.update(_on_ground_believed_up(k * DT), True, k * DT, thrusts)
    assert not land.on_ground  # not flown onto the ground: the height test alone
    for k in range(round(1.2 / DT)):
        land.update(_on_ground_believed_up(2.0 + k * DT), True, 2.0 + k * DT, thrusts, descending=True)
    assert land.on_ground and land.has_flown
    land.update(_on_ground_believed_up(4.0), True, 4.0, [HOVER_N / 6.0] * 6, descending=True)
    assert not land.on_ground  # thrust back up, 0.6 m up by the estimate: in the air at once
    without = LandDetector()
    for k in range(round(1.2 / DT)):
        without.update(_on_ground_believed_up(k * DT), True, k * DT, thrusts, descending=True)
    assert not without.on_ground


@pytest.mark.parametrize("hover", [HOVER_N, None])
def test_the_vehicle_sees_a_landing_on_a_high_estimate_as_landed_and_disarms(hover):
    vehicle = Vehicle("planar-hex", hover_thrust_n=hover)
    wire = Wire()
    t = 0.0
    vehicle.observe(state_at((0.0, 0.0, -3.0)), [HOVER_N / 6.0] * 6, None, t)
    arm = mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                1, 21196, 0, 0, 0, 0, 0)  # forced: in the air
    wire.send(vehicle, arm, t)
    land = mavlink2.MAVLink_command_long_message(1, 1, mavlink2.MAV_CMD_NAV_LAND, 0, *(math.nan,) * 7)
    wire.send(vehicle, land, t)
    assert vehicle.armed and vehicle.mode == Mode.LAND
    believed = state_at((0.0, 0.0, -0.6))  # on the ground, believed 0.6 m up
    for _ in range(round(4.0 / DT)):
        t += DT
        vehicle.observe(believed, [0.6 * HOVER_N / 6.0] * 6, None, t)
        vehicle.tick(t)
    if hover is None:
        assert vehicle.armed and vehicle.landed_state == mavlink2.MAV_LANDED_STATE_LANDING
    else:  # landed after 1 s of evidence, disarmed COM_DISARM_LAND (2 s) later
        assert not vehicle.armed and vehicle.landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND
