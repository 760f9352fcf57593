"""Whole flights of the planar hexrotor: the paper's five tests and missions nobody tuned on.

Claims checked (issue "flight core"): every mission completes with both controllers and the
thrusts stay within 0..25 N; ``lelkov`` keeps the paper's 1.5 m bound; ``path`` stays within
0.10 m on the paper's tests (test 5: all ten noise seeds) and 0.15 m on our own missions, at
no more than 1.15x ``lelkov``'s flight time.
"""

from functools import cache
from pathlib import Path

import pytest

from hexlink.mission.files import load_mission
from hexlink.navigation import mission_to_waypoints
from sim.closed_loop import RunConfig, RunStatus, fly_planar

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
PAPER = [f"seed000_test{n}.plan" for n in range(1, 6)]
OURS = ["climb_descent.plan", "sharp_corners.plan", "heading_wrap.plan", "south_west.plan", "east_north.plan"]
# Ten seeded runs, as the paper's test 5; three in every run, the other seven behind `slow`
# (the README's test 5 figures come from all ten).
NOISE_SEEDS = [*range(3), *(pytest.param(seed, marks=pytest.mark.slow) for seed in range(3, 10))]


@cache
def flight(mission: str, controller: str, noise_seed: int | None = None):
    waypoints = mission_to_waypoints(load_mission(MISSIONS / mission), attitude_items=False)
    return fly_planar(waypoints, controller, config=RunConfig(noise_seed=noise_seed))


def check_completed(result):
    assert result.status is RunStatus.COMPLETED, result.reason
    assert result.waypoints_reached == result.waypoints_total
    assert 0.0 <= result.thrust_min_n and result.thrust_max_n <= 25.0


@pytest.mark.parametrize("mission", PAPER)
def test_lelkov_flies_the_papers_tests_within_its_bound(mission):
    result = flight(mission, "lelkov")
    check_completed(result)
    assert result.offset.max <= 1.5


@pytest.mark.parametrize("mission", OURS)
def test_lelkov_completes_untuned_missions(mission):
    # The paper's method makes no promise off its own tests (climb_descent: about 1.8 m).
    check_completed(flight(mission, "lelkov"))


@pytest.mark.parametrize("mission", PAPER)
def test_path_flies_the_papers_tests_within_a_tenth_and_in_time(mission):
    result, reference = flight(mission, "path"), flight(mission, "lelkov")
    check_completed(result)
    assert result.offset.max <= 0.10
    assert result.flight_time_s <= 1.15 * reference.flight_time_s


@pytest.mark.parametrize("mission", OURS)
def test_path_flies_untuned_missions(mission):
    result, reference = flight(mission, "path"), flight(mission, "lelkov")
    check_completed(result)
    assert result.offset.max <= 0.15
    assert result.flight_time_s <= 1.15 * reference.flight_time_s


@pytest.mark.parametrize("seed", NOISE_SEEDS)
def test_test5_with_noise_every_seed(seed):
    """Test 5 adds the paper's noise to the trajectory loop's outputs, ten seeded runs."""
    path, lelkov = flight(PAPER[4], "path", seed), flight(PAPER[4], "lelkov", seed)
    check_completed(path)
    check_completed(lelkov)
    assert path.offset.max <= 0.10
    assert lelkov.offset.max <= 1.5
    assert path.flight_time_s <= 1.15 * lelkov.flight_time_s


def test_noise_is_reproducible_from_its_seed_and_differs_between_seeds():
    a = flight(PAPER[4], "lelkov", 3)
    b = fly_planar(mission_to_waypoints(load_mission(MISSIONS / PAPER[4])), "lelkov", config=RunConfig(noise_seed=3))
    assert a.offset == b.offset and a.flight_time_s == b.flight_time_s
    assert flight(PAPER[4], "lelkov", 4).offset != a.offset
    assert flight(PAPER[4], "lelkov").offset != a.offset  # noise changes the flight


def test_test4_lands_on_the_ground_at_the_end():
    result = flight(PAPER[3], "path")
    final = result.trace.position_ned_m[-1]
    assert final[2] == pytest.approx(0.0, abs=0.5)  # reached the last waypoint, on the ground
