"""A report as a list of blocks, written both as Markdown and as one self-contained HTML file.

Blocks: headings, paragraphs, tables, figures (the HTML embeds each PNG as base64, so the file
has no outside reference). In the HTML a table is as wide as its words, never narrower (no word is
broken: a long name breaks after its ``_``, ``/`` and ``'``, and a ``nowrap`` column's cells not
at all), set smaller from :data:`DENSE_COLUMNS` columns on, and scrolls sideways in its own box when
the page is narrower than that.
"""

from __future__ import annotations

import base64
import html
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from rcmbench.markup import safe_href


@dataclass
class Heading:
    text: str
    level: int = 2


@dataclass
class Paragraph:
    text: str


@dataclass
class Table:
    header: list[str]
    rows: list[list[str]]
    row_class: list[str] = field(default_factory=list)  # optional CSS class per row (e.g. pass/fail)
    nowrap: tuple[int, ...] = ()  # columns whose cells stay on one line (ids, numbers)


@dataclass
class Figure:
    path: Path  # the PNG (absolute, or relative to the working directory)
    caption: str


@dataclass
class Document:
    title: str
    blocks: list = field(default_factory=list)

    def add(self, *blocks) -> "Document":
        self.blocks.extend(blocks)
        return self

    # ------------------------------------------------------------------------------------------
    def markdown(self, root: Path) -> str:
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if isinstance(b, Heading):
                out += ["#" * b.level + " " + b.text, ""]
            elif isinstance(b, Paragraph):
                out += [b.text, ""]
            elif isinstance(b, Table):
                out.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
                out.append("|" + "|".join(" --- " for _ in b.header) + "|")
                out += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in b.rows]
                out.append("")
            elif isinstance(b, Figure):
                rel = Path(os.path.relpath(Path(b.path).resolve(), root.resolve()))
                out += [f"![{b.caption}]({rel.as_posix()})", "", f"*{b.caption}*", ""]
        return "\n".join(out)

    def html(self, root: Path) -> str:
        parts = [
            "<!DOCTYPE html><html><head><meta charset='utf-8'>",
            f"<title>{html.escape(self.title)}</title>",
            "<style>body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
            ".wide{overflow-x:auto;max-width:100%}table{border-collapse:collapse;margin:1em 0;font-size:0.9em}"
            "table.dense{font-size:0.8em}table.dense td,table.dense th{padding:3px 5px}"
            "td.nw{white-space:nowrap}td,th{border:1px solid #ccc;padding:4px 8px;"
            "vertical-align:top}th{background:#f3f3f3}tr.pass td:last-child{background:#dff5df}"
            "tr.fail td:last-child{background:#f9d6d6}figure{margin:1.5em 0}img{max-width:100%}"
            "figcaption{font-size:0.9em;color:#555}code{background:#f3f3f3;padding:0 3px}</style></head><body>",
            f"<h1>{html.escape(self.title)}</h1>",
        ]
        for b in self.blocks:
            if isinstance(b, Heading):
                parts.append(f"<h{b.level}>{html.escape(b.text)}</h{b.level}>")
            elif isinstance(b, Paragraph):
                parts.append(f"<p>{_inline(b.text)}</p>")
            elif isinstance(b, Table):
                dense = " class='dense'" if len(b.header) >= DENSE_COLUMNS else ""
                parts.append(f"<div class='wide'><table{dense}><tr>"
                             + "".join(f"<th>{_breakable(_inline(h))}</th>" for h in b.header) + "</tr>")
                for i, row in enumerate(b.rows):
                    cls = f" class='{b.row_class[i]}'" if i < len(b.row_class) and b.row_class[i] else ""
                    parts.append(f"<tr{cls}>" + "".join(
                        f"<td class='nw'>{_inline(c)}</td>" if j in b.nowrap else f"<td>{_breakable(_inline(c))}</td>"
                        for j, c in enumerate(row)) + "</tr>")
                parts.append("</table></div>")
            elif isinstance(b, Figure):
                p = Path(b.path).resolve()
                data = base64.b64encode(p.read_bytes()).decode("ascii")
                parts.append(
                    f"<figure><img alt='{html.escape(b.caption)}' src='data:image/png;base64,{data}'>"
                    f"<figcaption>{html.escape(b.caption)}</figcaption></figure>"
                )
        parts.append("</body></html>")
        return "\n".join(parts)

    def write(self, md_path: Path, html_path: Path) -> None:
        root = md_path.parent
        md_path.write_text(self.markdown(root))
        html_path.write_text(self.html(root))


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")
_BOLD = re.compile(r"\*\*(.+?)\*\*")


def _inline(text: str) -> str:
    """Escape, then render `code` spans, **bold** and [links](relative/path)."""
    parts = html.escape(str(text), quote=False).split("`")
    out = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    out = _BOLD.sub(r"<strong>\1</strong>", out)
    return _LINK.sub(_link, out)


def _link(m: re.Match) -> str:
    """A [text](target) link, kept only for a relative path or an http(s) address: a ``javascript:`` or
    ``data:`` target (from a run's name, say) stays text."""
    href = safe_href(html.unescape(m.group(2)))
    return m.group(0) if href is None else f'<a href="{html.escape(href)}">{m.group(1)}</a>'


DENSE_COLUMNS = 12  # a table with this many columns is set smaller, to fit a 1000 px window

_TAG_OR_TEXT = re.compile(r"(<[^>]*>)|([^<]+)")
_LONG = re.compile(r"\S{13,}")  # a name this long may break inside; shorter ones (d_pivot, r_max) never


def _breakable(markup: str) -> str:
    """``markup`` with a line-break opportunity (``<wbr>``) after each ``_``, ``/`` and ``'`` of its
    long names (13 characters or more, outside tags), so ``line_vfi_1p0_dt0.001`` wraps where it reads."""
    def text(t: str) -> str:
        return _LONG.sub(lambda m: re.sub(r"([_/'])", r"\1<wbr>", m.group(0)), t)

    return _TAG_OR_TEXT.sub(lambda m: m.group(1) or text(m.group(2)), markup)
