"""A sweep's summary: one line per group of cells, as a table and as box plots.

Cells are grouped by every axis that is not a replicate label (:attr:`sim.sweep_spec.Axis.
replicate`: the noise and turbulence seeds pool into their group), or by the axes named.
Per group: the number of runs and their outcomes; the offset's mean, std, p50 and p95
averaged over the group's runs (each run's own figure, as seed 000 averages its test 5's
runs), the largest max; the mean flight time and saturation fraction (runs that flew).
Written beside the rows as ``OUT_summary.csv`` and ``OUT_summary.md``, and as box plots of
the runs' max and mean offsets per group (``OUT_box.png``, matplotlib's Agg backend).
"""

from __future__ import annotations

import csv
import math
import os
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from sim.sweep_spec import AXES

__all__ = [
    "MAX_BOX_GROUPS",
    "SUMMARY_FIGURES",
    "GroupSummary",
    "group_axes",
    "markdown",
    "plot_boxes",
    "summarize",
    "write_summary",
]

MAX_BOX_GROUPS = 60
"""Box plots per page: more groups go on further pages (``OUT_box_2.png``, ...), since a box
per group across hundreds of groups would be unreadable on one."""

SUMMARY_FIGURES = ("offset_mean_m", "offset_std_m", "offset_p50_m", "offset_p95_m", "offset_max_m",
                   "flight_time_s", "saturation_fraction")


def _number(text: object) -> float | None:
    if text in (None, ""):
        return None
    try:
        value = float(str(text))
    except ValueError:
        return None
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class GroupSummary:
    """One group: its axis values, runs, outcome counts, figures (None: no run had one) and
    the runs' max and mean offsets (for the box plots)."""

    values: tuple[tuple[str, str], ...]
    runs: int
    outcomes: tuple[tuple[str, int], ...]
    figures: tuple[tuple[str, float | None], ...]
    max_offsets: tuple[float, ...]
    mean_offsets: tuple[float, ...]

    def figure(self, name: str) -> float | None:
        return dict(self.figures)[name]

    @property
    def outcome_text(self) -> str:
        return " ".join(f"{outcome}:{n}" for outcome, n in self.outcomes)


def group_axes(header: Sequence[str], by: Sequence[str] | None = None) -> list[str]:
    """The axes rows are grouped by: ``by``, or every axis column that is no replicate label."""
    if by is not None:
        return list(by)
    return [name for name in header if name in AXES and not AXES[name].replicate]


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def summarize(rows: Sequence[Mapping[str, str]], by: Sequence[str]) -> list[GroupSummary]:
    """One :class:`GroupSummary` per distinct value of the ``by`` columns, in first-seen order."""
    groups: dict[tuple[str, ...], list[Mapping[str, str]]] = {}
    for row in rows:
        groups.setdefault(tuple(row.get(name, "") for name in by), []).append(row)
    out = []
    for values, members in groups.items():
        figures: dict[str, float | None] = {}
        numbers = {name: [v for v in (_number(r.get(name)) for r in members) if v is not None]
                   for name in SUMMARY_FIGURES}
        for name in SUMMARY_FIGURES:
            figures[name] = max(numbers[name], default=None) if name == "offset_max_m" else _mean(numbers[name])
        outcomes = Counter(r.get("outcome", "") for r in members)
        out.append(GroupSummary(tuple(zip(by, values)), len(members), tuple(sorted(outcomes.items())),
                                tuple(figures.items()), tuple(numbers["offset_max_m"]),
                                tuple(numbers["offset_mean_m"])))
    return out


def _varying(groups: Sequence[GroupSummary]) -> list[str]:
    """The grouping axes whose value differs between groups (the others are the same for all)."""
    if not groups:
        return []
    names = [name for name, _ in groups[0].values]
    return [name for k, name in enumerate(names) if len({g.values[k][1] for g in groups}) > 1] or names


def _fmt(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(groups: Sequence[GroupSummary]) -> str:
    """The summary as a Markdown table (the axes that vary between groups, then the figures)."""
    shown = _varying(groups)
    header = [*shown, "runs", "outcomes", "offset mean / std / p50 / p95 / max (m)", "flight time (s)",
              "saturation"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for g in groups:
        values = dict(g.values)
        offset = " / ".join(_fmt(g.figure(name)) for name in SUMMARY_FIGURES[:5])
        sat = g.figure("saturation_fraction")
        cells = [*(values[name] for name in shown), str(g.runs), g.outcome_text, offset,
                 _fmt(g.figure("flight_time_s"), 1), "-" if sat is None else f"{100.0 * sat:.1f} %"]
        lines.append("| " + " | ".join(cells) + " |")
    constant = [f"{name}={v}" for name, v in (groups[0].values if groups else ()) if name not in shown]
    if constant:
        lines.append("")
        lines.append("Every group: " + ", ".join(constant) + ".")
    return "\n".join(lines)


def _write_csv(path: Path, groups: Sequence[GroupSummary]) -> None:
    names = [name for name, _ in groups[0].values] if groups else []
    with open(path, "w", newline="", encoding="utf-8") as file:
        writer = csv.writer(file, lineterminator="\n")
        writer.writerow([*names, "runs", "outcomes", *SUMMARY_FIGURES])
        for g in groups:
            writer.writerow([*(v for _, v in g.values), g.runs, g.outcome_text,
                             *("" if g.figure(n) is None else repr(g.figure(n)) for n in SUMMARY_FIGURES)])


def plot_boxes(groups: Sequence[GroupSummary], path: str | os.PathLike[str], title: str = "") -> None:
    """Box plots of the runs' max and mean offsets, one box per group, to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = _varying(groups)
    labels = ["\n".join(dict(g.values)[name] if name != "mission" else Path(dict(g.values)[name]).stem
                        for name in shown) for g in groups]
    fig, axes = plt.subplots(2, 1, figsize=(max(6.0, 0.9 * len(groups) + 2.0), 7.5), sharex=True)
    for ax, series, what in ((axes[0], [g.max_offsets for g in groups], "max offset per run (m)"),
                             (axes[1], [g.mean_offsets for g in groups], "mean offset per run (m)")):
        data = [list(s) if s else [math.nan] for s in series]
        ax.boxplot(data, showfliers=True)
        ax.set_ylabel(what)
        ax.grid(True, axis="y", alpha=0.3)
    axes[1].set_xticks(range(1, len(groups) + 1), labels, fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_summary(csv_out: str | os.PathLike[str], groups: Sequence[GroupSummary], title: str = "") -> list[Path]:
    """``OUT_summary.csv``, ``OUT_summary.md`` and ``OUT_box.png`` beside the rows ``OUT.csv``
    (and ``OUT_box_2.png``, ... past :data:`MAX_BOX_GROUPS` groups a page)."""
    base = Path(csv_out)
    stem = base.with_suffix("")
    paths = [Path(f"{stem}_summary.csv"), Path(f"{stem}_summary.md")]
    _write_csv(paths[0], groups)
    paths[1].write_text(markdown(groups) + "\n", encoding="utf-8")
    pages = [groups[k:k + MAX_BOX_GROUPS] for k in range(0, len(groups), MAX_BOX_GROUPS)] or [groups]
    for number, page in enumerate(pages, start=1):
        path = Path(f"{stem}_box.png" if number == 1 else f"{stem}_box_{number}.png")
        plot_boxes(page, path, title if len(pages) == 1 else f"{title} (page {number} of {len(pages)})")
        paths.append(path)
    return paths
