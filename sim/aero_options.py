"""Command-line options of the planar plant's aerodynamics, shared by ``hexsim run``,
``hexsim plant`` and ``hexlink sitl`` (which hands them on to its plant process).

``--wind N,E,D`` is steady wind, the air's velocity over the ground in NED m/s (so
``0,5,0`` blows towards the east); ``--gust N,E,D`` a sinusoid of that amplitude on top,
with period ``--gust-period``; ``--velocity-products`` keeps the velocity-product terms of
seed 000's eq. 5 in the plant (docs/errata.md, erratum 9). The omni-hex plant has no aerodynamic
model: the options are refused for it.
"""

from __future__ import annotations

import argparse
import math

from hexlink.errors import HexlinkError
from sim.wind import Wind

__all__ = ["AeroOptionError", "add_arguments", "plant_argv", "refuse_for_omni", "used", "wind"]


_GUST_PERIOD_S = 10.0


class AeroOptionError(HexlinkError, ValueError):
    """A bad aerodynamics option, in one sentence."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--wind", metavar="N,E,D",
                        help="planar-hex: steady wind, the air's velocity over the ground in NED m/s "
                             "(so 0,5,0 blows towards the east; write --wind=-5,0,0 when it starts "
                             "with a minus); the plant's drag acts on airspeed")
    parser.add_argument("--gust", metavar="N,E,D",
                        help="planar-hex: amplitude of a sinusoidal gust on top of --wind, NED m/s")
    parser.add_argument("--gust-period", type=float, default=None, metavar="S",
                        help=f"period of --gust in seconds (default: {_GUST_PERIOD_S:g})")
    parser.add_argument("--velocity-products", action="store_true",
                        help="planar-hex: keep the velocity-product terms of seed 000's eq. 5 in the plant "
                             "(docs/errata.md erratum 9; off by default, as the controllers assume)")


def used(args: argparse.Namespace) -> list[str]:
    """The options given (empty: the calm plant without velocity products)."""
    flags = [("--wind", args.wind is not None), ("--gust", args.gust is not None),
             ("--gust-period", args.gust_period is not None), ("--velocity-products", args.velocity_products)]
    return [flag for flag, given in flags if given]


def wind(args: argparse.Namespace) -> Wind:
    """The :class:`Wind` the options describe; :class:`AeroOptionError` for a bad one."""
    period = _GUST_PERIOD_S if args.gust_period is None else args.gust_period
    if args.gust_period is not None and args.gust is None:
        raise AeroOptionError("--gust-period is the period of --gust: give --gust N,E,D too")
    if not (math.isfinite(period) and period > 0.0):
        raise AeroOptionError("--gust-period must be a positive number of seconds")
    return Wind(_vector(args.wind, "--wind"), _vector(args.gust, "--gust"), period)


def refuse_for_omni(args: argparse.Namespace) -> None:
    """:class:`AeroOptionError` naming the first option given, for the omni-hex airframe."""
    flags = used(args)
    if flags:
        raise AeroOptionError(f"{flags[0]} acts on the planar-hex plant's aerodynamics; the omni-hex plant has none")


def plant_argv(args: argparse.Namespace) -> list[str]:
    """The same options for a ``hexsim plant`` command line (checked first)."""
    wind(args)
    argv = []
    if args.wind is not None:
        argv.append(f"--wind={args.wind}")
    if args.gust is not None:
        argv.append(f"--gust={args.gust}")
    if args.gust_period is not None:
        argv.append(f"--gust-period={args.gust_period!r}")
    if args.velocity_products:
        argv.append("--velocity-products")
    return argv


def _vector(text: str | None, option: str) -> tuple[float, float, float]:
    if text is None:
        return 0.0, 0.0, 0.0
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(map(math.isfinite, values)):
        raise AeroOptionError(f"{option} takes three finite numbers N,E,D in m/s, such as 0,5,0; got {text!r}")
    return values[0], values[1], values[2]
