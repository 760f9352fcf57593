"""``hexsim sweep``'s engine: fly every cell of a sweep on a pool and write its rows.

:func:`run_sweep` takes a :class:`sim.sweep_spec.SweepSpec`, checks every cell it will fly
before the first flight (each cell's ``hexsim run`` command line through
:func:`sim.run_options.prepare`, so a bad value is one sentence before any time is spent),
skips the cells whose rows the output already holds (resume), and flies the rest on a
pool (:class:`sim.sweep_pool.LocalPool` or :class:`sim.sweep_dask.DaskPool`), writing each
row as it comes back (:class:`sim.sweep_rows.RowWriter`; only this process writes). A
progress bar with an ETA goes to stderr (tqdm).

:mod:`sim.sweep_throughput` measures how fast a pool flies (``hexlink bench``).
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from hexlink.errors import HexlinkError
from sim import run_options
from sim.sweep_pool import RunTask, fly_task
from sim.sweep_rows import RowWriter, cell_row, columns
from sim.sweep_spec import Cell, SweepSpec, SweepSpecError

__all__ = ["Pool", "SweepReport", "check_cells", "run_sweep"]


class Pool(Protocol):
    """What a sweep flies on (:class:`sim.sweep_pool.LocalPool`, :class:`sim.sweep_dask.DaskPool`)."""

    description: str

    def run(self, tasks: Sequence[RunTask], fly: Callable[[RunTask], dict] = ...): ...


@dataclass
class SweepReport:
    """How a sweep went: cells planned, already written (resumed), skipped as invalid, flown,
    the outcomes of those flown, and the wall time."""

    planned: int
    resumed: int
    invalid: int
    flown: int = 0  # runs flown
    rows: int = 0  # rows written (cells sharing a command line share one run)
    outcomes: Counter = field(default_factory=Counter)  # of the rows
    sim_s: float = 0.0
    wall_s: float = 0.0

    def line(self) -> str:
        counts = ", ".join(f"{n} {outcome}" for outcome, n in sorted(self.outcomes.items())) or "none"
        parts = [f"{self.flown} runs flown ({counts})" if self.rows == self.flown else
                 f"{self.flown} runs flown for {self.rows} rows ({counts}; cells with the same command line "
                 "share a run)"]
        if self.resumed:
            parts.append(f"{self.resumed} already written")
        if self.invalid:
            parts.append(f"{self.invalid} invalid cells skipped")
        rate = f", {self.sim_s / self.wall_s:.0f}x real time" if self.wall_s > 0 and self.sim_s > 0 else ""
        return f"{'; '.join(parts)} in {self.wall_s:.1f} s{rate}"


def check_cells(cells: Sequence[Cell], skip_invalid: bool = False,
                extra_argv: Sequence[str] = ()) -> tuple[list[Cell], list[tuple[Cell, str]]]:
    """The cells that ``hexsim run`` would fly (with ``extra_argv`` appended) and those it
    refuses, with the sentence; without ``skip_invalid`` the first refused cell is a
    :class:`SweepSpecError`."""
    valid, invalid = [], []
    refusals: dict[tuple[str, ...], str | None] = {}  # by command line: cells share few of them
    for cell in cells:
        argv = (*cell.argv(), *extra_argv)
        if argv not in refusals:
            try:
                run_options.prepare(run_options.parse_argv(argv))
                refusals[argv] = None
            except HexlinkError as exc:
                refusals[argv] = str(exc)
        refusal = refusals[argv]
        if refusal is None:
            valid.append(cell)
        elif not skip_invalid:
            raise SweepSpecError(f"cell {cell.key} cannot be flown: {refusal} (--skip-invalid flies the others)")
        else:
            invalid.append((cell, refusal))
    return valid, invalid


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="run", file=sys.stderr, disable=not enabled, dynamic_ncols=True,
                smoothing=0.1)


def run_sweep(spec: SweepSpec, out: str, pool: Pool, *, wall_timeout_s: float | None = None,
              skip_invalid: bool = False, progress: bool = True,
              fly: Callable[[RunTask], dict] = fly_task) -> SweepReport:
    """Fly ``spec``'s cells missing from the CSV ``out`` on ``pool`` and append their rows.

    Cells with the same ``hexsim run`` command line (a condition that draws nothing, under
    several replicate labels; still air under several turbulence seeds) are flown once and
    each gets its row with that run's figures: a flight is a function of its command line.
    A run that raises, crashes its worker or passes ``wall_timeout_s`` is a row with that
    outcome; KeyboardInterrupt stops the sweep with every finished row written (the
    caller's pool context ends the workers)."""
    t0 = time.perf_counter()
    cells = spec.cells()
    with RowWriter(out, columns(spec), spec.seed) as writer:
        todo = [cell for cell in cells if cell.key not in writer.done]
        report = SweepReport(len(cells), len(cells) - len(todo), 0)
        todo, invalid = check_cells(todo, skip_invalid)
        report.invalid = len(invalid)
        writer.open()
        sharing: dict[tuple[str, ...], list[Cell]] = {}
        for cell in todo:
            sharing.setdefault(tuple(cell.argv()), []).append(cell)
        by_key = {cells[0].key: cells for cells in sharing.values()}
        tasks = [RunTask(cells[0].key, argv, wall_timeout_s=wall_timeout_s) for argv, cells in sharing.items()]
        bar = _progress_bar(len(tasks), progress)
        try:
            for task, figures in pool.run(tasks, fly):
                for cell in by_key[task.key]:
                    writer.write(cell_row(cell, figures))
                    report.rows += 1
                    report.outcomes[figures["outcome"]] += 1
                report.flown += 1
                report.sim_s += figures.get("sim_time_s") or 0.0
                bar.update(1)
                bar.set_postfix_str(", ".join(f"{n} {o}" for o, n in sorted(report.outcomes.items())), refresh=False)
        finally:
            bar.close()
            report.wall_s = time.perf_counter() - t0
    return report

