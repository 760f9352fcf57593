"""A sweep's summary as pivot tables: one axis down, one across, one table per value of the rest.

A comparison (controllers x missions x conditions) has hundreds of groups, more than a box
plot or a one-line-per-group table can show; a grid per condition with the missions down and
the controllers across can. :func:`pivot` lays out :class:`sim.sweep_summary.GroupSummary`
groups so; each cell holds one figure of its group (by default the largest max offset of its
runs) and, when not every run completed, how many did. Written as Markdown
(``OUT_pivot.md``, :func:`markdown`) and as heat maps with the figure printed in each cell on
a logarithmic colour scale (``OUT_pivot.png``, :func:`plot_heatmaps`), since offsets span
millimetres to tens of metres.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from hexlink.errors import UserError
from sim.sweep_summary import SUMMARY_FIGURES, GroupSummary

__all__ = ["PivotTable", "markdown", "parse_pivot", "pivot", "plot_heatmaps", "write_pivot"]

_COMPLETED = ("completed",)
_FLOOR = 1e-3  # m: the heat maps' lowest colour


@dataclass(frozen=True)
class PivotTable:
    """One table: the values of the axes it is split by, its row and column labels, and per
    cell the figure (None: no run of it had one) and ``(completed, runs)`` (None: no group)."""

    split: tuple[tuple[str, str], ...]
    row_axis: str
    column_axis: str
    rows: tuple[str, ...]
    columns: tuple[str, ...]
    figure: str
    values: tuple[tuple[float | None, ...], ...]
    counts: tuple[tuple[tuple[int, int] | None, ...], ...]

    @property
    def title(self) -> str:
        return ", ".join(f"{name}={value}" for name, value in self.split) or "every run"


def parse_pivot(text: str, axes: Sequence[str]) -> tuple[str, str]:
    """``ROWS:COLUMNS`` (two of ``axes``) as a pair, or one sentence naming what is wrong."""
    parts = [part.strip() for part in text.split(":")]
    if len(parts) != 2 or not all(parts) or parts[0] == parts[1]:
        raise UserError(f"--pivot takes two different axes as ROWS:COLUMNS (such as mission:controller), not {text!r}")
    for part in parts:
        if part not in axes:
            raise UserError(f"--pivot {part} is not an axis of this sweep's summary; its axes are {', '.join(axes)}")
    return parts[0], parts[1]


def _label(axis: str, value: str) -> str:
    return Path(value).stem if axis == "mission" else value


def pivot(groups: Sequence[GroupSummary], row_axis: str, column_axis: str,
          figure: str = "offset_max_m") -> list[PivotTable]:
    """Tables of ``figure`` with ``row_axis`` down and ``column_axis`` across, one per value
    of the groups' other axes (first-seen order throughout)."""
    if figure not in SUMMARY_FIGURES:
        raise ValueError(f"unknown figure {figure!r}")
    split_axes = [name for name, _ in groups[0].values if name not in (row_axis, column_axis)] if groups else []
    tables: dict[tuple[tuple[str, str], ...], dict[tuple[str, str], GroupSummary]] = {}
    # One row and column order for every table (first seen over all groups), so that the
    # tables read side by side; a table lists the rows and columns it has groups in.
    order: dict[str, dict[str, int]] = {row_axis: {}, column_axis: {}}
    for group in groups:
        values = dict(group.values)
        split = tuple((name, values[name]) for name in split_axes)
        row, column = values[row_axis], values[column_axis]
        tables.setdefault(split, {})[(row, column)] = group
        order[row_axis].setdefault(row, len(order[row_axis]))
        order[column_axis].setdefault(column, len(order[column_axis]))
    out = []
    for split, cells in tables.items():
        rows = sorted({r for r, _ in cells}, key=order[row_axis].__getitem__)
        columns = sorted({c for _, c in cells}, key=order[column_axis].__getitem__)
        value_rows, count_rows = [], []
        for row in rows:
            value_row: list[float | None] = []
            count_row: list[tuple[int, int] | None] = []
            for column in columns:
                group = cells.get((row, column))
                value_row.append(None if group is None else group.figure(figure))
                count_row.append(None if group is None else
                                 (sum(n for outcome, n in group.outcomes if outcome in _COMPLETED), group.runs))
            value_rows.append(tuple(value_row))
            count_rows.append(tuple(count_row))
        out.append(PivotTable(split, row_axis, column_axis, tuple(rows), tuple(columns), figure,
                              tuple(value_rows), tuple(count_rows)))
    return out


def _cell_text(value: float | None, count: tuple[int, int] | None) -> str:
    if count is None:
        return ""
    text = "-" if value is None else f"{value:.3f}" if value < 1.0 else f"{value:.2f}"
    completed, runs = count
    return text if completed == runs else f"{text} ({completed}/{runs} completed)"


def markdown(tables: Sequence[PivotTable]) -> str:
    """The tables as Markdown, each under a line naming its split values and figure."""
    blocks = []
    for table in tables:
        header = [table.row_axis, *(_label(table.column_axis, c) for c in table.columns)]
        lines = [f"{table.title}: {table.figure}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for row, values, counts in zip(table.rows, table.values, table.counts):
            cells = [_cell_text(v, n) for v, n in zip(values, counts)]
            lines.append("| " + " | ".join([_label(table.row_axis, row), *cells]) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def plot_heatmaps(tables: Sequence[PivotTable], path: str | os.PathLike[str], title: str = "") -> None:
    """One heat map per table (a logarithmic colour scale, the figure written in each cell,
    hatched where a run did not complete), side by side, to a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    finite = [v for t in tables for row in t.values for v in row if v is not None and v > 0 and math.isfinite(v)]
    # Below a millimetre is "on the line" (a run that never left its start reads 1e-11 m):
    # the colours start there, so such a cell does not stretch the scale for the others.
    low, high = (max(min(finite), _FLOOR), max(finite)) if finite else (_FLOOR, 1.0)
    norm = LogNorm(vmin=low, vmax=max(high, low * 10.0), clip=True)
    columns = min(3, max(1, len(tables)))
    lines = math.ceil(len(tables) / columns) if tables else 1
    width = max(len(t.columns) for t in tables) if tables else 1
    height = max(len(t.rows) for t in tables) if tables else 1
    fig, axes = plt.subplots(lines, columns, figsize=(columns * (1.0 * width + 2.5), lines * (0.42 * height + 1.6)),
                             squeeze=False, layout="constrained")
    image = None
    for ax, table in zip(axes.flat, tables):
        data = [[math.nan if v is None or v <= 0 else v for v in row] for row in table.values]
        image = ax.imshow(data, norm=norm, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(table.columns)), [_label(table.column_axis, c) for c in table.columns],
                      rotation=30, ha="right", fontsize=8)
        ax.set_yticks(range(len(table.rows)), [_label(table.row_axis, r) for r in table.rows], fontsize=8)
        ax.set_title(table.title, fontsize=9)
        for i, (values, counts) in enumerate(zip(table.values, table.counts)):
            for j, (value, count) in enumerate(zip(values, counts)):
                if count is None:
                    continue
                text = "-" if value is None else f"{value:.2g}"
                if count[0] != count[1]:
                    text += f"\n{count[0]}/{count[1]}"
                    ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="//", edgecolor="white",
                                               linewidth=0))
                ax.text(j, i, text, ha="center", va="center", fontsize=7, color="white")
    for ax in list(axes.flat)[len(tables):]:
        ax.axis("off")
    if image is not None:
        figure = tables[0].figure if tables else ""
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.6, label=f"{figure}, m (log scale)")
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_pivot(csv_out: str | os.PathLike[str], tables: Sequence[PivotTable], title: str = "") -> list[Path]:
    """``OUT_pivot.md`` and ``OUT_pivot.png`` beside the rows ``OUT.csv``."""
    stem = Path(csv_out).with_suffix("")
    paths = [Path(f"{stem}_pivot.md"), Path(f"{stem}_pivot.png")]
    paths[0].write_text(markdown(tables) + "\n", encoding="utf-8")
    plot_heatmaps(tables, paths[1], title)
    return paths
