"""A closed loop with rotor lag and one failing rotor, for the fault detector's tests.

The real plants (``sim.planar_hex``, ``sim.omni_hex``) and the real controllers
(``hexlink.control.planar``, ``hexlink.control.omni``), driven here rather than through
``sim.closed_loop`` because the plants of this branch have neither rotor dynamics nor
failures. The harness adds both on the plant's side of the loop, at the physics rate:

* rotor lag: each rotor's *speed* follows the speed of its commanded thrust through a
  first-order lag (the held command integrated exactly over each 1 ms physics step; thrust
  ``k_f w |w|`` held over the step), so the detector, which runs its own lag at the control
  rate, never has the plant's exact numbers;
* failure: from time T on, rotor I gives E times the thrust its speed makes, before the
  plant step (the plant then clamps as it always does).

The detector sees what the companion sees: the ``VehicleState`` of each control period, the
thrusts the controller commanded on it, and the land detector's verdict
(``hexlink.vehicle.land_detector``, as the vehicle runs it). A flight can be branched at
marks (:meth:`Flight.run` ``marks``), so the failures of a table share the flight up to
their onset.

``python tests/fault_harness.py`` prints the detection-delay tables and the false-alarm
margins (README material); ``--quick`` only the delay tables.
"""

from __future__ import annotations

import copy
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

if __name__ == "__main__":  # run as a script: the checkout first
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hexlink.airframe import OmniHexParams, PlanarHexParams
from hexlink.control.fault_detection import DetectorSettings, FaultDetector, FaultMemory, RotorFault
from hexlink.control.omni import OmniController
from hexlink.control.planar import PlanarController
from hexlink.control.route import build_route
from hexlink.flight_plan import Waypoint
from hexlink.mission.files import load_mission
from hexlink.navigation import flown_mission
from hexlink.params import Params
from hexlink.state import VehicleState
from hexlink.vehicle.land_detector import LandDetector
from sim import omni_hex, planar_hex
from sim.noise import CommandNoise
from sim.wind import CALM, Wind

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
PHYSICS_HZ = 1000
CONTROL_HZ = 250
RATIO = PHYSICS_HZ // CONTROL_HZ
DT = 1.0 / PHYSICS_HZ
CONTROL_PERIOD_S = 1.0 / CONTROL_HZ
PLANAR_TAU_S = 0.05  # the brief's rotor lags: a 6 kg hexrotor's rotors, a 0.5 kg omni's
OMNI_TAU_S = 0.02
WINDOW = 5  # control periods (20 ms) over which the apparent loss is averaged
UPSET_RAD = math.radians(30.0)

Mark = Callable[[VehicleState], bool]


@dataclass(frozen=True)
class Failure:
    """Rotor ``rotor`` (1..6) gives ``effectiveness`` of its thrust from ``time_s`` on."""

    rotor: int
    effectiveness: float
    time_s: float


@dataclass(frozen=True)
class Setup:
    """One airframe's flight: mission, controller, plant truth, disturbances, lags."""

    omni: bool
    waypoints: tuple[Waypoint, ...]
    controller: str
    model: PlanarHexParams | OmniHexParams
    plant: PlanarHexParams | OmniHexParams
    wind: Wind = CALM
    noise_seed: int | None = None
    plant_tau_s: float = 0.0
    detector_tau_s: float = 0.0
    timed_s: float | None = None
    # Still air, and a detector that knows it (no allowance for an unseen wind's drag): the
    # sensitivity the delay tables state. The controllers' detectors keep the allowance
    # (DetectorSettings.unknown_wind_mps), which hides an omni rotor's loss below it.
    settings: DetectorSettings = field(default_factory=lambda: DetectorSettings(unknown_wind_mps=0.0))


@dataclass
class Snapshot:
    """Everything a flight needs to go on from control step ``step``."""

    step: int
    x: list[float]
    speeds: list[float]
    controller_memory: object
    detector_memory: FaultMemory
    land: LandDetector
    noise: object = None


@dataclass
class Outcome:
    """What a run showed."""

    fault: RotorFault | None
    peak_statistic: float
    end_time_s: float
    completed: bool
    diverged: bool
    failure: Failure | None = None
    upset_s: float | None = None  # first time the attitude is 30 deg off the fault-free flight's
    failed_rotor_thrust_n: float = 0.0  # what the failed rotor was commanded at the onset
    detector_us: float = 0.0  # mean cost of one detector step, microseconds (if timed)
    # The largest mean over WINDOW periods (before a failure) of any rotor's apparent loss
    # less the drift it must exceed (below 0: no evidence gathers).
    max_excess: float = -math.inf
    max_excess_at: tuple[int, float] = (0, 0.0)  # rotor, time
    detector_trace: list[tuple[float, FaultMemory]] = field(default_factory=list)
    attitudes: list[tuple[float, float, float, float]] = field(default_factory=list)

    @property
    def delay_s(self) -> float | None:
        if self.fault is None or self.failure is None:
            return None
        return self.fault.time_s - self.failure.time_s


def planar_setup(mission: str = "seed000_test2.plan", *, hold_at: int | None = None, hold_s: float = 0.0,
                 controller: str = "path", plant_tau_s: float = PLANAR_TAU_S, detector_tau_s: float | None = None,
                 mass_scale: float = 1.0, inertia_scale: float = 1.0, **options) -> Setup:
    """A planar flight; the detector believes the plant's lag unless ``detector_tau_s``."""
    waypoints = list(flown_mission(load_mission(MISSIONS / mission), Params(airframe_kind="planar-hex").nav_settings(),
                                   attitude_items=False))
    if hold_at is not None:
        waypoints[hold_at] = replace(waypoints[hold_at], hold_s=hold_s)
    model = PlanarHexParams()
    return Setup(False, tuple(waypoints), controller, model, _scaled(model, mass_scale, inertia_scale),
                 plant_tau_s=plant_tau_s, detector_tau_s=plant_tau_s if detector_tau_s is None else detector_tau_s,
                 **options)


def omni_setup(mission: str = "seed001_mission.plan", *, controller: str = "lyapunov", timed_s: float | None = 10.0,
               plant_tau_s: float = OMNI_TAU_S, detector_tau_s: float | None = None, mass_scale: float = 1.0,
               inertia_scale: float = 1.0, **options) -> Setup:
    """An omni flight (the paper's timed schedule by default)."""
    waypoints = flown_mission(load_mission(MISSIONS / mission), Params(airframe_kind="omni-hex").nav_settings(),
                              attitude_items=True)
    model = OmniHexParams()
    return Setup(True, tuple(waypoints), controller, model, _scaled(model, mass_scale, inertia_scale),
                 plant_tau_s=plant_tau_s, detector_tau_s=plant_tau_s if detector_tau_s is None else detector_tau_s,
                 timed_s=timed_s, **options)


def _scaled(model, mass_scale: float, inertia_scale: float):
    return replace(model, mass_kg=model.mass_kg * mass_scale,
                   inertia_x_kgm2=model.inertia_x_kgm2 * inertia_scale,
                   inertia_y_kgm2=model.inertia_y_kgm2 * inertia_scale,
                   inertia_z_kgm2=model.inertia_z_kgm2 * inertia_scale)


class Flight:
    """One setup's closed loop; :meth:`run` flies from a snapshot (or from the start)."""

    def __init__(self, setup: Setup):
        # The detector alone: the controllers fly without their own (fault-tolerant control
        # would catch the vehicle, and the time it has without it is one of the figures).
        self.setup = s = setup
        self.detector = FaultDetector(s.model, CONTROL_PERIOD_S, s.detector_tau_s, s.settings)
        if s.omni:
            self.controller = OmniController.from_waypoints(s.controller, s.model, s.waypoints,
                                                            control_period_s=CONTROL_PERIOD_S, timed_s=s.timed_s,
                                                            detect_failures=False)
            self.x0 = omni_hex.initial_state()
            self.kf = s.plant.thrust_coeff
        else:
            self.plant_config = planar_hex.PlanarPlantConfig(s.plant, s.wind)
            self.x0 = planar_hex.initial_state()
            origin = planar_hex.to_vehicle_state(0.0, self.x0).position_ned_m
            self.controller = PlanarController(s.controller, s.model, build_route(origin, s.waypoints),
                                               CONTROL_PERIOD_S, detect_failures=False)
            self.kf = s.plant.thrust_coeff_n_per_radps2
        self.lag = math.exp(-DT / s.plant_tau_s) if s.plant_tau_s > 0.0 else 0.0

    def state(self, t: float, x: Sequence[float]) -> VehicleState:
        return (omni_hex.to_vehicle_state if self.setup.omni else planar_hex.to_vehicle_state)(t, x)

    def start(self) -> Snapshot:
        state = self.state(0.0, self.x0)
        noise = CommandNoise.from_seed(self.setup.noise_seed) if self.setup.noise_seed is not None else None
        return Snapshot(0, list(self.x0), [0.0] * 6, self.controller.initial_memory(state),
                        self.detector.initial_memory(), LandDetector(), noise)

    def run(self, snapshot: Snapshot | None = None, *, failure: Failure | None = None, until_s: float = 400.0,
            marks: dict[str, Mark] | None = None, time_detector: bool = False,
            trace: bool = False, reference: Sequence[Sequence[float]] | None = None
            ) -> tuple[Outcome, dict[str, Snapshot]]:
        """Fly until the mission ends, the vehicle diverges (planar: tilt past 85 deg; omni:
        50 m/s or 50 rad/s, the flight judge's limits) or ``until_s``. Returns the outcome and
        a snapshot at the first state at which each mark held. ``reference``: the attitude
        of each control step of the same flight without the failure, from the snapshot on
        (the upset is measured against it); a trace run records it (``attitudes``)."""
        s = self.setup
        snap = snapshot or self.start()
        if snap.noise is not None and snap.step:
            raise ValueError("a run with command noise cannot go on from a snapshot")
        x, speeds = list(snap.x), list(snap.speeds)
        memory, dmemory = snap.controller_memory, snap.detector_memory
        land = _copy_land(snap.land)
        noise = snap.noise
        step = snap.step
        pending = dict(marks or {})
        taken: dict[str, Snapshot] = {}
        fault: RotorFault | None = None
        completed = diverged = False
        upset = None
        attitudes: list[tuple[float, float, float, float]] = []
        failed_thrust = 0.0
        detector_time = 0.0
        calls = 0
        window: list[tuple[tuple[float, ...], tuple[float, ...]]] = []
        apparent, apparent_at = -math.inf, (0, 0.0)
        states: list[tuple[float, FaultMemory]] = []
        while True:
            t = step * CONTROL_PERIOD_S
            state = self.state(t, x)
            for label, mark in list(pending.items()):
                if mark(state):
                    taken[label] = Snapshot(step, list(x), list(speeds), memory, dmemory, _copy_land(land))
                    del pending[label]
            if not all(math.isfinite(v) for v in x) or (not s.omni and _tilt(state.quaternion) > math.radians(85.0)):
                diverged = True
                break
            if s.omni and (math.sqrt(sum(v * v for v in state.velocity_ned_mps)) > 50.0
                           or max(abs(w) for w in state.body_rates_radps) > 50.0):
                diverged = True
                break
            failed = failure is not None and t >= failure.time_s - 1e-9
            k = step - snap.step
            if failed and upset is None and reference is not None and k < len(reference) \
                    and _angle(reference[k], state.quaternion) > UPSET_RAD:
                upset = t
            attitudes.append(state.quaternion)
            disturbance = noise.sample() if noise is not None else None
            thrusts, memory, info = self.controller.step(state, memory, disturbance)
            if failed and failure is not None and failed_thrust == 0.0:
                failed_thrust = thrusts[failure.rotor - 1]
            land.update(state, True, t)
            if time_detector:
                t0 = time.perf_counter()
                dmemory, found = self.detector.step(state, thrusts, dmemory, not land.on_ground)
                detector_time += time.perf_counter() - t0
                calls += 1
            else:
                dmemory, found = self.detector.step(state, thrusts, dmemory, not land.on_ground)
            if trace:
                states.append((t, dmemory))
            if not failed:
                apparent, apparent_at = _apparent_loss(window, dmemory, t, apparent, apparent_at)
            if found is not None and fault is None:
                fault = found
            if info.done:
                completed = True
                break
            if t >= until_s - 1e-9:
                break
            x = self._plant(t, x, thrusts, speeds, failure)
            step += 1
        outcome = Outcome(fault, dmemory.peak_statistic, step * CONTROL_PERIOD_S, completed, diverged, failure,
                          upset, failed_thrust, 1e6 * detector_time / calls if calls else 0.0,
                          apparent, apparent_at, states, attitudes)
        return outcome, taken

    def _plant(self, t: float, x: list[float], command: Sequence[float], speeds: list[float],
               failure: Failure | None) -> list[float]:
        """RATIO physics steps: rotor speeds lag their commands, rotor I loses thrust."""
        s = self.setup
        kf, lag = self.kf, self.lag
        limited = (omni_hex.clamp_thrusts(command, s.plant) if s.omni else
                   [min(max(f, s.plant.thrust_min_n), s.plant.thrust_max_n) for f in command])
        target = [math.copysign(math.sqrt(abs(f) / kf), f) for f in limited]
        for k in range(RATIO):
            tk = t + k * DT
            for i in range(6):
                speeds[i] = target[i] + (speeds[i] - target[i]) * lag
            thrusts = [kf * w * abs(w) for w in speeds]
            if failure is not None and tk >= failure.time_s - 1e-9:
                thrusts[failure.rotor - 1] *= failure.effectiveness
            if s.omni:
                x = omni_hex.step(tk, x, omni_hex.clamp_thrusts(thrusts, s.plant), omni_hex.OmniPlantConfig(s.plant, s.wind), DT)
            else:
                x = planar_hex.step_held(tk, x, thrusts, self.plant_config, DT, 1)
        return x


def _apparent_loss(window, memory: FaultMemory, t: float, best: float, best_at: tuple[int, float]):
    """Slide the WINDOW-period means of each rotor's apparent loss less its drift on by one
    period; keep the largest (below 0: the CUSUM never grows)."""
    # A drift of 0 marks a period that was not compared (on the ground, a gap).
    window.append(tuple(f - d if d > 0.0 else math.nan for f, d in zip(memory.loss_fraction, memory.loss_drift)))
    if len(window) > WINDOW:
        window.pop(0)
    if len(window) == WINDOW:
        for i in range(6):
            excess = sum(w[i] for w in window) / WINDOW
            if excess > best:  # False for NaN
                best, best_at = excess, (i + 1, t)
    return best, best_at


def _copy_land(land: LandDetector) -> LandDetector:
    return copy.copy(land)


def _angle(a: Sequence[float], b: Sequence[float]) -> float:
    """Rotation angle (rad) between two attitudes."""
    dot = abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
    return 2.0 * math.acos(min(1.0, dot))


def _tilt(q: Sequence[float]) -> float:
    """Angle (rad) between the body z axis and down."""
    x, y = q[1], q[2]
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))


# --- the delay tables ------------------------------------------------------------------------

def at_time(t_s: float) -> Mark:
    return lambda state: state.time_s >= t_s - 1e-9


# Where the failures of the tables start. Planar: seed 000's test 2 with a 10 s hold at its
# first waypoint (30 m up; the vehicle is still there from 14 s) for hover, the middle of its
# 100 m leg north for mid-leg. Omni: seed 001's mission timed at 10 s, in w3's tilted hold
# (roll 74 deg, pitch -26 deg: every rotor carries load) for hover, half way through w4's
# 10 m move along x for mid-leg; and level hover in w1, where rotors 3-6 carry nothing.
PLANAR_MARKS: dict[str, Mark] = {"hover": at_time(16.0), "mid-leg": lambda state: state.position_ned_m[0] >= 50.0}
OMNI_MARKS: dict[str, Mark] = {"hover": at_time(28.0), "mid-leg": at_time(32.0)}
OMNI_LEVEL_MARKS: dict[str, Mark] = {"level hover": at_time(8.0)}


def planar_table_setup(**options) -> Setup:
    return planar_setup(hold_at=1, hold_s=10.0, **options)


def failure_matrix(setup: Setup, marks: dict[str, Mark], effectiveness: Sequence[float] = (0.0, 0.5),
                   horizon_s: float = 1.0, rotors: Sequence[int] = range(1, 7)
                   ) -> dict[tuple[str, int, float], Outcome]:
    """Each rotor failing at each mark with each effectiveness, branched from one flight and
    flown ``horizon_s`` on (without fault-tolerant control: how long the vehicle has)."""
    flight = Flight(setup)
    _, snaps = flight.run(marks=marks, until_s=300.0)
    results: dict[tuple[str, int, float], Outcome] = {}
    for phase in marks:
        snap = snaps[phase]
        onset = snap.step * CONTROL_PERIOD_S
        unfailed, _ = flight.run(snap, until_s=onset + horizon_s)
        for rotor in rotors:
            for e in effectiveness:
                outcome, _ = flight.run(snap, failure=Failure(rotor, e, onset), until_s=onset + horizon_s,
                                        reference=unfailed.attitudes)
                results[(phase, rotor, e)] = outcome
    return results


def format_matrix(title: str, results: dict[tuple[str, int, float], Outcome]) -> list[str]:
    lines = [f"### {title}", "",
             "| phase | E | " + " | ".join(f"rotor {i}" for i in range(1, 7)) + " |",
             "|---|---|" + "---|" * 6]
    phases = list(dict.fromkeys(k[0] for k in results))
    for phase in phases:
        for e in sorted({k[2] for k in results if k[0] == phase}):
            cells = []
            for rotor in range(1, 7):
                o = results.get((phase, rotor, e))
                if o is None:
                    cells.append("")
                    continue
                load = f" ({o.failed_rotor_thrust_n:.2f} N)" if abs(o.failed_rotor_thrust_n) < 0.5 else ""
                upset = (f"; 30 deg upset at {1e3 * (o.upset_s - o.failure.time_s):.0f} ms"
                         if o.upset_s is not None and o.failure is not None else "")
                if o.fault is None:
                    cells.append(f"not detected{load}{upset}")
                    continue
                wrong = "" if o.fault.rotor == rotor else f" WRONG ROTOR {o.fault.rotor}"
                assert o.delay_s is not None
                cells.append(f"{1e3 * o.delay_s:.0f} ms, E {o.fault.effectiveness:.2f}{wrong}{load}{upset}")
            lines.append(f"| {phase} | {e:.1f} | " + " | ".join(cells) + " |")
    delays = [o.delay_s for o in results.values() if o.delay_s is not None]
    if delays:
        lines += ["", (f"delay: mean {1e3 * sum(delays) / len(delays):.0f} ms, max {1e3 * max(delays):.0f} ms "
                       f"({len(delays)} of {len(results)} failures detected)")]
    return lines


# --- the false-alarm flights -------------------------------------------------------------------

PLANAR_MISSIONS = ("seed000_test1.plan", "seed000_test2.plan", "seed000_test3.plan", "seed000_test4.plan",
                   "climb_descent.plan", "sharp_corners.plan", "heading_wrap.plan", "south_west.plan",
                   "east_north.plan")


def false_alarm_cases() -> dict[str, Callable[[], Setup]]:
    """Whole flights without a failure: every bundled mission with both controllers of each
    airframe, test 5's noise, wind and gusts, a plant 10 % heavier with 20 % more inertia (and
    lighter), the detector's rotor lag 50 % off, no lag at all, and combinations."""
    cases: dict[str, Callable[[], Setup]] = {}
    for mission in PLANAR_MISSIONS:
        for controller in ("path", "lelkov"):
            cases[f"planar {mission} {controller}"] = (
                lambda m=mission, c=controller: planar_setup(m, controller=c))
    for seed in range(5):
        for controller in ("path", "lelkov"):
            cases[f"planar test 5 noise seed {seed} {controller}"] = (
                lambda n=seed, c=controller: planar_setup("seed000_test5.plan", noise_seed=n, controller=c))
    cases["planar test 2 wind 0,8,0 gust 3,0,1 / 5 s"] = lambda: planar_setup(
        wind=Wind((0.0, 8.0, 0.0), (3.0, 0.0, 1.0), 5.0))
    cases["planar test 4 wind 5,0,0 gust 0,4,0.5 / 2 s"] = lambda: planar_setup(
        "seed000_test4.plan", wind=Wind((5.0, 0.0, 0.0), (0.0, 4.0, 0.5), 2.0))
    cases["planar test 2 mass x1.1 inertia x1.2"] = lambda: planar_setup(mass_scale=1.1, inertia_scale=1.2)
    cases["planar test 2 mass x0.9 inertia x0.8"] = lambda: planar_setup(mass_scale=0.9, inertia_scale=0.8)
    cases["planar test 1 lelkov mass x1.1 inertia x1.2"] = lambda: planar_setup(
        "seed000_test1.plan", controller="lelkov", mass_scale=1.1, inertia_scale=1.2)
    cases["planar test 2 detector tau x0.5"] = lambda: planar_setup(detector_tau_s=0.5 * PLANAR_TAU_S)
    cases["planar test 2 detector tau x1.5"] = lambda: planar_setup(detector_tau_s=1.5 * PLANAR_TAU_S)
    cases["planar sharp corners tau x0.5, mass/inertia, wind"] = lambda: planar_setup(
        "sharp_corners.plan", detector_tau_s=0.5 * PLANAR_TAU_S, mass_scale=1.1, inertia_scale=1.2,
        wind=Wind((0.0, 6.0, 0.0), (2.0, 2.0, 0.5), 3.0))
    cases["planar test 2 ideal rotors"] = lambda: planar_setup(plant_tau_s=0.0)
    for timed in (10.0, None):
        for controller in ("lyapunov", "lyapunov-di"):
            label = "timed 10 s" if timed else "arrival"
            cases[f"omni seed 001 {label} {controller}"] = (
                lambda t=timed, c=controller: omni_setup(controller=c, timed_s=t))
    for controller in ("lyapunov", "lyapunov-di"):
        cases[f"omni 168/179 deg steps {controller}"] = (
            lambda c=controller: omni_setup("omni_large_steps.plan", controller=c))
    cases["omni seed 001 mass x1.1 inertia x1.2"] = lambda: omni_setup(mass_scale=1.1, inertia_scale=1.2)
    cases["omni seed 001 mass x0.9 inertia x0.8"] = lambda: omni_setup(mass_scale=0.9, inertia_scale=0.8)
    cases["omni steps mass x1.1 inertia x1.2 tau x1.5"] = lambda: omni_setup(
        "omni_large_steps.plan", mass_scale=1.1, inertia_scale=1.2, detector_tau_s=1.5 * OMNI_TAU_S)
    cases["omni steps detector tau x0.5"] = lambda: omni_setup("omni_large_steps.plan", detector_tau_s=0.5 * OMNI_TAU_S)
    cases["omni seed 001 detector tau x0.5"] = lambda: omni_setup(detector_tau_s=0.5 * OMNI_TAU_S)
    cases["omni seed 001 ideal rotors"] = lambda: omni_setup(plant_tau_s=0.0)
    return cases


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    planar = planar_table_setup()
    lines = format_matrix(f"planar, seed 000 test 2, path, rotor lag {planar.plant_tau_s} s",
                          failure_matrix(planar, PLANAR_MARKS))
    omni = omni_setup()
    omni_results = failure_matrix(omni, OMNI_MARKS)
    omni_results.update(failure_matrix(omni, OMNI_LEVEL_MARKS, horizon_s=4.0))
    lines += [""] + format_matrix(f"omni, seed 001 mission timed 10 s, lyapunov, rotor lag {omni.plant_tau_s} s",
                                  omni_results)
    print("\n".join(lines), flush=True)
    if "--quick" in args:
        return 0
    print("\n### no failure: the largest 20 ms mean of a rotor's apparent loss less its drift, and the "
          "CUSUM's peak over its threshold\n")
    print("| flight | completed | largest excess (rotor, t) | peak statistic | detector step |")
    print("|---|---|---|---|---|")
    for name, make in false_alarm_cases().items():
        o, _ = Flight(make()).run(time_detector=True)
        rotor, t = o.max_excess_at
        where = f" (rotor {rotor}, {t:.2f} s)" if rotor else ""
        alarm = f" FALSE ALARM {o.fault}" if o.fault else ""
        print(f"| {name} | {o.completed} | {o.max_excess:.3f}{where} | {o.peak_statistic:.3f}{alarm} "
              f"| {o.detector_us:.0f} us |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
