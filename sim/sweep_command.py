"""``hexsim sweep``: fly a grid (or a random sample) of ``hexsim run`` flights, one CSV row each.

The specification's format is :mod:`sim.sweep_spec`'s (``--help`` shows it); the engine is
:mod:`sim.sweep`; the rows :mod:`sim.sweep_rows`; the summary and box plots
:mod:`sim.sweep_summary`.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from hexlink.errors import UserError
from sim.sweep_spec import axes_help, load_spec_file, spec_from
from sim.sweep_summary import SUMMARY_FIGURES

__all__ = ["add_arguments", "add_pool_arguments", "make_pool", "run"]

_EPILOG = """\
specification:
  Each --axis NAME=VALUES lists one axis's values (a TOML file's [axes] table the same,
  --axis replacing the file's axis of that name); the sweep flies every combination, or
  --sample N of them. Values are comma separated, except wind and gust (N,E,D triples
  separated by /); whole numbers take ranges A..B, other numbers LO..HI:N (N evenly
  spaced); mission takes glob patterns. Each cell is one `hexsim run` command line,
  recorded in its row. noise_seed and turbulence_seed are replicate labels: the seeds
  flown derive from --seed and the cell's conditions (not its controller or gains, so
  controllers meet the same noise), unless --literal-seeds. The condition axis names sets
  of values of other axes; replicate labels its draws. Cells with the same command line
  are flown once and share the run's figures.

axes:
{axes}

example:
  hexsim sweep --axis 'mission=missions/seed000_test*.plan' --axis controller=path,lelkov \\
      --axis noise_seed=0..9 --axis wind=0,0,0/0,5,0 -j 2 --out runs.csv

  Every planar controller under six conditions (sim/sweep_conditions.py), the drawing
  ones with ten draws each:
  hexsim sweep --axis 'mission=missions/seed000_test*.plan' \\
      --axis controller=path,lelkov,px4,stabilize \\
      --axis condition=nominal,noise,wind_turbulence,mass_inertia,rotor_lag,estimate \\
      --axis replicate=0..9 --out compare.csv

  The same as a file (hexsim sweep --spec sweep.toml --out runs.csv):
    [sweep]
    seed = 0
    [axes]
    mission = "missions/seed000_test*.plan"
    controller = ["path", "lelkov"]
    noise_seed = "0..9"
    wind = ["0,0,0", "0,5,0"]

output:
  OUT.csv gets one row per run as it finishes (a re-run with the same --out flies only
  the missing cells); then OUT_summary.csv, OUT_summary.md and OUT_box.png (and
  OUT.parquet with pyarrow installed). Progress goes to stderr, the summary to stdout.
"""


def add_spec_arguments(parser: argparse.ArgumentParser) -> None:
    """``--spec``, ``--axis``, ``--seed``, ``--sample``, ``--literal-seeds`` (sweep and tune)."""
    parser.add_argument("--spec", metavar="FILE.toml", help="the sweep's axes ([axes]) and settings ([sweep])")
    parser.add_argument("--axis", action="append", metavar="NAME=VALUES",
                        help="an axis and its values (repeat for each axis)")
    parser.add_argument("--seed", type=int, default=None, metavar="S",
                        help="the sweep seed every run's seeds derive from (default: the file's, or 0)")
    parser.add_argument("--literal-seeds", action="store_true", default=None,
                        help="fly the noise_seed and turbulence_seed labels as the seeds themselves")


def add_pool_arguments(parser: argparse.ArgumentParser) -> None:
    """``-j`` and ``--dask`` (sweep and tune)."""
    parser.add_argument("-j", "--jobs", type=int, default=None, metavar="N",
                        help="worker processes (default: all cores; 1 flies in this process)")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="fly on the Dask scheduler at ADDRESS (tcp://host:port) or on a local Dask "
                             "cluster of -j workers ('local'); needs pip install 'hexlink[cluster]'")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.description = textwrap.fill(parser.description or "", 88)
    parser.epilog = _EPILOG.format(axes=axes_help())
    add_spec_arguments(parser)
    parser.add_argument("--sample", type=int, default=None, metavar="N",
                        help="fly N cells drawn from the grid (by the sweep seed) instead of all of it")
    parser.add_argument("-o", "--out", required=True, metavar="OUT.csv", help="the rows (appended; resumable)")
    add_pool_arguments(parser)
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help="a run flying longer than S wall seconds becomes a wall_timeout row "
                             "(local pools; every run also stops at its sim-time limit)")
    parser.add_argument("--skip-invalid", action="store_true",
                        help="leave out the cells hexsim run would refuse (such as a controller of "
                             "another airframe) instead of stopping")
    parser.add_argument("--group-by", metavar="AXES",
                        help="comma-separated axes the summary groups by (default: every axis but the "
                             "seed labels)")
    parser.add_argument("--pivot", metavar="ROWS:COLUMNS",
                        help="also lay the summary out as tables with one axis down and one across, one "
                             "table per value of the other axes (such as mission:controller), in "
                             "OUT_pivot.md and heat maps in OUT_pivot.png")
    parser.add_argument("--pivot-figure", default="offset_max_m", choices=SUMMARY_FIGURES,
                        help="the figure a pivot cell shows (default: offset_max_m, the largest max "
                             "offset of its runs)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def make_pool(args: argparse.Namespace):
    """The pool ``-j`` and ``--dask`` ask for (a context manager)."""
    if args.jobs is not None and args.jobs < 1:
        raise UserError(f"-j takes 1 or more worker processes, not {args.jobs}")
    if args.dask:
        from sim.sweep_dask import DaskPool

        return DaskPool(args.dask, args.jobs)
    from sim.sweep_pool import LocalPool

    return LocalPool(args.jobs)


def _say(line: str) -> None:
    print(f"hexsim sweep: {line}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from sim import sweep, sweep_pivot, sweep_rows, sweep_summary

    tables = load_spec_file(args.spec) if args.spec else None
    spec = spec_from(tables, args.axis or [], seed=args.seed, sample=args.sample, literal_seeds=args.literal_seeds)
    if args.timeout is not None and not args.timeout > 0:
        raise UserError("--timeout must be a positive number of seconds")
    by = None
    if args.group_by:
        by = [name.strip() for name in args.group_by.split(",")]
        unknown = [name for name in by if name not in spec.names]
        if unknown:
            raise UserError(f"--group-by {unknown[0]} is not an axis of this sweep; its axes are "
                            f"{', '.join(spec.names)}")
    header = sweep_rows.columns(spec)
    group_by = sweep_summary.group_axes(header, by)
    pivot_axes = sweep_pivot.parse_pivot(args.pivot, group_by) if args.pivot else None
    cells = spec.grid_size if spec.sample is None else min(spec.sample, spec.grid_size)
    with make_pool(args) as pool:
        _say(f"{cells} cells (a grid of {spec.grid_size}) on {pool.description}, rows to {args.out}")
        try:
            report = sweep.run_sweep(spec, args.out, pool, wall_timeout_s=args.timeout,
                                     skip_invalid=args.skip_invalid, progress=not args.no_progress)
        except KeyboardInterrupt:
            count = len(sweep_rows.read_rows(args.out)) if Path(args.out).exists() else 0
            _say(f"interrupted: {count} rows in {args.out}; the same command flies the rest")
            return 130
    _say(report.line())
    rows = sweep_rows.read_rows(args.out)
    groups = sweep_summary.summarize(rows, group_by)
    print(sweep_summary.markdown(groups))
    title = f"{Path(args.out).name}: {len(rows)} runs"
    written = sweep_summary.write_summary(args.out, groups, title=title)
    if pivot_axes is not None:
        written += sweep_pivot.write_pivot(args.out, sweep_pivot.pivot(groups, *pivot_axes, args.pivot_figure),
                                           title=title)
    parquet = sweep_rows.write_parquet(args.out)
    _say("summary in " + ", ".join(str(p) for p in [*written, *([parquet] if parquet else [])]))
    return 0
