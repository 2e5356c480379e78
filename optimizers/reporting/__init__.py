"""What ``python -m optimizers.compare`` shows and writes: tables, captions, figures.

* :mod:`optimizers.reporting.tables` -- the columns of both tables, as text, Markdown, CSV;
* :mod:`optimizers.reporting.captions` -- the captions under them;
* :mod:`optimizers.reporting.figures` -- the figures (matplotlib, imported only to draw);
* :mod:`optimizers.reporting.page` -- ``report.html``, all of it on one page.

:func:`write_report` writes all of it to a directory.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from optimizers.reporting.captions import adaptive_caption, adaptive_verdict, caption, wrapped
from optimizers.reporting.page import write_page
from optimizers.reporting.tables import format_adaptive_table, format_table, write_tables
from road_env.progress import Plan

if TYPE_CHECKING:
    from optimizers.comparison import Comparison

__all__ = [
    "adaptive_caption",
    "adaptive_verdict",
    "caption",
    "format_adaptive_table",
    "format_table",
    "wrapped",
    "write_report",
    "write_tables",
]


def write_report(comparison: Comparison, out: Path, plan: Plan | None = None) -> list[Path]:
    """The tables, figures and ``report.html`` of ``comparison`` in ``out`` (created);
    the paths written, the page last.

    ``plan`` (:func:`optimizers.compare.plan_comparison`) shows the progress: one stage
    of kind ``"tables"``, one ``"figure"`` per figure, one ``"page"``.
    """
    from optimizers.reporting.figures import write_figures  # matplotlib only to draw

    plan = plan or Plan([], quiet=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with plan.stage("tables", "tables"):
        tables = write_tables(comparison, out)
    figures = write_figures(comparison, out, plan)
    with plan.stage("page", "report page"):
        page = write_page(comparison, out, figures, tables)
    return [*tables, *figures, page]
