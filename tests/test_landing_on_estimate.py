"""Landing on the navigation filter's estimate (issue 13, "every flight completes"):

* the ground band follows the filter's vertical uncertainty (2 sigma, at least 0.15 m), so
  an estimate that its own filter cannot tell from the ground is on the ground's height,
  and one well outside it is not;
* once maybe landed on a descent to a ground waypoint the rotors idle (PX4's position
  controller at ground contact), so a law that would drive the vehicle along the ground
  towards a waypoint it touched down short of cannot reset the stages for ever;
* in-process: an omni standing on the ground with its estimate 0.3 m up completes when its
  filter is unsure of its height to 0.2 m, and stays stuck when the filter claims 5 cm.
"""

from __future__ import annotations

import pytest

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.control.route import build_route
from hexlink.flight_plan import Waypoint
from hexlink.ground_contact import (
    BAND_TRIGGER_TIME_S,
    CONTACT_START,
    GROUND_BAND_M,
    GROUND_CONTACT,
    HEIGHT_SIGMAS,
    MAX_HORIZONTAL_SPEED_MPS,
    MAYBE_LANDED,
    STAGE_S,
    ContactMemory,
    Lift,
    contact_step,
    ground_band_m,
    touchdown_info,
    touchdown_step,
    touchdown_thrusts,
)
from hexlink.ground_contact import LANDED as STAGE_LANDED
from hexlink.state import VehicleState
from sim import closed_loop
from sim.closed_loop import RunConfig, fly_omni
from sim.onboard_navigation import EstimateErrors

DT = 0.004
STILL = (0.0, 0.0, 0.0)
AIRFRAME = PlanarHexParams()
HOVER_N = AIRFRAME.mass_kg * AIRFRAME.gravity_mps2
LEVEL = (1.0, 0.0, 0.0, 0.0)


def _rest(seconds, down_m, sigma_m, thrust_fraction=1.0):
    """The stages of a vehicle resting at hover thrust with its estimate ``down_m``."""
    memory, t = CONTACT_START, 0.0
    for _ in range(round(seconds / DT)):
        memory = contact_step(memory, t, thrust_fraction, down_m, STILL, STILL, sigma_m)
        t += DT
    return memory


# -- the band -------------------------------------------------------------------------------


def test_the_band_is_the_fixed_one_for_a_sure_filter_and_two_sigma_for_an_unsure_one():
    assert ground_band_m() == GROUND_BAND_M  # the truth
    assert ground_band_m(0.5 * GROUND_BAND_M / HEIGHT_SIGMAS) == GROUND_BAND_M
    for sigma in (0.1, 0.2, 0.35, 0.8):
        assert ground_band_m(sigma) == pytest.approx(max(GROUND_BAND_M, HEIGHT_SIGMAS * sigma))


@pytest.mark.parametrize("sigma", [0.1, 0.18, 0.26, 0.4])
def test_resting_within_the_filters_uncertainty_is_landed_and_outside_it_is_not(sigma):
    """At hover thrust (no pushing evidence) a still vehicle whose estimate is 1.5 sigma up
    lands on the resting evidence in BAND_TRIGGER_TIME_S; 2.5 sigma up (outside 2 sigma) it
    has no evidence at all, as 0.3 m up has none on the truth."""
    inside = _rest(BAND_TRIGGER_TIME_S + 0.1, -1.5 * sigma, sigma)
    assert inside.stage == STAGE_LANDED
    outside = _rest(2.0 * BAND_TRIGGER_TIME_S, -max(2.5 * sigma, 1.1 * GROUND_BAND_M), sigma)
    assert outside == CONTACT_START
    assert _rest(2.0 * BAND_TRIGGER_TIME_S, -0.3, 0.0) == CONTACT_START


# -- idling once maybe landed -----------------------------------------------------------------


ROUTE = build_route((0.0, 0.0, 0.0), [Waypoint((0.0, 0.0, -5.0)), Waypoint((30.0, 0.0, 0.0))])
HOVER = [HOVER_N / 6.0] * 6


@pytest.mark.parametrize("stage", [MAYBE_LANDED, STAGE_LANDED])
def test_the_rotors_idle_from_maybe_landed_on_only_on_the_descent_to_the_ground(stage):
    memory = ContactMemory(stage, 1.0)
    assert touchdown_thrusts(memory, ROUTE, 2, HOVER) == [0.0] * 6
    assert touchdown_thrusts(memory, ROUTE, 1, HOVER) == HOVER  # not the last, ground vertex
    aloft = build_route((0.0, 0.0, 0.0), [Waypoint((0.0, 0.0, -5.0)), Waypoint((30.0, 0.0, -2.0))])
    assert touchdown_thrusts(memory, aloft, 2, HOVER) == HOVER
    for earlier in (CONTACT_START, ContactMemory(GROUND_CONTACT, 1.0)):
        assert touchdown_thrusts(earlier, ROUTE, 2, HOVER) == HOVER


class _Info:
    """A controller's step info (target_index, done), as the laws' NamedTuples have it."""

    def __init__(self, target_index: int, done: bool = False) -> None:
        self.target_index, self.done = target_index, done

    def _replace(self, **fields):
        return _Info(fields.get("target_index", self.target_index), fields.get("done", self.done))


def _short_touchdown(seconds: float, idle: bool) -> float | None:
    """A vehicle down short of its ground waypoint, estimate in the band, whose law holds
    hover thrust and, once it has settled for a while, pulls it along the ground towards the
    waypoint faster than MAX_HORIZONTAL_SPEED_MPS whenever its rotors push (a vehicle with
    idle rotors stands). ``idle``: the rule (:func:`touchdown_info`, its thrusts applied);
    False: the stages judged on the law's thrusts, applied as they are (as before the rule).
    When it arrived, or None."""
    memory, t, since_still = CONTACT_START, 0.0, 0.0
    for _ in range(round(seconds / DT)):
        pushing = True
        if idle:
            pushing = touchdown_thrusts(memory, ROUTE, 2, HOVER) == HOVER
        # The law's pull grows as it sits: a hop after 1.2 s of standing still, as lelkov's.
        hopping = pushing and t - since_still > 1.2 + 2.0 * BAND_TRIGGER_TIME_S / 3.0
        speed = 1.1 * MAX_HORIZONTAL_SPEED_MPS if hopping else 0.0
        state = VehicleState(t, (26.0, 0.0, -0.05), (speed, 0.0, 0.0), LEVEL, STILL)
        if idle:
            memory, info, _ = touchdown_info(memory, ROUTE, _Info(2), state, HOVER, Lift(HOVER_N), 0.0)
            arrived = info.done
        else:
            memory, arrived = touchdown_step(memory, ROUTE, 2, state, HOVER, Lift(HOVER_N))
        if hopping and t - since_still > 1.2 + 2.0 * BAND_TRIGGER_TIME_S / 3.0 + 0.5:
            since_still = t  # the hop over, it stands again
        if arrived:
            return t
        t += DT
    return None


def test_a_law_that_would_drive_along_the_ground_no_longer_keeps_the_vehicle_from_landing():
    """Without idling, the hop resets the stages each time maybe landed is reached and the
    vehicle never lands; idled from maybe landed on, it stands, and the idle thrust (the
    pushing evidence) lands it a stage later."""
    assert _short_touchdown(40.0, idle=False) is None
    arrived = _short_touchdown(40.0, idle=True)
    maybe_at = 2.0 * BAND_TRIGGER_TIME_S / 3.0
    assert arrived is not None and maybe_at + STAGE_S - DT <= arrived <= maybe_at + STAGE_S + 4 * DT


# -- in-process: an omni standing on the ground, its estimate up ------------------------------


class _HighEstimate:
    """An estimate-mode run's navigation whose height is ``high_m`` too high (from 5 s on)
    and whose filter reports ``sigma_m`` of vertical 1-sigma: the truth otherwise."""

    def __init__(self, high_m: float, sigma_m: float) -> None:
        self.high_m, self.height_sigma_m = high_m, sigma_m
        self.errors = EstimateErrors()
        self.alignment_s = 0.0
        self.position_ned_m = (0.0, 0.0, 0.0)

    def estimate(self, plant, truth: VehicleState) -> VehicleState:
        p = truth.position_ned_m
        return truth._replace(position_ned_m=(p[0], p[1], p[2] - self.high_m * min(1.0, truth.time_s / 5.0)))

    def failure(self):
        return None


LEG = [Waypoint((0.0, 0.0, 0.0)), Waypoint((0.0, 0.0, -3.0)), Waypoint((30.0, 0.0, 0.0))]


@pytest.mark.parametrize("controller", ["lyapunov", "geometric"])
def test_an_omni_on_the_ground_believed_up_within_its_filters_uncertainty_lands(monkeypatch, controller):
    """0.3 m up with 0.2 m of vertical 1-sigma (inside 2 sigma): it stands lifting most of its
    weight (no pushing evidence) and lands on the resting evidence; with a filter that
    claims 5 cm the same standing vehicle is not taken as landed (the stuck rule ends it)."""
    config = RunConfig(state_source="estimate", stuck_after_s=15.0)
    monkeypatch.setattr(closed_loop, "_navigation", lambda config, plant: _HighEstimate(0.3, 0.2))
    run = fly_omni(LEG, controller, OmniHexParams(), config)
    assert run.status.value == "completed", run.reason
    assert run.end_plant_state[2] == pytest.approx(0.0, abs=0.01)  # down on the true ground
    monkeypatch.setattr(closed_loop, "_navigation", lambda config, plant: _HighEstimate(0.3, 0.05))
    sure = fly_omni(LEG, controller, OmniHexParams(), config)
    assert sure.status.value == "stuck", sure.reason
