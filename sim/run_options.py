"""What ``hexsim run`` flies, from its options: the one function the command and the sweep share.

:func:`add_arguments` declares the flight's options (mission, airframe, controller, gains,
model mismatch, noise, air, rotors); :func:`fly` checks them (one sentence each,
:class:`hexlink.errors.UserError`) and flies the mission in-process
(:mod:`sim.closed_loop`). ``hexsim run`` (:mod:`sim.run_command`) adds the output around it
(progress line, summary, ``--json``, ``--plot``); ``hexsim sweep`` and ``hexsim tune``
(:mod:`sim.sweep`) parse the same options from a command line (:func:`parse_argv`) and
fly them with :func:`fly`, so the ``hexsim run`` command a sweep row records flies that row
again, bit for bit.
"""

from __future__ import annotations

import argparse
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from hexlink import gains_file, sensor_options
from hexlink.airframe import Airframe, OmniHexParams, PlanarHexParams, load_airframe
from hexlink.controllers import check_controller, default_controller, omni_gains, planar_controller
from hexlink.errors import UserError
from hexlink.flight_plan import Waypoint
from hexlink.mission.feasibility import check_mission
from hexlink.mission.files import load_mission
from hexlink.mission.items import MissionError
from hexlink.navigation import flown_mission
from hexlink.params import Params
from sim import aero_options, rotor_options
from sim.closed_loop import RunConfig, RunResult, fly_omni, fly_planar

__all__ = ["PreparedRun", "add_arguments", "fly", "load_waypoints", "parse_argv", "prepare"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of one in-process flight (``hexsim run`` adds ``--json``, ``--max-time``
    and ``--plot``)."""
    parser.add_argument("mission", metavar="MISSION", help="mission file: QGroundControl .plan or QGC WPL 110")
    parser.add_argument("--airframe", default="planar-hex",
                        help="planar-hex (seed 000), omni-hex (seed 001) or a path to an airframe .toml "
                             "(default: %(default)s)")
    parser.add_argument("--controller",
                        help="planar-hex: lelkov (seed 000's trajectory loop), path (ours, the default), "
                             "stabilize (seed 000's test-1 baseline: no trajectory loop) or px4 (PX4's "
                             "multicopter cascade and auto-mode trajectory); "
                             "omni-hex: lyapunov (seed 001's eq. 29, the default), lyapunov-di "
                             "(with a disturbance estimate) or geometric (position PID and a "
                             "geometric SO(3) attitude law, the baseline)")
    gains_file.add_argument(parser)
    parser.add_argument("--timed", type=float, metavar="SECONDS",
                        help="omni-hex: command item k at k * SECONDS as seed 001 does, instead of "
                             "waiting for each item to be reached; adds per-item segments to --json")
    parser.add_argument("--plant-mass-scale", type=float, default=1.0, metavar="F",
                        help="the plant's mass is F times the controller's model (default: 1)")
    parser.add_argument("--plant-inertia-scale", type=float, default=1.0, metavar="F",
                        help="the plant's inertia is F times the controller's model (default: 1)")
    parser.add_argument("--noise", type=int, metavar="SEED",
                        help="planar-hex: add seed 000 test 5's noise to the trajectory loop's outputs, "
                             "drawn from SEED")
    aero_options.add_arguments(parser)
    rotor_options.add_arguments(parser)
    sensor_options.add_state_option(parser)
    sensor_options.add_sensor_options(parser)


class _ArgvError(UserError):
    pass


class _Parser(argparse.ArgumentParser):
    """An argument parser that raises (one sentence) instead of exiting."""

    def error(self, message: str):  # type: ignore[override]
        raise _ArgvError(f"hexsim run {message}")


@functools.lru_cache(maxsize=1)
def _run_parser() -> _Parser:
    # Built once per process: building it costs more than parsing (about 8 ms), and a
    # sweep checks thousands of cells; parse_args leaves the parser as it was.
    parser = _Parser(prog="hexsim run", add_help=False)
    add_arguments(parser)
    parser.add_argument("--max-time", type=float, metavar="S")
    return parser


def parse_argv(argv: Sequence[str]) -> argparse.Namespace:
    """The options of ``hexsim run ARGV`` (``--json`` and ``--plot`` refused: a sweep's runs
    print nothing and draw nothing); :class:`UserError` for a command line it refuses."""
    args = _run_parser().parse_args(list(argv))
    args.json, args.plot = True, None
    return args


def load_waypoints(path: str, kind: str, attitude_items: bool, minimum: int) -> tuple[Waypoint, ...]:
    """The mission in ``path`` as the vehicle flies it (hexlink.navigation, as the SITL
    pair), with the default mission settings (NAV_ACC_RAD, RTL_RETURN_ALT, MPC_LAND_SPEED).

    Refused (:class:`MissionError`, one sentence) unless the vehicle would take it: the
    feasibility checks of an upload, about the file's home with the default parameters."""
    mission = load_mission(path)
    params = Params(airframe_kind=kind)
    problem = check_mission(mission.items, mission.home, params.feasibility_limits())
    if problem is not None:
        raise MissionError(f"{path}: {problem.message}")
    return tuple(flown_mission(mission, params.nav_settings(),
                               attitude_items=attitude_items, minimum_waypoints=minimum, name=path))


# Sensible upper bounds of the numeric options (their lower bound is "positive"): a day of
# sim time, an hour between timed items (a mission hold's bound too), and a model mismatch
# of ten times either way.
_MAX_TIME_S = 86_400.0
_MAX_TIMED_S = 3600.0
_SCALES = (0.1, 10.0)


def _check_numbers(args: argparse.Namespace) -> None:
    """One sentence for a numeric option outside its sensible range (the positive checks
    are :func:`_check_options`'s)."""
    if args.max_time is not None and args.max_time > _MAX_TIME_S:
        raise UserError(f"--max-time {args.max_time:g} is more than a day ({_MAX_TIME_S:g} s) "
                        "of sim time")
    if args.timed is not None and args.timed > _MAX_TIMED_S:
        raise UserError(f"--timed {args.timed:g} is more than {_MAX_TIMED_S:g} s between items")
    for option, value in (("--plant-mass-scale", args.plant_mass_scale),
                          ("--plant-inertia-scale", args.plant_inertia_scale)):
        if math.isfinite(value) and not _SCALES[0] <= value <= _SCALES[1] and value > 0:
            raise UserError(f"{option} {value:g} is outside {_SCALES[0]:g}..{_SCALES[1]:g} (the "
                            "plant that many times the controller's model)")
    if args.noise is not None and args.noise < 0:
        raise UserError(f"--noise takes a seed of 0 or more, not {args.noise}")


def _positive(value: float | None, option: str, unit: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UserError(f"{option} must be a positive number{unit}")


def _check_options(args: argparse.Namespace, kind: str) -> str:
    """The controller to fly (the airframe's default if none was named); one sentence for
    every option that does not fit."""
    _positive(args.max_time, "--max-time", " of seconds")
    _positive(args.timed, "--timed", " of seconds")
    _positive(args.plant_mass_scale, "--plant-mass-scale", "")
    _positive(args.plant_inertia_scale, "--plant-inertia-scale", "")
    controller = args.controller or default_controller(kind)
    check_controller(kind, controller)
    if kind == "planar-hex" and args.timed is not None:
        raise UserError("--timed is for the omni-hex airframe; planar-hex flies to each waypoint in turn")
    if kind == "omni-hex" and args.noise is not None:
        raise UserError("--noise is seed 000's test 5 noise, for the planar-hex airframe only")
    if kind == "omni-hex":
        aero_options.refuse_for_omni(args)
    aero_options.wind(args)
    return controller


@dataclass(frozen=True)
class PreparedRun:
    """A flight checked and ready: the airframe (rotor lag applied), the controller's name,
    the run's configuration, the waypoints flown, the gains (None: the controller's
    defaults, untouched) and the omni schedule (``timed_s``)."""

    airframe: Airframe
    controller: str
    config: RunConfig
    waypoints: tuple[Waypoint, ...]
    gains: Params | None = None
    timed_s: float | None = None

    def fly(self, progress: Callable[[float, int, int], None] | None = None) -> RunResult:
        """Fly it; ``progress(sim_time_s, reached, total)`` about once per simulated second."""
        airframe, name, config, params = self.airframe, self.controller, self.config, self.gains
        period_s = 1.0 / config.control_rate_hz
        if isinstance(airframe, OmniHexParams):
            omni_factory = None
            if params is not None:
                from hexlink.control.omni import OmniController

                gains = omni_gains(params)
                timed_s = self.timed_s

                def omni_factory(waypoints):
                    return OmniController.from_waypoints(name, airframe, waypoints, control_period_s=period_s,
                                                         timed_s=timed_s, **gains)
            return fly_omni(self.waypoints, name, airframe, config, progress, self.timed_s, omni_factory)
        assert isinstance(airframe, PlanarHexParams)
        planar_factory = None
        if params is not None:
            chosen = params

            def planar_factory(route):
                return planar_controller(name, airframe, route, period_s, chosen)
        return fly_planar(self.waypoints, name, airframe, config, progress, planar_factory)


def prepare(args: argparse.Namespace, gains: Mapping[str, float] | None = None) -> PreparedRun:
    """Check what ``args`` describe and load the mission: :class:`UserError` (one sentence)
    for anything the user can fix. ``gains`` (by parameter name) replace those of
    ``--gains FILE`` one by one."""
    _check_numbers(args)
    airframe = rotor_options.airframe(args, load_airframe(args.airframe))  # --motor-tau
    kind = airframe.kind
    controller = _check_options(args, kind)
    values: dict[str, float] = {}
    if getattr(args, "gains", None):
        values.update(gains_file.load_gains(args.gains, kind))
    if gains:
        values.update(gains_file.check_gains(gains, kind))
    params = gains_file.gains_params(values, kind) if (values or getattr(args, "gains", None)) else None
    config = RunConfig(noise_seed=args.noise, max_time_s=args.max_time,
                       plant_mass_scale=args.plant_mass_scale, plant_inertia_scale=args.plant_inertia_scale,
                       wind=aero_options.wind(args), velocity_product_terms=args.velocity_products,
                       motor_failures=rotor_options.failures(args), state_source=args.state,
                       sensors=sensor_options.sensor_spec_from_args(args),
                       sensor_seed=sensor_options.sensor_seed(args),
                       gps_outages_s=sensor_options.gps_outages(args))
    if kind == "omni-hex":
        waypoints = load_waypoints(args.mission, kind, attitude_items=True, minimum=1)
    else:
        # The planar airframe cannot hold an attitude: attitude items are one sentence.
        waypoints = load_waypoints(args.mission, kind, attitude_items=False, minimum=2)
    return PreparedRun(airframe, controller, config, waypoints, params, args.timed)


def fly(args: argparse.Namespace, progress: Callable[[float, int, int], None] | None = None,
        gains: Mapping[str, float] | None = None) -> tuple[RunResult, str]:
    """Fly what ``args`` describe (:func:`prepare`); the result and the controller flown."""
    run = prepare(args, gains)
    return run.fly(progress), run.controller
