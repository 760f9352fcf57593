"""``hexsim tune``'s engine: a controller's gains optimised over a set of flights.

The flights are the cells of a sweep specification (:mod:`sim.sweep_spec`: missions,
noise and turbulence seeds, wind, model mismatch, rotors...), all flown with one controller
on one airframe; the gains are MAVLink parameters (:data:`hexlink.gains_file.GAIN_SPECS`)
with bounds, by default :data:`DEFAULT_PARAMETERS` of the controller, each between a quarter
and four times its default inside the range its parameter accepts (:func:`default_bounds`).

Each candidate's cost (:class:`Objective`) is a statistic of every flight's offset (its
max, p95 or mean), plus ``time_weight`` times its flight time (s) and
``saturation_penalty`` times its saturation fraction; a flight that does not complete
costs :data:`FAILED_COST` (infinite in spirit; finite so that the optimiser can rank
failures). Over the flights, ``max`` takes the worst flight's cost, ``p95`` and ``mean``
the mean of their costs. With ``relative``, each flight's cost is first divided by the
same flight's cost with the starting gains, so that ``max`` is the flight that gained least
(or lost most): a candidate is better than the start only if every flight of the set is,
which ``max`` of the plain costs does not ask (it lets a flight under the worst one get
worse).

A gain may be tied to another (``--param LOC_K4=LOC_K2``): it is not a dimension of the
search and flies the other's value (the planar airframe is symmetric in x and y, as the
paper's k2 = k4 says; tuning the two apart fits the training missions' leg directions).

:class:`Tuner` runs scipy's differential evolution (Storn and Price 1997, as
:func:`scipy.optimize.differential_evolution` implements it) with its ``workers`` mapped
onto a sweep pool (:class:`sim.sweep_pool.LocalPool` or :class:`sim.sweep_dask.DaskPool`):
every generation's candidates x flights go out as one batch. The controller's own gains
are flown first and seed the population (``x0``), so the result is never worse than them
on the objective; the gains file is rewritten at every improvement and at the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution

from hexlink.errors import UserError
from hexlink.gains_file import GAIN_SPECS, check_gains, write_gains
from sim.sweep_pool import RunTask
from sim.sweep_spec import Cell

__all__ = ["DEFAULT_PARAMETERS", "FAILED_COST", "OBJECTIVES", "Objective", "TuneResult", "Tuner",
           "default_bounds", "parse_bound", "split_ties"]

FAILED_COST = 1.0e6
"""The cost of a flight that does not complete (m-equivalent; any offset is far below it)."""

OBJECTIVES = ("max", "p95", "mean")

DEFAULT_PARAMETERS: dict[str, tuple[str, ...]] = {
    "lelkov": ("LEL_KPX", "LEL_KPY", "LEL_KPZ", "LEL_KDX", "LEL_KDY", "LEL_KDZ"),
    "path": ("PATH_KP", "PATH_KD", "PATH_KI", "PATH_KP_Z", "PATH_KI_Z"),
    "lyapunov": ("LYA_K1_POS_N", "LYA_K1_POS_E", "LYA_K1_POS_D", "LYA_K1_ATT",
                 "LYA_K2_VEL_N", "LYA_K2_VEL_E", "LYA_K2_VEL_D"),
    "lyapunov-di": ("LYA_K1_POS_N", "LYA_K1_POS_E", "LYA_K1_POS_D", "LYA_K1_ATT",
                    "LYA_K2_VEL_N", "LYA_K2_VEL_E", "LYA_K2_VEL_D", "LYA_DI_BW"),
}
"""The gains tuned when no ``--param`` names any: each law's outer loop (the trajectory or
position loop), whose gains the papers chose by hand."""


def default_bounds(name: str) -> tuple[float, float]:
    """A quarter to four times the parameter's default, inside the range it accepts (a
    default of 0: the lowest tenth of the range)."""
    spec = GAIN_SPECS[name]
    if spec.default > 0:
        return max(spec.minimum, spec.default / 4.0), min(spec.maximum, spec.default * 4.0)
    return spec.minimum, spec.minimum + (spec.maximum - spec.minimum) / 10.0


def parse_bound(text: str, airframe_kind: str) -> tuple[str, tuple[float, float] | str]:
    """``NAME=LO..HI`` (or ``NAME`` for :func:`default_bounds`) of ``--param``, checked
    against the parameter's range, or ``NAME=OTHER``, a tie to the tuned gain OTHER
    (:func:`split_ties` checks it): one sentence for a bad one."""
    name, equals, bounds = text.partition("=")
    name = name.strip()
    check_gains({name: GAIN_SPECS[name].default} if name in GAIN_SPECS else {name: 0.0}, airframe_kind,
                f"--param {name}")
    if not equals:
        return name, default_bounds(name)
    if bounds.strip() in GAIN_SPECS:
        return name, bounds.strip()
    low_text, dots, high_text = bounds.partition("..")
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        low = high = math.nan
    if not dots or not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise UserError(f"--param takes NAME=LO..HI with LO below HI, such as LEL_KPX=0.1..2, not {text!r}")
    check_gains({name: low}, airframe_kind, f"--param {name}")
    check_gains({name: high}, airframe_kind, f"--param {name}")
    return name, (low, high)


def split_ties(params: Mapping[str, tuple[float, float] | str],
               airframe_kind: str) -> tuple[dict[str, tuple[float, float]], dict[str, str]]:
    """``--param`` values (:func:`parse_bound`) as the tuned gains' bounds and the ties (tied
    name: the tuned gain it flies the value of); a tie to a gain not tuned, or whose bounds
    the tied gain does not accept, is one sentence."""
    bounds = {name: b for name, b in params.items() if not isinstance(b, str)}
    ties = {name: b for name, b in params.items() if isinstance(b, str)}
    for name, other in ties.items():
        if other not in bounds:
            raise UserError(f"--param {name}={other} ties {name} to a gain that is not tuned; give "
                            f"--param {other}=LO..HI too")
        for value in bounds[other]:
            check_gains({name: value}, airframe_kind, f"--param {name}={other}")
    if not bounds:
        raise UserError("--param names no gain to tune (only ties)")
    return bounds, ties


@dataclass(frozen=True)
class Objective:
    """What a candidate's flights cost (module docstring): ``statistic`` one of
    :data:`OBJECTIVES`, ``time_weight`` per second of flight time, ``saturation_penalty``
    per unit of saturation fraction."""

    statistic: str = "max"
    time_weight: float = 0.0
    saturation_penalty: float = 0.0
    relative: bool = False  # each flight's cost over its cost with the starting gains

    def __post_init__(self) -> None:
        if self.statistic not in OBJECTIVES:
            raise UserError(f"--objective takes {', '.join(OBJECTIVES)}, not {self.statistic!r}")
        for what, value in (("--time-weight", self.time_weight), ("--saturation-penalty", self.saturation_penalty)):
            if not (math.isfinite(value) and value >= 0.0):
                raise UserError(f"{what} must be a finite number of 0 or more, not {value:g}")

    def flight_cost(self, figures: Mapping[str, object]) -> float:
        """One flight's cost; :data:`FAILED_COST` unless it completed with an offset."""
        offset = figures.get(f"offset_{self.statistic}_m")
        if figures.get("outcome") != "completed" or not isinstance(offset, float) or not math.isfinite(offset):
            return FAILED_COST
        time_s = float(figures.get("flight_time_s") or 0.0)  # type: ignore[arg-type]
        saturation = float(figures.get("saturation_fraction") or 0.0)  # type: ignore[arg-type]
        return offset + self.time_weight * time_s + self.saturation_penalty * saturation

    def cost(self, flights: Sequence[Mapping[str, object]], reference: Sequence[float] | None = None) -> float:
        """The candidate's cost over ``flights``; with :attr:`relative`, ``reference`` holds
        the same flights' costs with the starting gains (None: these are they)."""
        costs = [self.flight_cost(f) for f in flights]
        if self.relative:
            reference = costs if reference is None else reference
            costs = [c if c >= FAILED_COST else c / max(r, 1e-9) for c, r in zip(costs, reference)]
        return max(costs) if self.statistic == "max" else sum(costs) / len(costs)

    def describe(self) -> str:
        text = {"max": "the worst flight's max offset", "p95": "the mean p95 offset",
                "mean": "the mean offset"}[self.statistic]
        if self.time_weight:
            text += f" + {self.time_weight:g} x flight time"
        if self.saturation_penalty:
            text += f" + {self.saturation_penalty:g} x saturation"
        if self.relative:
            text = f"({text}), each flight's over its own with the starting gains"
        return text


@dataclass
class TuneResult:
    """The best gains found, their cost, the cost of the starting gains, and how many
    candidates and flights were evaluated."""

    gains: dict[str, float]
    cost: float
    start_cost: float
    candidates: int = 0
    flights: int = 0
    failures: int = 0  # of the best candidate's flights, those that did not complete
    history: list[float] = field(default_factory=list)  # best cost after each generation


class Tuner:
    """Optimises ``names`` within ``bounds`` over ``cells`` (flown with ``base_argv``
    appended: airframe, controller, a base gains file) on ``pool`` for ``objective``;
    ``start`` the gains to begin from (by name), ``out`` the gains file kept up to date
    (None: none), ``say`` where the progress lines go."""

    def __init__(self, cells: Sequence[Cell], base_argv: Sequence[str], names: Sequence[str],
                 bounds: Sequence[tuple[float, float]], objective: Objective, pool, *,
                 start: Mapping[str, float], base_gains: Mapping[str, float] | None = None,
                 out: str | None = None, comments: Sequence[str] = (), wall_timeout_s: float | None = None,
                 say: Callable[[str], None] = lambda line: None, ties: Mapping[str, str] | None = None):
        self.cells, self.base_argv = list(cells), list(base_argv)
        self.names, self.bounds = list(names), [tuple(b) for b in bounds]
        self.objective, self.pool, self.out, self.say = objective, pool, out, say
        self.comments, self.wall_timeout_s = list(comments), wall_timeout_s
        self.base_gains = dict(base_gains or {})
        self.ties = dict(ties or {})
        self.reference: list[float] | None = None  # the starting gains' flight costs (relative)
        self.x0 = np.array([min(max(start[n], lo), hi) for n, (lo, hi) in zip(self.names, self.bounds)])
        self.best: TuneResult | None = None
        self._generation = 0
        self._t0 = time.perf_counter()

    def gains_of(self, x: Sequence[float] | np.ndarray) -> dict[str, float]:
        """The gains a point of the search flies: its coordinates and the gains tied to them."""
        gains = {name: float(value) for name, value in zip(self.names, x)}
        return {**gains, **{tied: gains[other] for tied, other in self.ties.items()}}

    def evaluate(self, candidates: Sequence[Sequence[float] | np.ndarray]) -> list[float]:
        """The cost of each candidate: its flights over every cell, as one batch on the pool."""
        tasks = [RunTask(f"{i}:{j}", (*cell.argv(), *self.base_argv), tuple(self.gains_of(x).items()),
                         self.wall_timeout_s)
                 for i, x in enumerate(candidates) for j, cell in enumerate(self.cells)]
        flights: dict[str, dict] = {}
        for task, figures in self.pool.run(tasks):
            flights[task.key] = figures
        costs = []
        for i, x in enumerate(candidates):
            mine = [flights[f"{i}:{j}"] for j in range(len(self.cells))]
            if self.reference is None:  # the first batch is the starting gains alone
                self.reference = [self.objective.flight_cost(f) for f in mine]
            cost = self.objective.cost(mine, self.reference)
            costs.append(cost)
            self._offer(x, cost, mine)
        if self.best is not None:
            self.best.candidates += len(candidates)
            self.best.flights += len(tasks)
        return costs

    def _offer(self, x: Sequence[float] | np.ndarray, cost: float, flights: Sequence[Mapping[str, object]]) -> None:
        if self.best is None:
            self.best = TuneResult(self.gains_of(x), cost, cost)
        elif cost < self.best.cost:
            self.best.gains, self.best.cost = self.gains_of(x), cost
        else:
            return
        self.best.failures = sum(1 for f in flights if f.get("outcome") != "completed")
        self._write()

    def _write(self) -> None:
        if self.out is None or self.best is None:
            return
        lines = [*self.comments, (f"objective: {self.objective.describe()} = {_cost_text(self.best.cost)} "
                 f"(starting gains: {_cost_text(self.best.start_cost)})")]
        write_gains(self.out, {**self.base_gains, **self.best.gains}, lines)

    def map(self, func: object, population) -> list[float]:
        """differential_evolution's ``workers``: the population as one batch on the pool."""
        return self.evaluate([np.asarray(x) for x in population])

    def _serial(self, x) -> float:
        return self.evaluate([x])[0]

    def _callback(self, intermediate_result) -> None:
        self._generation += 1
        assert self.best is not None
        self.best.history.append(self.best.cost)
        gains = ", ".join(f"{n}={v:.4g}" for n, v in self.best.gains.items())
        self.say(f"generation {self._generation}: best {_cost_text(self.best.cost)} ({gains}), "
                 f"{self.best.flights} flights in {time.perf_counter() - self._t0:.0f} s")

    def run(self, maxiter: int, popsize: int, seed: int | None) -> TuneResult:
        """Fly the starting gains, then ``maxiter`` generations of ``popsize`` x (number of
        gains) candidates; returns the best (the gains file holds it too)."""
        start = self.evaluate([self.x0])[0]
        self.say(f"starting gains: {_cost_text(start)}")
        differential_evolution(self._serial, self.bounds, maxiter=maxiter, popsize=popsize, seed=seed,
                               workers=self.map, updating="deferred", polish=False, x0=self.x0,
                               callback=self._callback)
        assert self.best is not None
        self._write()
        return self.best


def _cost_text(cost: float) -> str:
    return "failed (a flight did not complete)" if cost >= FAILED_COST / 1e3 else f"{cost:.4f}"
