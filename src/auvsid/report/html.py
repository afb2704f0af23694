"""A self-contained HTML report: figures inlined as SVG, tables, text, configuration.

The page needs nothing but a browser: no scripts, no external style sheets or fonts, every
figure embedded. Build it from blocks:

>>> from auvsid.report.html import Report
>>> rep = Report("Example")
>>> rep.heading("Numbers")
>>> rep.table([{"output": "u", "fit %": 97.512}], caption="Free-run fit")
>>> html = rep.render()
>>> "<table" in html and "97.51" in html
True
"""

from __future__ import annotations

import html as _html
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = ["Report", "figure_svg"]

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1100px; color: #222; line-height: 1.45; padding: 0 1em; }
h1 { border-bottom: 2px solid #246; padding-bottom: .2em; }
h2 { color: #246; margin-top: 2em; border-bottom: 1px solid #ccd; }
h3 { color: #357; }
table { border-collapse: collapse; margin: .8em 0 1.2em; font-size: .92em; }
th, td { border: 1px solid #bbc; padding: .25em .6em; text-align: right; }
th { background: #eef1f6; }
td.text, th.text { text-align: left; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: .3em; }
figure { margin: 1em 0 1.6em; }
figure svg { max-width: 100%; height: auto; }
figcaption { font-size: .9em; color: #444; }
.note { background: #fff7e0; border-left: 4px solid #e0a800; padding: .5em .8em; }
.ok { color: #176117; font-weight: 600; } .miss { color: #a31515; font-weight: 600; }
pre { background: #f5f6f8; padding: .6em; overflow-x: auto; font-size: .85em; }
"""


def figure_svg(fig) -> str:
    """Serialise a matplotlib Figure to an inline ``<svg>`` string (no XML header)."""
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    text = buf.getvalue()
    start = text.find("<svg")
    return text[start:] if start >= 0 else text


def _cell(value) -> tuple[str, str]:
    """(html, css class) of a table cell; floats get 2 decimals, text is left-aligned."""
    if isinstance(value, bool):
        return ("yes" if value else "no"), "text"
    if isinstance(value, float):
        return (f"{value:.2f}" if abs(value) < 1e5 else f"{value:.3g}"), ""
    if isinstance(value, int):
        return str(value), ""
    if value is None:
        return "—", "text"
    return _html.escape(str(value)), "text"


class Report:
    """Accumulates blocks and renders one self-contained HTML page.

    Parameters
    ----------
    title : str
        Page title and top heading.
    """

    def __init__(self, title: str):
        self.title = title
        self._blocks: list[str] = []
        self.n_figures = 0
        self.n_tables = 0

    def heading(self, text: str, level: int = 2, anchor: str | None = None) -> None:
        """Add an ``<h2>`` (or other level) heading."""
        aid = f' id="{_html.escape(anchor)}"' if anchor else ""
        self._blocks.append(f"<h{level}{aid}>{_html.escape(text)}</h{level}>")

    def paragraph(self, text: str, note: bool = False) -> None:
        """Add a paragraph of plain text (escaped); ``note=True`` highlights it."""
        cls = ' class="note"' if note else ""
        self._blocks.append(f"<p{cls}>{_html.escape(text)}</p>")

    def html(self, fragment: str) -> None:
        """Add a trusted HTML fragment as is."""
        self._blocks.append(fragment)

    def table(self, rows: Sequence[Mapping], caption: str | None = None,
              columns: Sequence[str] | None = None, table_id: str | None = None) -> None:
        """Add a table from a list of row mappings (columns from the first row by default)."""
        if not rows:
            raise ValueError("a report table needs at least one row")
        cols = list(columns or rows[0].keys())
        tid = f' id="{_html.escape(table_id)}"' if table_id else ""
        out = [f'<table class="metrics"{tid}>']
        if caption:
            out.append(f"<caption>{_html.escape(caption)}</caption>")
        out.append("<tr>" + "".join(f'<th class="text">{_html.escape(c)}</th>' if i == 0
                                    else f"<th>{_html.escape(c)}</th>"
                                    for i, c in enumerate(cols)) + "</tr>")
        for row in rows:
            cells = []
            for c in cols:
                text, cls = _cell(row.get(c))
                cells.append(f'<td class="{cls}">{text}</td>' if cls else f"<td>{text}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</table>")
        self._blocks.append("\n".join(out))
        self.n_tables += 1

    def figure(self, fig, caption: str = "", figure_id: str | None = None) -> None:
        """Add a matplotlib Figure inlined as SVG."""
        fid = f' id="{_html.escape(figure_id)}"' if figure_id else ""
        self._blocks.append(
            f'<figure class="figure"{fid}>{figure_svg(fig)}'
            f"<figcaption>{_html.escape(caption)}</figcaption></figure>")
        self.n_figures += 1

    def config(self, data: Mapping, caption: str = "Resolved configuration") -> None:
        """Add a JSON dump of a configuration or environment mapping."""
        text = json.dumps(data, indent=2, sort_keys=True, default=str)
        self._blocks.append(f"<h3>{_html.escape(caption)}</h3><pre>{_html.escape(text)}</pre>")

    def render(self) -> str:
        """The whole page as a string."""
        body = "\n".join(self._blocks)
        return (
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_html.escape(self.title)}</title><style>{_CSS}</style></head>\n"
            f"<body><h1>{_html.escape(self.title)}</h1>\n{body}\n</body></html>\n"
        )

    def write(self, path) -> Path:
        """Write the page to ``path`` (via a temporary file, so no half-written report)."""
        path = Path(path)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(self.render(), encoding="utf-8")
        tmp.replace(path)
        return path
