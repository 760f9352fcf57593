"""``hexsim tune``: optimise a controller's gains over a set of flights, write a gains file.

The flights are a sweep specification's cells (``--axis``, ``--spec``: the sweep's format,
without the controller, gains and airframe axes, which ``--controller``, ``--gains`` and
``--airframe`` fix); the engine is :mod:`sim.tune`.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import textwrap

from hexlink.airframe import load_airframe
from hexlink.controllers import check_controller, default_controller
from hexlink.errors import UserError
from hexlink.gains_file import GAIN_SPECS, load_gains
from sim.sweep_command import add_pool_arguments, add_spec_arguments, make_pool
from sim.sweep_spec import axes_help, load_spec_file, spec_from

__all__ = ["add_arguments", "run"]

_EPILOG = """\
The flights are the cells of --axis / --spec, in hexsim sweep's format (hexsim sweep
--help), every one flown with --airframe, --controller and the candidate gains.

axes:
{axes}

example:
  hexsim tune --controller lelkov --axis mission=missions/seed000_test4.plan \\
      --param LEL_KPX=0.1..2 --param LEL_KDX=0..1 --objective max --maxiter 20 -j 2 \\
      --out lelkov_test4.toml
  hexsim run missions/seed000_test4.plan --controller lelkov --gains lelkov_test4.toml

default gains tuned (without --param):
{defaults}
"""


def _defaults_help() -> str:
    from sim.tune import DEFAULT_PARAMETERS

    return "\n".join(f"  {controller:<12} {', '.join(names)}" for controller, names in DEFAULT_PARAMETERS.items())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.description = textwrap.fill(parser.description or "", 88)
    parser.epilog = _EPILOG.format(axes=axes_help(), defaults=_defaults_help())
    parser.add_argument("--airframe", default="planar-hex",
                        help="planar-hex, omni-hex or an airframe .toml (default: %(default)s)")
    parser.add_argument("--controller", help="the controller whose gains are tuned (default: the airframe's)")
    parser.add_argument("--gains", metavar="FILE",
                        help="start from these gains (the ones not tuned keep their values from FILE)")
    parser.add_argument("--param", action="append", metavar="NAME[=LO..HI|=OTHER]",
                        help="a gain to tune, by MAVLink parameter name, with its bounds (default: a "
                             "quarter to four times its default), or tied to the tuned gain OTHER "
                             "(it flies OTHER's value); repeat for each")
    add_spec_arguments(parser)
    parser.add_argument("--objective", default="max", help="max, p95 or mean offset (default: %(default)s)")
    parser.add_argument("--time-weight", type=float, default=0.0, metavar="W",
                        help="add W x flight time (s) to each flight's cost (default: 0)")
    parser.add_argument("--saturation-penalty", type=float, default=0.0, metavar="P",
                        help="add P x saturation fraction to each flight's cost (default: 0)")
    parser.add_argument("--relative", action="store_true",
                        help="divide each flight's cost by its cost with the starting gains (with max: "
                             "the flight that gains least decides, so none may get worse)")
    parser.add_argument("--maxiter", type=int, default=20, metavar="N", help="generations (default: %(default)s)")
    parser.add_argument("--popsize", type=int, default=8, metavar="N",
                        help="candidates per generation per gain (scipy's popsize; default: %(default)s)")
    add_pool_arguments(parser)
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help="a flight longer than S wall seconds fails (local pools)")
    parser.add_argument("-o", "--out", required=True, metavar="GAINS.toml",
                        help="the gains file, rewritten at every improvement")


def _say(line: str) -> None:
    print(f"hexsim tune: {line}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from sim import sweep
    from sim.tune import DEFAULT_PARAMETERS, Objective, Tuner, parse_bound, split_ties

    airframe = load_airframe(args.airframe)
    controller = args.controller or default_controller(airframe)
    check_controller(airframe, controller)
    objective = Objective(args.objective, args.time_weight, args.saturation_penalty, args.relative)
    if args.maxiter < 1 or args.popsize < 1:
        raise UserError("--maxiter and --popsize take whole numbers of 1 or more")
    if args.timeout is not None and not args.timeout > 0:
        raise UserError("--timeout must be a positive number of seconds")
    base = load_gains(args.gains, airframe.kind) if args.gains else {}
    ties: dict[str, str] = {}
    if args.param:
        bounds, ties = split_ties(dict(parse_bound(text, airframe.kind) for text in args.param), airframe.kind)
    elif controller in DEFAULT_PARAMETERS:
        bounds, _ = split_ties(dict(parse_bound(name, airframe.kind) for name in DEFAULT_PARAMETERS[controller]),
                               airframe.kind)
    else:
        raise UserError(f"hexsim tune has no default gains for {controller}: name them with --param NAME=LO..HI")
    tables = load_spec_file(args.spec) if args.spec else None
    spec = spec_from(tables, args.axis or [], seed=args.seed, literal_seeds=args.literal_seeds,
                     refused=("controller", "gains", "airframe"))
    base_argv = [f"--airframe={args.airframe}", f"--controller={controller}"]
    if args.gains:
        base_argv.append(f"--gains={args.gains}")
    cells = spec.cells()
    sweep.check_cells(cells, extra_argv=base_argv)
    start = {name: base.get(name, GAIN_SPECS[name].default) for name in bounds}
    names = list(bounds)
    with make_pool(args) as pool:
        _say(f"{controller} on {args.airframe}: {len(names)} gains over {len(cells)} flights per candidate, "
             f"{max(5, args.popsize * len(names))} candidates x {args.maxiter} generations on {pool.description}")
        tuner = Tuner(cells, base_argv, names, [bounds[n] for n in names], objective, pool, start=start,
                      base_gains=base, out=args.out, say=_say, wall_timeout_s=args.timeout, ties=ties,
                      comments=[shlex.join(["hexsim", *args.argv]),
                                f"hexsim tune: {controller} on {args.airframe}, {len(cells)} flights: "
                                + "; ".join(f"{n}={','.join(v)}" for n, v in spec.axes)])
        try:
            result = tuner.run(args.maxiter, args.popsize, args.seed)
        except KeyboardInterrupt:
            _say(f"interrupted; {args.out} holds the best gains so far" if tuner.best else "interrupted")
            return 130
    _say(f"best: {result.cost:.4f} against {result.start_cost:.4f} with the starting gains, after "
         f"{result.flights} flights; written to {args.out}")
    for name, value in result.gains.items():
        print(f"{name} = {value!r}")
    return 0

