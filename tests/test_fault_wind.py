"""The omni rotor-failure detector's wind estimate (hexlink.control.fault_detection, step 2).

At 26 m/s (the omni's long steps at full thrust) a 5 m/s wind with moderate Dryden gusts
moves the body drag by ``K (2 V w + w^2)``, beyond the unseen-wind allowance: the detector
took it for a lost rotor (15 of 180 sweep runs landed after a false alarm). The detector now
learns the horizontal wind from the residual force through the drag model, and holds it
while a rotor is suspected. These tests: the estimate converges to a known wind; it is held
while a loss is being accumulated (a real loss is not explained away as wind); whole fast
flights in moderate turbulence raise no alarm where the still-air detector did; a rotor
stopped at speed in that turbulence is still found as fast as in still air.
"""

from __future__ import annotations

import math

import fault_harness as harness
import pytest

from hexlink.airframe import OmniHexParams
from hexlink.control.fault_detection import DetectorSettings, FaultDetector
from hexlink.control.omni_allocation import gamma_frd_inverse
from hexlink.state import VehicleState
from sim.turbulence import dryden
from sim.wind import Wind

PERIOD = harness.CONTROL_PERIOD_S
MODEL = OmniHexParams()


# --- synthetic steady flight: the estimate converges, and holds under a suspected loss ------------

def _rotate(q, v, inverse=False):
    """``R v`` (or ``R' v``) for the body-to-NED quaternion q."""
    w, x, y, z = q
    if inverse:
        x, y, z = -x, -y, -z
    tx, ty, tz = 2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz), v[2] + w * tz + (x * ty - y * tx))


def _quaternion(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2),
                              math.cos(yaw / 2), math.sin(yaw / 2))
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def _steady_thrusts(velocity, wind, q, p=MODEL):
    """The six thrusts (N) that hold ``velocity`` (NED) at attitude q in ``wind`` (NED): the
    weight and the body drag at the airspeed ``R' (v - w)`` (sim.omni_hex.body_drag)."""
    u = _rotate(q, tuple(v - w for v, w in zip(velocity, wind)), inverse=True)
    speed = math.sqrt(sum(c * c for c in u))
    half_rho = 0.5 * p.air_density_kgpm3
    drag = (half_rho * p.force_coeff_x * p.area_x_m2 * speed * u[0], half_rho * p.force_coeff_y * p.area_y_m2 * speed * u[1],
            half_rho * p.force_coeff_z * p.area_z_m2 * speed * u[2])
    weight = _rotate(q, (0.0, 0.0, p.mass_kg * p.gravity_mps2), inverse=True)
    force = tuple(-g - d for g, d in zip(weight, drag))  # the rotors hold the weight and the drag
    inverse = gamma_frd_inverse(p.arm_m, p.torque_coeff / p.thrust_coeff)
    wrench = (*force, 0.0, 0.0, 0.0)
    return tuple(sum(row[j] * wrench[j] for j in range(6)) for row in inverse)


def _fly_steady(detector, velocity, wind, q, seconds, memory=None, extra=(0.0,) * 6, start_s=0.0):
    """Steps of a vehicle that holds ``velocity`` at attitude q in ``wind``; ``extra`` is
    commanded on top of the thrusts that hold it (thrust the rotors do not give)."""
    thrusts = [t + e for t, e in zip(_steady_thrusts(velocity, wind, q), extra)]
    memory = memory if memory is not None else detector.initial_memory()
    fault = None
    history = []
    for k in range(round(seconds / PERIOD)):
        t = start_s + k * PERIOD
        state = VehicleState(t, tuple(v * t for v in velocity), tuple(velocity), q, (0.0, 0.0, 0.0))
        memory, fault = detector.step(state, thrusts, memory, True)
        history.append(memory)
        if fault is not None:
            break
    return memory, fault, history


CASES = [
    # velocity (NED m/s), wind (NED m/s), attitude (roll, pitch, yaw deg)
    ((0.0, 0.0, 0.0), (0.0, 5.0, 0.0), (0.0, 0.0, 0.0)),  # hover in the sweep's wind
    ((26.0, 0.0, 0.0), (0.0, 5.0, 0.0), (0.0, 0.0, 0.0)),  # the long step's cruise, crosswind
    ((-20.0, 10.0, -2.0), (4.0, -3.0, 0.0), (20.0, -10.0, 35.0)),  # tilted, climbing, another wind
    ((18.0, 0.0, 0.0), (12.0, 0.0, 0.0), (0.0, 0.0, 90.0)),  # a tail wind nearly as fast
]


@pytest.mark.parametrize(("velocity", "wind", "attitude"), CASES)
def test_the_wind_estimate_converges_to_a_constant_wind(velocity, wind, attitude):
    q = _quaternion(*(math.radians(a) for a in attitude))
    detector = FaultDetector(MODEL, PERIOD, 0.0)
    tc = detector.settings.wind_time_constant_s
    memory, fault, history = _fly_steady(detector, velocity, wind, q, 20.0 * tc)
    assert fault is None and memory.peak_statistic == 0.0
    estimate = memory.wind_ned_mps
    assert math.dist(estimate, wind) < 1e-3, estimate
    # A first-order observer: within 5 time constants most of the way there (at least 90 %;
    # the Newton step on a quadratic drag is exact only in the limit).
    five = history[round(5.0 * tc / PERIOD)].wind_ned_mps
    assert math.dist(five, wind) <= 0.1 * math.dist((0.0, 0.0, 0.0), wind)


def test_a_vertical_residual_is_not_learnt_as_wind():
    """A plant 10 % heavier than the model hovering: the residual is vertical; the estimate
    (horizontal, as PX4's and ArduPilot's drag fusion) does not turn it into a wind that fast
    flight would multiply by the airspeed."""
    detector = FaultDetector(MODEL, PERIOD, 0.0)
    q = (1.0, 0.0, 0.0, 0.0)
    heavy = _steady_thrusts((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), q, p=harness._scaled(MODEL, 1.1, 1.0))
    light = _steady_thrusts((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), q)
    extra = tuple(h - lt for h, lt in zip(heavy, light))
    memory, _, _ = _fly_steady(detector, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), q, 5.0, extra=extra)
    assert math.dist(memory.wind_ned_mps, (0.0, 0.0, 0.0)) < 1e-9


def test_the_estimate_is_held_while_a_loss_is_suspected():
    """Learnt at cruise, then rotor 3 gives a quarter of what it is asked for: the loss is
    found, and the wind it is found in is still the wind (the estimate held as soon as the
    rotor's evidence rose, so the loss was not explained away as drag)."""
    velocity, wind, q = (15.0, 0.0, 0.0), (0.0, 5.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    detector = FaultDetector(MODEL, PERIOD, 0.0)
    memory, _, _ = _fly_steady(detector, velocity, wind, q, 10.0)
    learnt = memory.wind_ned_mps
    base = _steady_thrusts(velocity, wind, q)
    assert base[2] > 1.0, "rotor 3 carries the drag in this cruise"
    extra = tuple(3.0 * base[i] if i == 2 else 0.0 for i in range(6))  # asked for 4 times as much
    memory, fault, history = _fly_steady(detector, velocity, wind, q, 1.0, memory, extra, start_s=10.0)
    assert fault is not None and fault.rotor == 3 and abs(fault.effectiveness - 0.25) < 0.05
    assert len(history) * PERIOD <= 0.05
    assert math.dist(memory.wind_ned_mps, learnt) < 0.05, (memory.wind_ned_mps, learnt)


def test_no_estimate_without_a_time_constant():
    detector = FaultDetector(MODEL, PERIOD, 0.0, DetectorSettings(wind_time_constant_s=0.0))
    memory, _, _ = _fly_steady(detector, (0.0, 0.0, 0.0), (0.0, 5.0, 0.0), (1.0, 0.0, 0.0, 0.0), 2.0)
    assert memory.wind_ned_mps == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("options", [{"wind_time_constant_s": -1.0}, {"wind_time_constant_s": math.nan},
                                     {"wind_limit_mps": -0.1}, {"wind_limit_mps": math.inf},
                                     {"wind_moment_gate_n": -0.01}, {"wind_moment_gate_n": math.nan}])
def test_bad_wind_settings_are_one_sentence(options):
    with pytest.raises(ValueError, match="must be"):
        DetectorSettings(**options)


# --- whole flights in moderate turbulence --------------------------------------------------------

def _turbulent(seed: int) -> Wind:
    """The sweep's wind_turbulence condition: 5 m/s from the north... towards the east, with
    moderate Dryden turbulence (sim/sweep_conditions.py)."""
    return Wind((0.0, 5.0, 0.0), turbulence=dryden("moderate", (0.0, 5.0, 0.0), seed=seed))


def _fast_flight(mission: str, controller: str, seed: int, settings: DetectorSettings) -> harness.Setup:
    """An omni flight flown on arrival (not the paper's timed schedule): the long legs at
    full thrust, about 26 m/s; the detector has the controllers' settings (the unseen-wind
    allowance included)."""
    return harness.omni_setup(mission, controller=controller, timed_s=None, wind=_turbulent(seed), settings=settings)


# Turbulence seeds of the sweep's east_north row (hexsim sweep ... --axis replicate=0..4):
# the still-air detector raised a false alarm on two of the five with some controller.
EAST_NORTH_SEEDS = (3581529335, 1167230608, 382705697, 661887544, 351736178)


@pytest.mark.parametrize("controller", ["lyapunov-di", "geometric"])
def test_no_false_alarm_in_fast_flights_in_moderate_turbulence(controller):
    peaks = {}
    for seed in EAST_NORTH_SEEDS[2:]:
        outcome, _ = harness.Flight(_fast_flight("east_north.plan", controller, seed, DetectorSettings())).run()
        assert outcome.completed, f"seed {seed}: the flight did not complete"
        assert outcome.fault is None, f"seed {seed}: false alarm {outcome.fault}"
        # Margin: the CUSUM never rose past half its threshold.
        assert outcome.peak_statistic < 0.5, f"seed {seed}: peak statistic {outcome.peak_statistic}"
        peaks[seed] = outcome.peak_statistic
    # The same flights with the air taken as still (the estimate off): at least one alarm,
    # so these flights do test the wind estimate.
    alarms = 0
    for seed in EAST_NORTH_SEEDS[2:]:
        setup = _fast_flight("east_north.plan", controller, seed, DetectorSettings(wind_time_constant_s=0.0))
        outcome, _ = harness.Flight(setup).run()
        alarms += outcome.fault is not None
    assert alarms >= 1, peaks


@pytest.mark.slow
@pytest.mark.parametrize("mission", ["east_north.plan", "heading_wrap.plan", "climb_descent.plan"])
@pytest.mark.parametrize("controller", ["lyapunov", "lyapunov-di", "geometric"])
def test_no_false_alarm_in_fast_flights_in_moderate_turbulence_every_seed(mission, controller):
    for seed in range(5):
        outcome, _ = harness.Flight(_fast_flight(mission, controller, seed, DetectorSettings())).run()
        assert outcome.fault is None, f"{mission} {controller} seed {seed}: false alarm {outcome.fault}"
        assert outcome.peak_statistic < 0.5, f"{mission} {controller} seed {seed}: {outcome.peak_statistic}"


def _fast(state: VehicleState) -> bool:
    return state.time_s > 2.0 and math.sqrt(sum(v * v for v in state.velocity_ned_mps)) > 20.0


@pytest.mark.parametrize("seed", EAST_NORTH_SEEDS[3:])
def test_a_rotor_stopped_at_speed_in_turbulence_is_found_as_in_still_air(seed):
    """Each rotor stopped as the vehicle passes 20 m/s on east_north's first long leg, in the
    turbulence and in still air. Every loaded rotor (1 N or more commanded) is found, the
    right one, within 40 ms (its thrust decays through the 25 ms lag, and the CUSUM then
    needs about 20 ms at a loss of 0.5 over its drift), and no more than 8 ms (two control
    periods) after the same stop in still air: the wind estimate costs no detection time."""
    windy = harness.failure_matrix(_fast_flight("east_north.plan", "lyapunov-di", seed, DetectorSettings()),
                                   {"fast": _fast}, effectiveness=(0.0,), horizon_s=0.3)
    calm = harness.failure_matrix(harness.omni_setup("east_north.plan", controller="lyapunov-di", timed_s=None,
                                                     settings=DetectorSettings()),
                                  {"fast": _fast}, effectiveness=(0.0,), horizon_s=0.3)
    loaded = 0
    for key, outcome in windy.items():
        _, rotor, _ = key
        assert outcome.fault is None or outcome.fault.rotor == rotor, (rotor, outcome.fault)
        if abs(outcome.failed_rotor_thrust_n) < 1.0:
            continue
        loaded += 1
        assert outcome.fault is not None, f"rotor {rotor} ({outcome.failed_rotor_thrust_n:.2f} N): not found"
        assert outcome.delay_s <= 0.04, f"rotor {rotor}: {outcome.delay_s} s"
        still = calm[key]
        assert still.fault is not None and outcome.delay_s <= still.delay_s + 2.0 * PERIOD + 1e-9, (
            rotor, outcome.delay_s, still.delay_s)
    assert loaded >= 2
