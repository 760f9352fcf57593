"""Issue 3: the omni airframe through the project's runner and ``hexsim run``.

The paper's mission (seed 001, Section 4; missions/seed001_mission.plan) flown with
``--airframe omni-hex --timed 10`` must show what Figs. 2-3 and docs/missions.md#seed-001-steps claim:
position steps settle (2 %) within 6.5 s and attitude steps within 7.5 s, no overshoot, each
command reached (1 cm, 0.5 deg), and position and attitude decoupled (under 2 cm of move
during the pure rotations, under 0.5 deg during the pure translations). Also: a large
(> 150 deg) attitude step (shaped, without overshoot), model mismatch with and without the
disturbance estimate, the controller's sequencing, the segment metrics on synthetic step
responses, the CLI's one-sentence errors, and the Euler-123 conversion the plots use.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from sitl_helpers import hexsim_command

from hexlink.airframe import load_airframe
from hexlink.control.omni import OmniController, min_jerk
from hexlink.control.route import build_route
from hexlink.controllers import controller_names, make_controller
from hexlink.errors import UserError
from hexlink.flight_plan import Waypoint
from hexlink.geometry import euler_to_quat, quat_to_euler
from hexlink.mission.items import MAV_CMD_NAV_WAYPOINT, MAV_CMD_WAYPOINT_USER_1
from hexlink.state import VehicleState
from sim import cli as hexsim_cli
from sim import run_command
from sim.closed_loop import RunConfig, RunStatus, fly_omni, negative_thrust_fraction
from sim.plots import paper_euler123, plot_run
from sim.rotors import ideal_rotors
from sim.segments import (
    attitude_angles_rad,
    overshoot_pct,
    segment_bounds,
    segment_metrics,
    settling_time_s,
)

ROOT = Path(__file__).resolve().parents[1]
MISSION = str(ROOT / "missions" / "seed001_mission.plan")
# The paper's rotors are ideal (thrust as commanded): these figures are the paper's and the
# README's seed 001 tables, flown with rotor time constant 0 (sim/rotors.py).
PARAMS = ideal_rotors(load_airframe("omni-hex"))
TRANSLATIONS, ROTATIONS = (0, 3, 4), (1, 2)  # w1 (climb), w4, w5 / w2 (yaw), w3 (roll-pitch)
VOLATILE = ("wall_s", "realtime_factor")  # the only keys that depend on the machine


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    run_command.add_arguments(parser)
    return parser.parse_args(list(argv))


def _fly(*options: str):
    """``hexsim run MISSION --airframe omni-hex --motor-tau 0 --json OPTIONS`` in-process:
    (result, JSON)."""
    result, _ = run_command.run_mission(_args(MISSION, "--airframe", "omni-hex", "--motor-tau", "0", "--json",
                                              *options))
    return result, json.loads(json.dumps(result.summary_dict()))


@pytest.fixture(scope="module")
def paper():
    return _fly("--timed", "10")


@pytest.fixture(scope="module")
def mismatch():
    scale = ("--timed", "10", "--plant-mass-scale", "1.1", "--plant-inertia-scale", "1.2")
    return {name: _fly("--controller", name, *scale)[1] for name in controller_names("omni-hex")}


# --- the paper's mission (Section 4) ---------------------------------------------------------


def test_paper_mission_completes_every_item(paper):
    _, summary = paper
    assert summary["status"] == "completed"
    assert summary["waypoints_reached"] == summary["waypoints_total"] == 5
    assert len(summary["segments"]) == 5
    # Steps: 10 m climb, 90 deg yaw, 90 deg roll-pitch (DESIGN item 7), 10 m north, 10 m east.
    steps = [(s["position_step_m"], s["attitude_step_deg"]) for s in summary["segments"]]
    np.testing.assert_allclose(steps, [(10, 0), (0, 90), (0, 90), (10, 0), (10, 0)], atol=1e-3)


def test_position_steps_settle_within_6_5_s_without_overshoot(paper):
    for j in TRANSLATIONS:
        s = paper[1]["segments"][j]
        # (s + 1)^2 with the paper's K1 = 1, K2 = 2: (1 + t) e^-t = 2 % at t = 5.83 s.
        assert 5.0 < s["position_settling_s"] <= 6.5, (j, s)
        assert s["position_overshoot_pct"] < 2.0, (j, s)
        assert s["attitude_settling_s"] is None and s["attitude_overshoot_pct"] is None


def test_attitude_steps_settle_within_7_5_s_without_overshoot(paper):
    for j in ROTATIONS:
        s = paper[1]["segments"][j]
        assert 6.0 < s["attitude_settling_s"] <= 7.5, (j, s)
        assert s["attitude_overshoot_pct"] < 2.0, (j, s)
        assert s["position_settling_s"] is None and s["position_overshoot_pct"] is None


def test_every_command_is_reached(paper):
    for j, s in enumerate(paper[1]["segments"]):
        assert s["final_position_error_m"] < 0.01, (j, s)
        assert s["final_attitude_error_deg"] < 0.5, (j, s)


def test_position_and_attitude_are_decoupled(paper):
    """Figs. 2-3: w3's rotation leaves the position alone, w4/w5's moves the attitude."""
    for j in ROTATIONS:
        s = paper[1]["segments"][j]
        assert s["max_position_deviation_m"] < 0.02, (j, s)
        assert s["max_attitude_deviation_deg"] is None
    for j in TRANSLATIONS:
        s = paper[1]["segments"][j]
        assert s["max_attitude_deviation_deg"] < 0.5, (j, s)
        assert s["max_position_deviation_m"] is None


def test_paper_mission_needs_reversible_rotors_and_fits_the_limits(paper):
    result, summary = paper
    # DESIGN: about 80 % of samples need a reversed rotor.
    assert summary["negative_thrust_fraction"] > 0.5  # most of the flight needs a reversed rotor
    assert summary["negative_thrust_fraction"] == pytest.approx(
        negative_thrust_fraction(result.trace.thrusts_n), abs=1e-4)
    assert -PARAMS.thrust_max_n < summary["thrust_n"]["min"] < 0.0 < summary["thrust_n"]["max"] < PARAMS.thrust_max_n
    assert min(result.trace.allocation_scale) == 1.0  # the wrench always fitted


def test_real_cli_prints_the_same_json(paper):
    """One real ``hexsim run`` process: same figures as the in-process run (deterministic)."""
    done = subprocess.run(
        hexsim_command("run", MISSION, "--airframe", "omni-hex", "--timed", "10", "--motor-tau", "0", "--json"),
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout.strip().splitlines()[-1])
    expected = dict(paper[1])
    for key in VOLATILE:
        printed.pop(key)
        expected.pop(key)
    assert printed == expected


def test_plot_draws_the_omni_figure(paper, tmp_path):
    target = tmp_path / "omni.png"
    plot_run(paper[0], str(target), title="seed 001")
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- model mismatch: mass x1.1, inertia x1.2 -------------------------------------------------


def test_mismatch_without_estimate_droops_about_a_metre(mismatch):
    """Eq. 29 has no integral action: at rest K1 r~ = 0.1 g, so 0.981 m of steady offset."""
    for j, s in enumerate(mismatch["lyapunov"]["segments"]):
        assert s["final_position_error_m"] > 0.5, (j, s)
        assert s["final_position_error_m"] == pytest.approx(0.1 * PARAMS.gravity_mps2, rel=0.03), (j, s)


def test_mismatch_with_estimate_ends_every_segment_within_5_cm(mismatch):
    summary = mismatch["lyapunov-di"]
    assert summary["waypoints_reached"] == 5
    for j, s in enumerate(summary["segments"]):
        assert s["final_position_error_m"] < 0.05, (j, s)
        assert s["final_attitude_error_deg"] < 0.5, (j, s)


# --- a large attitude step (erratum 6) through the runner ------------------------------------


def _axis_angle(axis, angle):
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return (math.cos(angle / 2), *(math.sin(angle / 2) * a))


def test_170_deg_step_completes_without_blow_up():
    roll, pitch, yaw = quat_to_euler(_axis_angle((1.0, -2.0, 0.5), math.radians(170.0)))
    waypoints = [
        Waypoint((0.0, 0.0, -10.0), yaw_rad=0.0, command=MAV_CMD_WAYPOINT_USER_1),
        Waypoint((0.0, 0.0, -10.0), yaw_rad=yaw, roll_rad=roll, pitch_rad=pitch,
                 command=MAV_CMD_WAYPOINT_USER_1, seq=1),
    ]
    result = fly_omni(waypoints, "lyapunov", PARAMS, timed_s=15.0)
    assert result.status is RunStatus.COMPLETED, result.reason
    assert np.isfinite(np.asarray(result.trace.thrusts_n)).all()
    assert min(result.trace.allocation_scale) == 1.0  # bounded Gibbs feedback: no saturation
    big = result.segments[1]
    assert big.attitude_step_deg == pytest.approx(170.0, abs=1e-6)
    assert big.attitude_settling_s is not None and big.final_attitude_error_deg < 0.5
    assert big.max_position_deviation_m < 0.05
    # Shaped into a rate- and acceleration-limited turn (tests/test_attitude_shaping.py).
    assert big.attitude_overshoot_pct <= 1.0


# --- the controller: sequencing, smoother, purity --------------------------------------------


def _hover_state(t, position=(0.0, 0.0, -10.0), quaternion=(1.0, 0.0, 0.0, 0.0)):
    return VehicleState(t, position, (0.0, 0.0, 0.0), quaternion, (0.0, 0.0, 0.0))


def _two_items(**options):
    waypoints = [
        Waypoint((0.0, 0.0, -10.0), yaw_rad=0.0, hold_s=1.0, command=MAV_CMD_WAYPOINT_USER_1),
        Waypoint((5.0, 0.0, -10.0), yaw_rad=0.0, roll_rad=math.radians(30.0), command=MAV_CMD_WAYPOINT_USER_1,
                 seq=1),
    ]
    return OmniController.from_waypoints("lyapunov", PARAMS, waypoints, start_ned_m=(0.0, 0.0, -10.0), **options)


def test_timed_schedule_commands_item_k_at_k_periods():
    controller = _two_items(timed_s=2.0)
    memory = controller.initial_memory(_hover_state(1.0))  # t0 = 1 s
    seen = []
    for t in (1.0, 2.996, 3.0, 4.996, 5.0):
        _, memory, info = controller.step(_hover_state(t), memory)
        seen.append((info.target_index, info.done))
    assert seen == [(1, False), (1, False), (2, False), (2, False), (2, True)]


def test_arrival_needs_position_and_attitude_and_the_hold():
    controller = _two_items()
    memory = controller.initial_memory(_hover_state(0.0))
    tilted = euler_to_quat(math.radians(5.0), 0.0, 0.0)  # in the radius, attitude 5 deg off
    _, memory, info = controller.step(_hover_state(0.0, quaternion=tilted), memory)
    assert info.target_index == 1
    _, memory, info = controller.step(_hover_state(0.5), memory)  # reached: the 1 s hold starts
    assert info.target_index == 1
    _, memory, info = controller.step(_hover_state(1.6), memory)
    assert info.target_index == 2 and not info.done
    goal = euler_to_quat(math.radians(30.0), 0.0, 0.0)
    _, memory, info = controller.step(_hover_state(2.0, (5.3, 0.0, -10.0), goal), memory)
    assert info.done  # 0.3 m inside the default 0.5 m radius, attitude exact, no hold


def test_nav_waypoints_stay_level_and_a_missing_yaw_keeps_the_heading():
    waypoints = [Waypoint((0.0, 0.0, -5.0), command=MAV_CMD_NAV_WAYPOINT),
                 Waypoint((5.0, 0.0, -5.0), yaw_rad=math.radians(30.0), command=MAV_CMD_NAV_WAYPOINT, seq=1)]
    controller = OmniController.from_waypoints("lyapunov-di", PARAMS, waypoints)
    start = euler_to_quat(0.0, 0.0, math.radians(-40.0))
    memory = controller.initial_memory(_hover_state(0.0, (0.0, 0.0, 0.0), start))
    np.testing.assert_allclose(memory.goal_quaternions[1], start, atol=1e-12)
    np.testing.assert_allclose(memory.goal_quaternions[2], euler_to_quat(0.0, 0.0, math.radians(30.0)),
                               atol=1e-12)


def test_step_is_pure():
    controller = _two_items(timed_s=2.0)
    memory = controller.initial_memory(_hover_state(0.0))
    state = _hover_state(0.004, (0.1, -0.2, -9.5), euler_to_quat(0.1, -0.2, 0.3))
    first = controller.step(state, memory)
    second = controller.step(state, memory)
    assert first[0] == second[0] and first[2] == second[2]


def test_controller_rejects_what_it_cannot_fly():
    route = build_route((0.0, 0.0, 0.0), [Waypoint((0.0, 0.0, -1.0))])
    # Names are the registry's to check (hexlink.controllers), the law keeps no table.
    with pytest.raises(UserError, match="flies the planar-hex airframe"):
        make_controller(PARAMS, "path", (0.0, 0.0, 0.0), [Waypoint((0.0, 0.0, -1.0))], 0.004)
    with pytest.raises(ValueError):
        OmniController("lyapunov", PARAMS, route, timed_s=0.0)
    controller = OmniController("lyapunov", PARAMS, route)
    with pytest.raises(ValueError):
        controller.step(_hover_state(0.0), controller.initial_memory(_hover_state(0.0)), disturbance=object())


def test_min_jerk_starts_and_ends_at_rest():
    assert min_jerk(0.0) == (0.0, 0.0, 0.0) and min_jerk(1.0) == (1.0, 0.0, 0.0)
    s, ds, dds = min_jerk(0.5)
    assert s == pytest.approx(0.5) and ds == pytest.approx(1.875) and dds == pytest.approx(0.0)


def _force_jump_n(smoothing_s):
    """Largest sample-to-sample change of the force command after a 10 m step at t = 10 s."""
    waypoints = [Waypoint((0.0, 0.0, -10.0), yaw_rad=0.0, command=MAV_CMD_WAYPOINT_USER_1),
                 Waypoint((10.0, 0.0, -10.0), yaw_rad=0.0, command=MAV_CMD_WAYPOINT_USER_1, seq=1)]

    def factory(wps):
        return OmniController.from_waypoints("lyapunov", PARAMS, wps, timed_s=10.0, smoothing_s=smoothing_s)

    result = fly_omni(waypoints, model=PARAMS, controller_factory=factory)
    t = np.asarray(result.trace.time_s)
    force = np.asarray(result.trace.force_body_n)
    jumps = np.linalg.norm(np.diff(force, axis=0), axis=1)[t[1:] > 9.0]
    return float(jumps.max()), result.segments[1]


def test_command_smoother_removes_the_force_jump():
    """DESIGN seed 001 item 8: a step makes the force jump m K1 |step| = 5 N in one sample."""
    jump, _ = _force_jump_n(None)
    assert jump == pytest.approx(0.5 * 10.0, rel=0.02)
    smooth_jump, segment = _force_jump_n(4.0)
    assert smooth_jump < 0.05
    assert segment.final_position_error_m < 0.01 and segment.position_overshoot_pct < 2.0


# --- segment metrics on synthetic step responses ---------------------------------------------

DT = 0.001


def _critically_damped(t):
    """Unit step response of (s + 1)^2: error (1 + t) e^-t."""
    return 1.0 - (1.0 + t) * np.exp(-t)


def _underdamped(t, zeta=0.5, wn=2.0):
    wd = wn * math.sqrt(1 - zeta * zeta)
    phi = math.acos(zeta)
    return 1.0 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta * zeta)


def test_settling_time_of_an_exponential():
    t = np.arange(0.0, 10.0, DT)
    assert settling_time_s(t, np.exp(-t), 0.02) == pytest.approx(math.log(50.0), abs=2 * DT)
    assert settling_time_s(t, np.zeros_like(t), 0.02) == 0.0
    assert settling_time_s(t, np.ones_like(t), 0.02) is None  # never settles


def test_overshoot_of_an_underdamped_step():
    t = np.arange(0.0, 10.0, DT)
    zeta = 0.5
    expected = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))  # 16.3 %
    assert overshoot_pct(3.0 * (_underdamped(t, zeta) - 1.0), 3.0) == pytest.approx(expected, abs=0.01)


def _synthetic_mission():
    """Two 10 s segments: a 4 m step north (critically damped) with the attitude still, then
    a 60 deg roll step (underdamped, zeta 0.5) with a 1 cm east wobble."""
    t = np.arange(0.0, 20.0, DT)
    first, second = t < 10.0, t >= 10.0
    tau = np.where(second, t - 10.0, 0.0)
    position = np.zeros((t.size, 3))
    position[:, 0] = np.where(first, 4.0 * _critically_damped(t), 4.0)
    position[:, 1] = np.where(second, 0.01 * np.sin(2.0 * tau), 0.0)
    roll = np.where(second, math.radians(60.0) * _underdamped(tau), 0.0)
    quaternion = np.array([euler_to_quat(r, 0.0, 0.0) for r in roll])
    goal_p = np.tile([4.0, 0.0, 0.0], (t.size, 1))
    goal_q = np.array([euler_to_quat(0.0 if f else math.radians(60.0), 0.0, 0.0) for f in first])
    index = np.where(first, 1, 2)
    return t, position, quaternion, goal_p, goal_q, index


def test_segment_metrics_of_a_synthetic_mission():
    from scipy.optimize import brentq

    move, turn = segment_metrics(*_synthetic_mission())
    # Segment 1: 4 m, settles where (1 + t) e^-t = 0.02, never overshoots, attitude still.
    assert move.position_step_m == pytest.approx(4.0) and move.attitude_step_deg == 0.0
    settle = brentq(lambda s: (1 + s) * math.exp(-s) - 0.02, 1.0, 10.0)
    assert move.position_settling_s == pytest.approx(settle, abs=2 * DT)
    assert move.position_overshoot_pct == 0.0
    assert move.attitude_settling_s is None and move.attitude_overshoot_pct is None
    assert move.max_attitude_deviation_deg == 0.0 and move.max_position_deviation_m is None
    assert move.final_position_error_m == pytest.approx(4.0 * (1 + 10.0) * math.exp(-10.0), rel=1e-2)
    # Segment 2: 60 deg, 16.3 % overshoot, settling read off the envelope, 1 cm wobble.
    assert turn.attitude_step_deg == pytest.approx(60.0) and turn.position_step_m == 0.0
    assert turn.attitude_overshoot_pct == pytest.approx(16.3, abs=0.05)
    tau = np.arange(0.0, 10.0, DT)
    error = np.abs(_underdamped(tau) - 1.0)
    expected = tau[np.flatnonzero(error > 0.02)[-1] + 1]
    assert turn.attitude_settling_s == pytest.approx(expected, abs=2 * DT)
    assert turn.max_position_deviation_m == pytest.approx(0.01, abs=1e-5)
    assert turn.position_settling_s is None and turn.max_attitude_deviation_deg is None


def test_segment_bounds_and_angles():
    assert segment_bounds([1, 1, 2, 2, 2, 3]) == [(0, 2), (2, 5), (5, 6)]
    assert segment_bounds([]) == []
    q = euler_to_quat(0.0, 0.0, math.radians(120.0))
    assert math.degrees(attitude_angles_rad(q, (1.0, 0.0, 0.0, 0.0))[0]) == pytest.approx(120.0)
    minus = tuple(-c for c in q)  # the same attitude
    assert attitude_angles_rad(minus, q)[0] == pytest.approx(0.0, abs=1e-7)


# --- the CLI's one-sentence errors -----------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--airframe", "omni-hex", "--controller", "path"], "flies the planar-hex airframe"),
        (["--airframe", "omni-hex", "--controller", "pid"], "unknown controller"),
        (["--airframe", "omni-hex", "--timed", "-1"], "--timed must be a positive number"),
        (["--airframe", "omni-hex", "--plant-mass-scale", "0"], "--plant-mass-scale must be"),
        (["--airframe", "omni-hex", "--plant-inertia-scale", "inf"], "--plant-inertia-scale must be"),
        (["--airframe", "omni-hex", "--noise", "3"], "planar-hex airframe only"),
        (["--controller", "lyapunov"], "flies the omni-hex airframe"),
        (["--timed", "10"], "--timed is for the omni-hex airframe"),
        ([], "only the fully actuated omni-hex airframe can fly"),
    ],
)
def test_cli_errors_are_one_sentence(argv, words, capsys):
    assert hexsim_cli.main(["run", MISSION, *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err and "Traceback" not in err


# --- plots and bench -------------------------------------------------------------------------


def _load_generator():
    spec = importlib.util.spec_from_file_location("make_seed001", ROOT / "missions" / "make_seed001.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_plot_angles_are_the_papers_euler_123():
    make = _load_generator()
    for waypoint in make.PAPER_WAYPOINTS:
        ned = make.paper_waypoint_to_ned(waypoint)
        np.testing.assert_allclose(paper_euler123(ned.quaternion), waypoint[3:], atol=1e-12)


def test_a_stiffer_vertical_gain_set_as_parameters_climbs_faster():
    """LYA_K1_POS_D = 4, LYA_K2_VEL_D = 4: the vertical loop's poles move from -1 (double)
    to -2 (double), so the 2 % settling time of a climb halves (5.8 s -> 2.9 s)."""
    from hexlink.params import Params

    waypoints = [Waypoint((0.0, 0.0, -5.0), hold_s=10.0, command=MAV_CMD_NAV_WAYPOINT)]  # hold: settle
    stiff = Params()
    assert stiff.set("LYA_K1_POS_D", 4.0) is None and stiff.set("LYA_K2_VEL_D", 4.0) is None
    settle = {}
    for name, params in (("default", Params()), ("stiff", stiff)):
        def factory(wps, params=params):
            return make_controller(PARAMS, "lyapunov", (0.0, 0.0, 0.0), wps, 0.004, params)
        result = fly_omni(waypoints, model=PARAMS, config=RunConfig(max_time_s=12.0), controller_factory=factory)
        t = np.asarray(result.trace.time_s)
        down = np.asarray(result.trace.position_ned_m)[:, 2]
        outside = np.flatnonzero(np.abs(down + 5.0) > 0.02 * 5.0)
        settle[name] = t[outside[-1] + 1]
    assert settle["stiff"] == pytest.approx(settle["default"] / 2.0, rel=0.1)


def test_a_first_waypoint_on_the_ground_asking_another_heading_is_turned_to_in_the_air():
    """The ground holds a landed vehicle (no sliding, no spinning), so a take-off point whose
    heading differs from the vehicle's would hold it there for ever; it is arrived at at once
    (Route.take_off), and its heading, carried by the next waypoint, is turned to in the air."""
    waypoints = [Waypoint((0.0, 0.0, 0.0), yaw_rad=math.radians(90.0)), Waypoint((0.0, 0.0, -5.0))]
    result = fly_omni(waypoints, "lyapunov", PARAMS, RunConfig(max_time_s=40.0))
    assert result.status is RunStatus.COMPLETED, result.reason
    final_yaw = quat_to_euler(tuple(result.end_plant_state[6:10]))[2]
    assert math.degrees(final_yaw) == pytest.approx(90.0, abs=2.0)
    assert -result.end_plant_state[2] == pytest.approx(5.0, abs=0.5)


@pytest.mark.parametrize("controller", ["lyapunov", "lyapunov-di", "geometric"])
def test_a_long_step_to_a_landing_keeps_the_weight_carried_and_flies_the_leg(controller):
    """Paper test 4 ends with a 143 m step 20 m down to a landing at home. Scaling the whole
    wrench at the thrust limits scaled the weight's support too: the vehicle sank as it
    accelerated (lyapunov-di into the ground 76 m short, stuck there; the others 5 m off the
    leg). With the weight kept (omni_allocation), every step flies its straight leg."""
    from hexlink.mission.files import load_mission
    from hexlink.navigation import mission_to_waypoints

    missions = Path(__file__).resolve().parent.parent / "missions"
    waypoints = mission_to_waypoints(load_mission(missions / "seed000_test4.plan"))
    result = fly_omni(waypoints, controller, PARAMS)
    assert result.status is RunStatus.COMPLETED, result.reason
    assert result.offset.max < 1.0
