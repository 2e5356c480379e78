"""``report.html``: the comparison on one page, opened from disk in any browser.

One self-contained HTML file beside the files it shows: both tables with every column,
their captions, and every figure, linked by relative path (``<img src="convergence.png">``),
so the directory can be moved or zipped whole. No script or style is fetched from anywhere;
a few lines of inline script only mark each figure as loaded (``data-loaded``) for checks.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from optimizers.reporting.captions import adaptive_caption, caption
from optimizers.reporting.tables import ADAPTIVE_COLUMNS, Column, comparison_columns
from optimizers.structures import export_choice

if TYPE_CHECKING:
    from optimizers.comparison import Comparison

__all__ = ["FIGURE_CAPTIONS", "html_table", "write_page"]

#: What each figure shows, under it on the page (by file name).
FIGURE_CAPTIONS = {
    "convergence.png": "Convergence: how far above the best training penalty of all runs "
                       "each method's best so far is, against penalty evaluations (log "
                       "axis; median over seeds bold, each seed thin). Methods whose runs "
                       "are the same searches share a line, named 'a = b' (schedule's and "
                       "rl's base gains are nelder-mead's runs).",
    "recovery.png": "The winner's recovered road against the true one on a held-out test "
                    "drive (both high-passed), over a few seconds, with the error below.",
    "frequency_response.png": "Road to recovered road on the nominal car for each method's "
                              "best gains, the winner bold; the ideal is 1.",
    "adaptive.png": "The gains the adaptive policy chooses on a held-out changing drive, "
                    "with the road class (shaded) and speed behind them, against the best "
                    "static gains held constant.",
}

_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 72rem; margin: 1.5rem auto;
       padding: 0 1rem; color: #222; line-height: 1.4; }
table { border-collapse: collapse; font-size: 0.85rem; margin: 0.5rem 0; }
th, td { border-bottom: 1px solid #ddd; padding: 0.2rem 0.5rem; }
th { background: #f3f3f3; vertical-align: bottom; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.scroll { overflow-x: auto; }
p.caption { font-size: 0.9rem; color: #444; }
figure { margin: 1.5rem 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 0.9rem; color: #444; }
"""

#: Marks every figure as loaded or not (for a headless browser's check; harmless else).
_SCRIPT = """
window.addEventListener("load", function () {
  var images = document.querySelectorAll("img");
  var loaded = 0;
  images.forEach(function (img) {
    var ok = img.complete && img.naturalWidth > 0;
    img.setAttribute("data-loaded", ok ? "yes" : "no");
    if (ok) { loaded += 1; }
  });
  document.body.setAttribute("data-figures-loaded", loaded + "/" + images.length);
});
"""


def html_table(rows: Sequence[dict], columns: Sequence[Column]) -> str:
    """``rows`` as an HTML table of ``columns`` (every column; names left, numbers right)."""
    head = "".join(f"<th>{html.escape(c.header)}</th>" for c in columns)
    body = []
    for row in rows:
        cells = "".join(f"<td{'' if c.left else ' class=num'}>{html.escape(c.cell(row))}</td>"
                        for c in columns)
        body.append(f"<tr>{cells}</tr>")
    return (f"<div class=scroll><table><thead><tr>{head}</tr></thead><tbody>"
            + "".join(body) + "</tbody></table></div>")


def write_page(comparison: Comparison, out: Path, figures: Sequence[Path],
               files: Sequence[Path] = ()) -> Path:
    """Write ``out/report.html`` naming every figure in ``figures`` and linking ``files``
    (tables as CSV and Markdown); returns its path."""
    out = Path(out)
    s = comparison.settings
    parts = [
        "<!DOCTYPE html>", "<html lang=en><head><meta charset=utf-8>",
        "<meta name=viewport content='width=device-width, initial-scale=1'>",
        "<title>Optimiser comparison</title>", f"<style>{_STYLE}</style>",
        f"<script>{_SCRIPT}</script></head><body>",
        "<h1>Optimiser comparison</h1>",
        f"<p>{len(comparison.runs)} optimisers x {len(comparison.seeds)} seeds, budget "
        f"{comparison.budget} penalty evaluations, sensors {html.escape(s.sensors)}, plant "
        f"{html.escape(s.plant)}; ran in {comparison.wall_time:.1f} s. Winner (lowest mean "
        f"test penalty): <strong>{html.escape(comparison.winner)}</strong>."
        + (f" --export writes <strong>{html.escape(export_choice(comparison.structures).row.name)}"
           f"</strong> (the structure that serves an unseen car best: see the caption)."
           if comparison.structures is not None else "") + "</p>",
        "<h2>Held-out test drives</h2>",
        html_table(comparison.rows(), comparison_columns(s.bounds.names)),
        f"<p class=caption>{html.escape(caption(comparison))}</p>",
        "<h2>Held-out changing drives</h2>",
        html_table(comparison.adaptive_rows(), ADAPTIVE_COLUMNS),
        f"<p class=caption>{html.escape(adaptive_caption(comparison))}</p>",
        "<h2>Figures</h2>",
    ]
    for figure in figures:
        name = Path(figure).name
        text = FIGURE_CAPTIONS.get(name, name)
        parts.append(f"<figure><img src='{html.escape(name)}' alt='{html.escape(text)}'>"
                     f"<figcaption>{html.escape(text)} ({html.escape(name)})</figcaption>"
                     f"</figure>")
    if files:
        links = ", ".join(f"<a href='{html.escape(Path(f).name)}'>{html.escape(Path(f).name)}"
                          f"</a>" for f in files)
        parts.append(f"<p>Every column at full precision: {links}.</p>")
    parts.append("</body></html>")
    path = out / "report.html"
    path.write_text("\n".join(parts) + "\n", encoding="utf-8")
    return path
