"""What ``python -m optimizers.compare`` shows and writes: tables, captions, figures.

* :mod:`optimizers.reporting.tables` -- the columns of both tables, as text, Markdown, CSV;
* :mod:`optimizers.reporting.captions` -- the captions under them;
* :mod:`optimizers.reporting.figures` -- the figures (matplotlib, imported only to draw).

:func:`write_report` writes all of it to a directory.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from optimizers.reporting.captions import adaptive_caption, adaptive_verdict, caption
from optimizers.reporting.tables import format_adaptive_table, format_table, write_tables

if TYPE_CHECKING:
    from optimizers.comparison import Comparison

__all__ = [
    "adaptive_caption",
    "adaptive_verdict",
    "caption",
    "format_adaptive_table",
    "format_table",
    "write_report",
    "write_tables",
]


def write_report(comparison: Comparison, out: Path) -> list[Path]:
    """The tables and figures of ``comparison`` in ``out`` (created); the paths written."""
    from optimizers.reporting.figures import write_figures  # matplotlib only to draw

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return write_tables(comparison, out) + write_figures(comparison, out)
