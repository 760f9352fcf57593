"""sim.flight_judge: the end-of-run rules ``hexsim run`` and ``hexlink sitl`` share, fed
synthetic states and steps (no plant, no controller)."""

from __future__ import annotations

import math
from typing import NamedTuple

import pytest

from hexlink.control.route import build_route
from hexlink.flight_plan import Waypoint
from hexlink.geometry import euler_to_quat
from hexlink.state import VehicleState
from sim.flight_judge import FlightJudge, RunConfig, RunStatus

ZERO = (0.0, 0.0, 0.0)
LEVEL = (1.0, 0.0, 0.0, 0.0)
HOVER_N = [10.0] * 6
ROUTE = build_route(ZERO, [Waypoint((10.0, 0.0, -5.0)), Waypoint((20.0, 0.0, -5.0))])  # 11.2 + 10 m


class Info(NamedTuple):
    target_index: int
    done: bool = False


def _state(t: float, north: float = 0.0, vn: float = 0.0, q=LEVEL) -> VehicleState:
    return VehicleState(t, (north, 0.0, -5.0), (vn, 0.0, 0.0), q, ZERO)


def _fly(judge: FlightJudge, states, infos) -> None:
    for state, info in zip(states, infos):
        if judge.on_state(state) or judge.on_step(state, HOVER_N, info):
            return


def test_done_completes_and_flight_time_runs_from_first_motion_to_arrival():
    judge = FlightJudge(ROUTE, 2, RunConfig())
    states = [_state(0.0), _state(1.0, 0.0, 0.5), _state(2.0, 10.0, 1.0), _state(3.0, 20.0, 1.0)]
    _fly(judge, states, [Info(1), Info(1), Info(2), Info(2, done=True)])
    result = judge.result(wall_s=0.5)
    assert result.status is RunStatus.COMPLETED and result.reason == "every waypoint was reached"
    assert result.flight_time_s == pytest.approx(2.0)  # moved at t = 1, done at t = 3
    assert result.waypoints_reached == 2 and result.sim_time_s == 3.0
    assert result.realtime_factor == pytest.approx(6.0)
    assert len(result.trace.time_s) == 4 and result.trace.quaternion == []  # planar: no omni fields


def test_no_new_waypoint_for_stuck_after_s_is_stuck():
    judge = FlightJudge(ROUTE, 2, RunConfig(stuck_after_s=5.0))
    t = [0.5 * k for k in range(20)]
    _fly(judge, [_state(tk) for tk in t], [Info(1)] * len(t))
    assert judge.status is RunStatus.STUCK and judge.t == 5.5  # first step more than 5 s after t = 0
    assert judge.result(1.0).waypoints_reached == 0


def test_tilt_past_the_limit_diverges_before_the_controller_sees_the_state():
    judge = FlightJudge(ROUTE, 2, RunConfig(max_tilt_rad=math.radians(60.0)))
    tilted = _state(1.0, q=euler_to_quat(math.radians(45.0), math.radians(45.0), 0.0))  # cos = 0.5
    assert not judge.on_state(_state(0.0)) and not judge.on_step(_state(0.0), HOVER_N, Info(1))
    assert judge.on_state(tilted)
    assert judge.status is RunStatus.DIVERGED and judge.reason == "tilt passed 60 deg at t = 1.00 s"
    assert len(judge.trace.time_s) == 1  # the diverged state was never a control step


def test_omni_diverges_on_speed_not_on_attitude():
    judge = FlightJudge(ROUTE, 2, RunConfig(max_speed_mps=5.0), omni=True)
    upside_down = _state(0.0, q=(0.0, 1.0, 0.0, 0.0))
    assert not judge.on_state(upside_down)
    assert judge.on_state(_state(0.1, vn=6.0))
    assert judge.reason == "the speed passed 5 m/s at t = 0.10 s"


def test_time_limit_counts_from_the_missions_first_state():
    judge = FlightJudge(ROUTE, 2, RunConfig(max_time_s=10.0), start_time_s=3.0)
    assert not judge.on_state(_state(12.9))
    assert judge.on_state(_state(13.0))
    assert judge.status is RunStatus.TIMEOUT
    assert judge.reason == "the mission did not end within 10 s of sim time"


def test_default_time_limit_is_60_s_plus_4_s_per_metre_of_route():
    length = math.hypot(10.0, 5.0) + 10.0
    assert FlightJudge(ROUTE, 2, RunConfig()).max_time_s == pytest.approx(60.0 + 4.0 * length)
    # Timed (omni): the schedule plus a second, and never stuck.
    timed = FlightJudge(ROUTE, 2, RunConfig(), omni=True, timed_s=10.0)
    assert timed.max_time_s == 21.0 and timed.stuck_after_s == math.inf


def test_progress_is_reported_once_per_simulated_second():
    calls = []
    judge = FlightJudge(ROUTE, 2, RunConfig(), progress=lambda t, reached, total: calls.append((t, reached, total)))
    _fly(judge, [_state(0.25 * k) for k in range(13)], [Info(1)] * 6 + [Info(2)] * 7)
    assert calls == [(1.0, 0, 2), (2.0, 1, 2), (3.0, 1, 2)]
