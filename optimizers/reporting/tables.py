"""The comparison's tables: columns declared once, drawn as text, Markdown or CSV.

A table is a list of row dicts (:meth:`optimizers.comparison.Comparison.rows` and
:meth:`~optimizers.comparison.Comparison.adaptive_rows`) and a list of :class:`Column`.
Every column reads its cells from the row by key, so a new row is a new dict (keys it lacks
show "-"), and a new column is one more :class:`Column` in :func:`comparison_columns` or
:data:`ADAPTIVE_COLUMNS`. The CSV files hold every key of every row at full precision; the
text and Markdown tables show the formatted columns.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from optimizers.comparison import NEAR_BEST, VERY_NEAR_BEST
from optimizers.reporting.captions import adaptive_caption, caption

if TYPE_CHECKING:
    from optimizers.comparison import Comparison

__all__ = [
    "ADAPTIVE_COLUMNS",
    "Column",
    "comparison_columns",
    "format_adaptive_table",
    "format_rows",
    "format_table",
    "mean_sd",
    "number",
    "reached",
    "text",
    "write_rows",
    "write_tables",
]

#: What a cell shows when its row has no value for the column.
MISSING = "-"


def _missing(value: object) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


@dataclass(frozen=True)
class Column:
    """One column of a table.

    Attributes
    ----------
    header : str
        Header, with the unit where there is one.
    cell : callable
        ``cell(row) -> str``, the formatted cell of a row dict.
    left : bool
        Left-aligned (names) rather than right-aligned (numbers).
    """

    header: str
    cell: Callable[[dict], str]
    left: bool = False


def number(key: str, spec: str) -> Callable[[dict], str]:
    """Cells of ``row[key]`` formatted with ``spec`` (e.g. ``".3f"``), "-" when absent."""
    def cell(row: dict) -> str:
        value = row.get(key)
        return MISSING if _missing(value) else format(value, spec)
    return cell


def text(key: str) -> Callable[[dict], str]:
    """Cells of ``row[key]`` as they are, "-" when absent or empty."""
    def cell(row: dict) -> str:
        value = row.get(key)
        return MISSING if _missing(value) or value == "" else str(value)
    return cell


def mean_sd(mean: str, sd: str, spec: str, sd_spec: str = ".1e") -> Callable[[dict], str]:
    """Cells ``mean ± sd``; the mean alone where the row has no spread."""
    def cell(row: dict) -> str:
        value, spread = row.get(mean), row.get(sd)
        if _missing(value):
            return MISSING
        if _missing(spread):
            return format(value, spec)
        return f"{value:{spec}} ± {spread:{sd_spec}}"
    return cell


def reached(label: str) -> Callable[[dict], str]:
    """Cells ``median evaluations (seeds that got there)`` of ``evals_to_<label>``."""
    def cell(row: dict) -> str:
        seeds = row.get(f"reached_{label}")
        if _missing(seeds) or seeds in ("", "-"):
            return MISSING
        evaluations = row.get(f"evals_to_{label}")
        return f"{'never' if _missing(evaluations) else evaluations} ({seeds})"
    return cell


def comparison_columns(gain_names: Sequence[str]) -> list[Column]:
    """Columns of the first table (static gains on the held-out test drives)."""
    return [
        Column("optimizer", text("optimizer"), left=True),
        # Seven digits: on this problem good gains differ in the fifth.
        Column("test penalty (mean ± sd)", mean_sd("test_penalty_mean", "test_penalty_std",
                                                   ".7g")),
        Column("rel. RMS %", number("relative_rms_pct", ".3f")),
        Column("IRI err %", number("iri_error_pct", ".2f")),
        Column("freq. penalty", number("frequency_penalty", ".3g")),
        Column("train penalty", number("train_penalty_mean", ".7g")),
        Column("evals", number("evaluations", "d")),
        Column(f"evals to {NEAR_BEST:.0%}", reached("1pct")),
        Column(f"evals to {VERY_NEAR_BEST:.1%}", reached("0.1pct")),
        Column("wall s", number("wall_time_s", ".2f")),
        *(Column(name, number(name, ".4g")) for name in gain_names),
        Column("at bounds", text("at_bounds")),
    ]


#: Columns of the second table (every method on the held-out changing drives).
ADAPTIVE_COLUMNS: list[Column] = [
    Column("optimizer", text("optimizer"), left=True),
    Column("mode", text("mode"), left=True),
    Column("window penalty (mean ± sd)", mean_sd("window_penalty_mean", "window_penalty_std",
                                                 ".5g")),
    Column("rel. RMS %", number("relative_rms_pct", ".2f")),
    Column("unstable drives", number("unstable_drives", "d")),
]


def format_rows(rows: Sequence[dict], columns: Sequence[Column],
                markdown: bool = False) -> str:
    """``rows`` as aligned text columns (names left, numbers right) or a Markdown table."""
    header = [c.header for c in columns]
    lines = [[c.cell(row) for c in columns] for row in rows]
    if markdown:
        out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        out += ["| " + " | ".join(cells) + " |" for cells in lines]
        return "\n".join(out)
    widths = [max(len(h), *(len(cells[i]) for cells in lines)) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" if c.left else f"{{:>{w}}}"
                    for c, w in zip(columns, widths, strict=True))
    return "\n".join([fmt.format(*header), fmt.format(*("-" * w for w in widths)),
                      *(fmt.format(*cells) for cells in lines)])


def format_table(comparison: Comparison, markdown: bool = False) -> str:
    """The first table as aligned text, or as a Markdown table."""
    return format_rows(comparison.rows(), comparison_columns(comparison.settings.bounds.names),
                       markdown)


def format_adaptive_table(comparison: Comparison, markdown: bool = False) -> str:
    """The second table (held-out changing drives) as aligned text or Markdown."""
    return format_rows(comparison.adaptive_rows(), ADAPTIVE_COLUMNS, markdown)


def write_rows(path: Path, rows: Sequence[dict]) -> Path:
    """``rows`` as a CSV with a header of every key any row has; returns ``path``.

    Values are written as they are (full precision); a key a row lacks is left empty.
    """
    fieldnames = list(dict.fromkeys(key for row in rows for key in row))
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fieldnames)
        writer.writeheader()
        writer.writerows(rows)
    return path


def write_tables(comparison: Comparison, out: Path) -> list[Path]:
    """``comparison.csv``, ``comparison.md``, ``adaptive.csv`` and ``runs.csv`` (one row per
    run) in ``out``."""
    table_csv = write_rows(out / "comparison.csv", comparison.rows())
    table_md = out / "comparison.md"
    table_md.write_text("# Optimiser comparison\n\n" + format_table(comparison, markdown=True)
                        + "\n\n" + caption(comparison) + "\n\n"
                        + "## Held-out changing drives\n\n"
                        + format_adaptive_table(comparison, markdown=True)
                        + "\n\n" + adaptive_caption(comparison) + "\n")
    adaptive_csv = write_rows(out / "adaptive.csv", comparison.adaptive_rows())
    runs_csv = write_rows(out / "runs.csv", comparison.run_rows())
    return [table_csv, table_md, adaptive_csv, runs_csv]
