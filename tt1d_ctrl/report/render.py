"""A small document model rendered to Markdown and to self-contained HTML.

A report is a list of blocks (:class:`Heading`, :class:`Text`, :class:`Table`,
:class:`Image`, :class:`Markdown`). :func:`to_markdown` writes them as GitHub
Markdown (figures as relative links, maths in ``$$`` blocks); :func:`to_html` writes
one HTML file with the figures embedded as base64 PNG and no external resource at
all. Maths is converted to presentation MathML (latex2mathml, offline), which
current browsers render natively with no script, so that the file opens anywhere;
``report.md`` keeps the LaTeX, which renders where Markdown maths is supported.

Inline markup in text and cells: ``code`` spans and ``**bold**`` only.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Heading", "Image", "Markdown", "Table", "Text", "to_html", "to_markdown"]


@dataclass(frozen=True, slots=True)
class Heading:
    """A heading of ``level`` 1-6."""

    level: int
    text: str


@dataclass(frozen=True, slots=True)
class Text:
    """A paragraph (inline markup allowed)."""

    text: str


@dataclass(frozen=True, slots=True)
class Table:
    """A table: ``header`` cells and ``rows`` of cells (strings)."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True, slots=True)
class Image:
    """A PNG figure ``file`` (relative to the report folder) and its caption."""

    file: str
    caption: str


@dataclass(frozen=True, slots=True)
class Markdown:
    """A Markdown fragment (headings shifted down by ``shift`` levels).

    Supports what ``reports/derivations.md`` uses: ``#`` headings, ``- `` lists,
    ``$$`` display maths, paragraphs and inline ``code``.
    """

    text: str
    shift: int = 0


Block = Heading | Text | Table | Image | Markdown


def _cell_md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _shift_headings(text: str, shift: int) -> str:
    return re.sub(
        r"(?m)^(#{1,6}) ", lambda m: "#" * min(6, len(m[1]) + shift) + " ", text
    )


def to_markdown(blocks: list[Block]) -> str:
    """The blocks as GitHub Markdown.

    Parameters
    ----------
    blocks : list of Block
        The document, in order.

    Returns
    -------
    str
        The Markdown text, blocks separated by blank lines, ending with a newline;
        images are relative links to their files.
    """
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"{'#' * b.level} {b.text}")
        elif isinstance(b, Text):
            out.append(b.text)
        elif isinstance(b, Table):
            out.append("| " + " | ".join(_cell_md(c) for c in b.header) + " |")
            out[-1] += "\n|" + "---|" * len(b.header)
            for r in b.rows:
                out[-1] += "\n| " + " | ".join(_cell_md(c) for c in r) + " |"
        elif isinstance(b, Image):
            out.append(f"![{b.caption}]({b.file})\n\n*{b.caption}*")
        else:
            out.append(_shift_headings(b.text.strip(), b.shift))
    return "\n\n".join(out) + "\n"


def _inline(text: str) -> str:
    """Escape ``text`` for HTML and apply the inline markup."""
    parts = re.split(r"(`[^`]*`)", text)
    out = []
    for p in parts:
        if p.startswith("`") and p.endswith("`") and len(p) >= 2:
            out.append(f"<code>{html.escape(p[1:-1])}</code>")
        else:
            e = html.escape(p)
            out.append(re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", e))
    t = "".join(out)
    t = t.replace("<strong>PASS</strong>", '<strong class="pass">PASS</strong>')
    return t.replace("<strong>FAIL</strong>", '<strong class="fail">FAIL</strong>')


def _math_html(tex: str) -> str:
    """Display maths as presentation MathML, which browsers render without a script.

    The LaTeX comes from sympy's printer (``tt1d derive``); latex2mathml converts it
    offline. A formula it cannot convert is shown as its LaTeX source, marked so.
    """
    from latex2mathml.converter import convert

    try:
        mathml = convert(tex.strip(), display="block")
    except Exception:  # any converter failure: show the source
        return f'<pre class="math latex">\\[{html.escape(tex)}\\]</pre>'
    return f'<div class="math">{mathml}</div>'


def _markdown_html(text: str, shift: int) -> str:
    """HTML of the Markdown subset of :class:`Markdown`."""
    out: list[str] = []
    para: list[str] = []
    items: list[str] = []

    def flush() -> None:
        if para:
            out.append(f"<p>{_inline(' '.join(para))}</p>")
            para.clear()
        if items:
            out.append(
                "<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in items) + "</ul>"
            )
            items.clear()

    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(#{1,6}) (.*)$", line)
        if line.strip() == "$$":
            flush()
            j = i + 1
            while j < len(lines) and lines[j].strip() != "$$":
                j += 1
            tex = "\n".join(lines[i + 1 : j])
            out.append(_math_html(tex))
            i = j + 1
            continue
        if m:
            flush()
            level = min(6, len(m[1]) + shift)
            out.append(f"<h{level}>{_inline(m[2])}</h{level}>")
        elif line.startswith("- "):
            if para:
                flush()
            items.append(line[2:])
        elif not line.strip():
            flush()
        elif items:
            items[-1] += " " + line.strip()
        else:
            para.append(line.strip())
        i += 1
    flush()
    return "\n".join(out)


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 62rem; margin: 2rem auto;
       padding: 0 1rem; line-height: 1.45; color: #222; }
table { border-collapse: collapse; margin: 0.6rem 0 1rem; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.5rem; vertical-align: top;
         text-align: left; }
th { background: #f2f2f2; }
figure { margin: 1rem 0; } figure img { max-width: 100%; }
figcaption { font-size: 0.9rem; color: #444; }
code { background: #f4f4f4; padding: 0 0.2rem; }
pre.math { background: #fafafa; border: 1px solid #eee; padding: 0.5rem;
           white-space: pre-wrap; word-break: break-all; font-size: 0.75rem; }
div.math { overflow-x: auto; margin: 0.5rem 0; }
strong.pass { color: #176d1b; } strong.fail { color: #b00020; }
"""


def to_html(blocks: list[Block], folder: Path, title: str) -> str:
    """The blocks as one HTML page; :class:`Image` files (in ``folder``) embedded.

    Parameters
    ----------
    blocks : list of Block
        The document, in order.
    folder : pathlib.Path
        Folder the :class:`Image` file names are relative to; each PNG is read and
        embedded as base64.
    title : str
        The page title (escaped).

    Returns
    -------
    str
        A self-contained HTML page, ending with a newline.
    """
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
    ]
    for b in blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{_inline(b.text)}</h{b.level}>")
        elif isinstance(b, Text):
            out.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Table):
            head = "".join(f"<th>{_inline(c)}</th>" for c in b.header)
            body = "".join(
                "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>"
                for r in b.rows
            )
            out.append(
                f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
            )
        elif isinstance(b, Image):
            data = base64.b64encode((folder / b.file).read_bytes()).decode("ascii")
            out.append(
                f'<figure><img alt="{html.escape(b.caption)}" '
                f'src="data:image/png;base64,{data}">'
                f"<figcaption>{_inline(b.caption)}</figcaption></figure>"
            )
        else:
            out.append(_markdown_html(b.text, b.shift))
    out.append("</body></html>")
    return "\n".join(out) + "\n"
