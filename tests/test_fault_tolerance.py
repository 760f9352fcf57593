"""Fault-tolerant control (issue 12 item 3): what the controllers and the vehicle do once a
rotor failure is known, against the real plants with rotor lag (sim.plant_model).

The detector's own sensitivity and false-alarm margins are tests/test_fault_detection.py's;
the injected path over MAVLink is tests/test_failure_injection.py's; parity of the pair with
in-process runs with a failure, tests/test_sitl.py's.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from hexlink.airframe import load_airframe
from hexlink.control.fault_detection import SOURCE_DETECTED, SOURCE_REPORTED, RotorFault
from hexlink.control.fault_tolerance import ACTION_CONTINUE, ACTION_LAND, respond
from hexlink.flight_plan import Waypoint
from hexlink.vehicle.modes import Mode, custom_mode_of
from sim.closed_loop import RunConfig, RunStatus, fly_omni, fly_planar
from sim.rotors import MotorFailure
from sim.run_options import load_waypoints
from sim.turbulence import dryden
from sim.wind import Wind

MISSIONS = Path(__file__).resolve().parent.parent / "missions"
PNPNPN = load_airframe("planar-hex")
PPNNPN = load_airframe("planar-hex-ppnnpn")
OMNI = load_airframe("omni-hex")
# Up to 10 m, then 30 m north at cruise: the failure comes mid-leg, at about t = 14 s.
LEG = [Waypoint((0.0, 0.0, -10.0)), Waypoint((30.0, 0.0, -10.0))]


def _fault(rotor: int, source: str = SOURCE_DETECTED, effectiveness: float = 0.0) -> RotorFault:
    return RotorFault(rotor, effectiveness, 1.0, source)


@pytest.mark.parametrize("rotor", range(1, 7))
def test_the_response_follows_the_authority_left(rotor):
    """Du, Quan and Cai: PNPNPN keeps no single failure with full control (land, heading
    given up, on the boundary of the attainable set); PPNNPN keeps it for rotors 1-4 (fly
    on) but not 5 and 6, where not even a still heading is left (spinning, land); the omni
    airframe on five rotors lands with its attitude freed."""
    seed = respond(PNPNPN, _fault(rotor))
    assert (seed.mode, seed.action) == ("yaw_free", ACTION_LAND)
    other = respond(PPNNPN, _fault(rotor))
    expected = ("full", ACTION_CONTINUE) if rotor <= 4 else ("spinning", ACTION_LAND)
    assert (other.mode, other.action) == expected
    assert other.hover_thrust_margin > 0.4
    omni = respond(OMNI, _fault(rotor))
    assert (omni.mode, omni.action) == ("five_rotors", ACTION_LAND)


def test_a_half_failed_rotor_reported_keeps_full_control_a_detected_one_lands():
    """Reported: decided and flown as reported. Detected: decided as a stopped rotor (the
    worst the estimate allows), flown with the estimate."""
    reported = respond(PNPNPN, _fault(3, SOURCE_REPORTED, 0.5))
    assert reported.mode == "full" and reported.action == ACTION_CONTINUE and reported.effectiveness_at(9.0, 0.05)[2] == 0.5
    detected = respond(PNPNPN, _fault(3, SOURCE_DETECTED, 0.5))
    assert detected.action == ACTION_LAND and detected.mode == "yaw_free"
    assert detected.effectiveness_at(1.0, 0.05)[2] == detected.effectiveness_at(9.0, 0.05)[2] == 0.5
    # With full control left (PPNNPN), the belief follows a stopped rotor's spin-down.
    spinning = respond(PPNNPN, _fault(3, SOURCE_DETECTED, 0.5))
    assert spinning.mode == "full" and spinning.effectiveness_at(1.0, 0.05)[2] == 0.5
    assert spinning.effectiveness_at(1.05, 0.05)[2] == pytest.approx(0.5 * math.exp(-2.0))
    weak = respond(PNPNPN, _fault(3, SOURCE_REPORTED, 0.1))  # too little to count on
    assert weak.action == ACTION_LAND and weak.effectiveness_at(1.0, 0.05)[2] == 0.0


@pytest.mark.parametrize("rotor", [1, 4])
def test_the_seed_airframe_losing_a_rotor_mid_leg_lands_softly_where_it_was(rotor):
    """Undetected by anyone but the controller: found within 50 ms, heading given up, the
    attitude caught and the vehicle down at a safe speed within a few metres."""
    baseline = fly_planar(LEG, "path", PNPNPN)
    assert baseline.status is RunStatus.COMPLETED and baseline.rotor_failure is None
    t_mid = next(t for t, p in zip(baseline.trace.time_s, baseline.trace.position_ned_m) if p[0] >= 15.0)
    result = fly_planar(LEG, "path", PNPNPN, RunConfig(motor_failures=(MotorFailure(rotor, t_mid, 0.0),)))
    figures = result.rotor_failure
    assert result.status is RunStatus.LANDED, result.reason
    assert figures.detected and figures.detection_source == "detected" and figures.detection_delay_s < 0.05
    assert (figures.mode, figures.action, figures.outcome) == ("yaw_free", "land", "landed")
    assert figures.touchdown_speed_mps <= 1.0
    assert figures.failure_to_touchdown_m < 5.0
    assert figures.max_tilt_deg < 75.0  # the transient is violent: 40-62 deg measured


def test_the_ppnnpn_airframe_losing_rotor_2_in_a_hover_flies_on_with_its_heading():
    hover = [Waypoint((0.0, 0.0, -10.0), hold_s=12.0)]
    result = fly_planar(hover, "path", PPNNPN, RunConfig(motor_failures=(MotorFailure(2, 8.0, 0.0),)))
    figures = result.rotor_failure
    assert (figures.mode, figures.action) == ("full", "continue")
    assert result.status is RunStatus.COMPLETED and figures.outcome == "completed", result.reason
    after = [(t, p, e) for t, p, e in zip(result.trace.time_s, result.trace.position_ned_m, result.trace.euler_rad)
             if t > 10.0]
    assert max(math.dist(p, (0.0, 0.0, -10.0)) for _, p, _ in after) < 0.5  # holding again
    assert max(abs(e[2]) for _, _, e in after) < math.radians(30.0)  # and its heading


def test_no_false_alarm_in_wind_and_moderate_turbulence():
    wind = Wind((0.0, 4.0, 0.0), turbulence=dryden("moderate", seed=3))
    planar = fly_planar(LEG, "path", PNPNPN, RunConfig(wind=wind))
    assert planar.status is RunStatus.COMPLETED and planar.rotor_failure is None
    assert all(getattr(i, "fault_response", None) is None for i in [planar])  # nothing latched either
    omni = fly_omni(LEG, "lyapunov-di", OMNI, RunConfig(wind=wind))
    assert omni.status is RunStatus.COMPLETED, omni.reason


def test_no_false_alarm_descending_through_5_mps_and_moderate_turbulence():
    # Found by the comparison sweep (issue 14): the omni's 30 m vertical descent of
    # climb_descent through a 5 m/s wind and moderate gusts took the gusts' drag, up to
    # 13 m/s of airspeed, for a lost rotor 3 with the floor at 10 m/s of unknown wind.
    waypoints = load_waypoints(str(MISSIONS / "climb_descent.plan"), "omni-hex", attitude_items=True, minimum=1)
    wind = Wind((0.0, 5.0, 0.0), turbulence=dryden("moderate", seed=570396973))
    for controller in ("geometric", "lyapunov"):
        run = fly_omni(list(waypoints), controller, OMNI, RunConfig(wind=wind))
        assert run.status is RunStatus.COMPLETED, (controller, run.reason)


def test_a_false_alarm_lands_and_the_run_ends_at_touchdown():
    # A false alarm made on purpose: the controller's model believes its rotors answer at
    # once while the plant's lag 0.12 s, far outside the detector's band of a factor 2, so a
    # quick change of command reads as a lost rotor (severe turbulence on an 8 m/s wind does
    # it too, issue 12's open false alarms, but which seeds do moves with every change to the
    # flight). The landing it starts must end at touchdown like any failsafe landing, not
    # run out of time.
    from hexlink.control.omni import OmniController
    from sim.rotors import with_time_constant

    waypoints = load_waypoints(str(MISSIONS / "seed000_test2.plan"), "omni-hex", attitude_items=True, minimum=1)
    believed = with_time_constant(OMNI, 0.0)

    def controller(wps):
        return OmniController.from_waypoints("geometric", believed, wps, control_period_s=0.004)

    run = fly_omni(list(waypoints), "geometric", with_time_constant(OMNI, 0.12), RunConfig(),
                   controller_factory=controller)
    assert run.status is RunStatus.LANDED, run.reason
    assert run.reason.startswith("landed after a false alarm (rotor ") and run.motor_failures == ()
    # On the ground (omni x: n, e, d, ...), to the millimetre the state a period after touchdown lifts.
    assert run.end_plant_state is not None and abs(run.end_plant_state[2]) < 0.005


def test_a_false_alarm_on_the_ground_has_landed_already():
    # Found by the comparison sweep: the omni on its filter, standing at its start, pushed
    # into the ground towards a first waypoint its estimate put a metre away, and the
    # ground's reaction read as a lost rotor; the run then waited for a touchdown that never
    # came. The take-off point (Route.take_off) no longer sends it there, so the judge's rule
    # is tested on its own: a failsafe landing that begins on the ground has ended, one that
    # begins in the air has not.
    from hexlink.control.route import build_route
    from hexlink.state import VehicleState
    from sim.flight_judge import FlightJudge

    def state(down_m):
        return VehicleState(3.0, (0.0, 0.0, down_m), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    route = build_route((0.0, 0.0, 0.0), [Waypoint((0.0, 0.0, 0.0)), Waypoint((0.0, 0.0, -5.0))])
    cause = "a false alarm (rotor 6 reported failed, none had)"
    for down_m, ended in ((0.0, True), (-4.0, False)):
        judge = FlightJudge(route, 2, RunConfig(), omni=True)
        assert not judge.on_state(state(down_m))
        judge.begin_landing(state(down_m), cause)
        assert judge.finished is ended
    result = judge.result(0.0)  # the one in the air: still landing, not yet a verdict
    assert result.status is not RunStatus.LANDED
    judge = FlightJudge(route, 2, RunConfig(), omni=True)
    judge.on_state(state(0.0))
    judge.begin_landing(state(0.0), cause)
    assert judge.result(0.0).status is RunStatus.LANDED
    assert judge.result(0.0).reason == f"landed after {cause}"


def test_the_vehicle_says_what_happened_and_switches_to_land():
    from test_vehicle import Rig  # a vehicle flying a mission, and its clock

    rig = Rig().flying()
    assert rig.v.armed and rig.v.mode == Mode.MISSION
    out = rig.v.on_rotor_failure(respond(PNPNPN, _fault(6, SOURCE_DETECTED)), rig.t)
    texts = [m for m in out if m.get_type() == "STATUSTEXT"]
    assert [m.text for m in texts] == ["Motor 6 failure detected: yaw given up, landing"]
    assert texts[0].severity == mavlink.MAV_SEVERITY_CRITICAL
    assert rig.v.mode == Mode.LAND and rig.v.plan.kind == "land"
    beats = [m for m in out + rig.v.tick(rig.t + 1.5) if m.get_type() == "HEARTBEAT"]
    assert beats and beats[-1].system_status == mavlink.MAV_STATE_CRITICAL
    assert beats[-1].custom_mode == custom_mode_of(Mode.LAND)
    # A response that flies on keeps the mode: said, CRITICAL, still the mission.
    rig = Rig().flying()
    out = rig.v.on_rotor_failure(respond(PPNNPN, _fault(2, SOURCE_REPORTED)), rig.t)
    assert [m.text for m in out if m.get_type() == "STATUSTEXT"] == ["Motor 2 failure reported: full control, flying on"]
    assert rig.v.mode == Mode.MISSION
