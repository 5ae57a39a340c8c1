"""Static HTML reports: one self-contained page of tables, figures and notes.

The page needs no network and no JavaScript framework: text is escaped, figures are linked by a
path relative to the report (so a run folder can be moved or zipped), the CSS is inline. A few
lines of inline script mark the <body> with ``data-images-loaded="N/M"`` once every image has
loaded (or failed); a headless browser check reads it, a person never sees it.
"""

from __future__ import annotations

import html
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from hullslam import HullSlamError

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #222;
       max-width: 1100px; margin: 2em auto; padding: 0 1em; line-height: 1.45; }
h1 { font-size: 1.6em; border-bottom: 2px solid #ccc; padding-bottom: 0.2em; }
h2 { font-size: 1.25em; margin-top: 1.8em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.7em; }
th { background: #f0f0f0; text-align: left; }
td { font-variant-numeric: tabular-nums; }
tbody tr:nth-child(even) { background: #fafafa; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; }
ul.notes { color: #444; }
"""

# Counts loaded images into <body data-images-loaded="loaded/total">, set when all have settled.
_SCRIPT = """
(function () {
  var imgs = Array.prototype.slice.call(document.images), settled = 0, ok = 0;
  function done() {
    document.body.setAttribute("data-images-loaded", ok + "/" + imgs.length);
  }
  function one(img) {
    settled += 1;
    if (img.complete && img.naturalWidth > 0) { ok += 1; }
    if (settled === imgs.length) { done(); }
  }
  if (imgs.length === 0) { done(); return; }
  imgs.forEach(function (img) {
    if (img.complete) { one(img); }
    else {
      img.addEventListener("load", function () { one(img); });
      img.addEventListener("error", function () { one(img); });
    }
  });
})();
"""


@dataclass(frozen=True)
class Link:
    """A table cell that links to a file (e.g. another report), relative to the report."""

    text: str
    target: Path


@dataclass(frozen=True)
class ReportSection:
    """One section of a report: a heading, an optional table, figures and notes."""

    heading: str
    columns: tuple[str, ...] = ()
    rows: tuple[tuple[str | Link, ...], ...] = ()   # table cells, already formatted
    figures: tuple[Path, ...] = ()           # PNG files; linked relative to the report
    notes: tuple[str, ...] = ()


def _cell(cell: str | Link, report_dir: Path) -> str:
    if isinstance(cell, Link):
        href = Path(os.path.relpath(Path(cell.target).resolve(), report_dir.resolve()))
        return (f'<a href="{html.escape(quote(href.as_posix()), quote=True)}">'
                f"{html.escape(cell.text)}</a>")
    return html.escape(str(cell))


def _table(section: ReportSection, report_dir: Path) -> list[str]:
    if not section.rows:
        return []
    width = len(section.columns) if section.columns else len(section.rows[0])
    for i, row in enumerate(section.rows):
        if len(row) != width:
            raise HullSlamError(f"report section {section.heading!r}: rows[{i}] has "
                                f"{len(row)} cells, expected {width}")
    out = ["<table>"]
    if section.columns:
        out.append("<thead><tr>" + "".join(f"<th>{html.escape(c)}</th>"
                                           for c in section.columns) + "</tr></thead>")
    out.append("<tbody>")
    for row in section.rows:
        out.append("<tr>" + "".join(f"<td>{_cell(c, report_dir)}</td>" for c in row) +
                   "</tr>")
    out.append("</tbody></table>")
    return out


def _figure(figure: Path, report_dir: Path) -> str:
    figure = Path(figure)
    if not figure.is_file():
        raise HullSlamError(f"report figure not found: {figure}")
    href = Path(os.path.relpath(figure.resolve(), report_dir.resolve())).as_posix()
    name = html.escape(figure.stem.replace("_", " "))
    src = html.escape(quote(href), quote=True)
    return (f'<figure><a href="{src}"><img src="{src}" alt="{name}" loading="eager"></a>'
            f"<figcaption>{name}</figcaption></figure>")


def write_html_report(path: Path, title: str, sections: Sequence[ReportSection]) -> Path:
    """Write a static HTML report to ``path`` and return it.

    Figures are file paths as usual (absolute, or relative to the working directory) and must
    exist; they are linked relative to the report, never embedded.

    Raises:
        HullSlamError: a figure file is missing, or a table row has the wrong number of cells.
    """
    path = Path(path)
    report_dir = path.parent
    report_dir.mkdir(parents=True, exist_ok=True)
    body = [f"<h1>{html.escape(title)}</h1>"]
    for section in sections:
        body.append(f"<section><h2>{html.escape(section.heading)}</h2>")
        body.extend(_table(section, report_dir))
        body.extend(_figure(f, report_dir) for f in section.figures)
        if section.notes:
            body.append('<ul class="notes">' + "".join(f"<li>{html.escape(n)}</li>"
                                                       for n in section.notes) + "</ul>")
        body.append("</section>")
    page = "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_CSS}</style>",
        "</head><body>",
        *body,
        f"<script>{_SCRIPT}</script>",
        "</body></html>",
    ])
    path.write_text(page + "\n", encoding="utf-8")
    return path
