"""A report said once, as blocks, and written twice: DIR/report.md and a self-contained DIR/report.html.

The experiment report and the tuning report each give a list of blocks, tuples whose first item
names the kind: ``("h1" | "h2", text)``; ``("p", text)``, a paragraph whose lines that start
``"- "`` are a list (``**bold**`` and ```code``` are kept in the HTML too); ``("md", text)``, a
paragraph of the Markdown only; ``("table", rows)``, strings, the first row the header;
``("figure", path, caption)``, a PNG linked from the Markdown and inline (base64) in the HTML;
``("section", id, blocks)``, blocks under an anchor of the HTML.
"""

from __future__ import annotations

import base64
import html
import itertools
from pathlib import Path
from typing import Any

from lunar_dqn.io import rundir

Block = tuple[Any, ...]

STYLE = ("body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
         "table{border-collapse:collapse;font-size:0.85em;margin:1em 0}"
         "th,td{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}"
         "th:first-child,td:first-child{text-align:left}img{max-width:100%}"
         "figcaption{font-size:0.85em;color:#555}")
# lets a headless browser report whether every figure decoded
SCRIPT = ("window.addEventListener('load',function(){var i=Array.prototype.slice.call(document.images);"
          "var ok=i.filter(function(x){return x.complete&&x.naturalWidth>0;}).length;"
          "document.body.setAttribute('data-figures-loaded',ok+'/'+i.length);});")


def write(folder: Path, title: str, blocks: list[Block]) -> dict[str, Path]:
    """Write ``folder``/report.md and ``folder``/report.html (titled ``title``); return their paths
    ``{"markdown", "html"}``."""
    paths = {"markdown": folder / "report.md", "html": folder / "report.html"}
    rundir.write_atomic(paths["markdown"], markdown(blocks, folder).encode())
    rundir.write_atomic(paths["html"], html_page(title, blocks).encode())
    return paths


def markdown(blocks: list[Block], folder: Path) -> str:
    """The blocks as Markdown, a blank line between two; figures linked relative to ``folder``."""
    return "\n\n".join(_markdown(block, folder) for block in blocks) + "\n"


def _markdown(block: Block, folder: Path) -> str:
    match block:
        case ("h1" | "h2" as tag, text):
            return f"{'#' * int(tag[1])} {text}"
        case ("p" | "md", text):
            return text
        case ("table", [head, *rows]):
            return "\n".join(["| " + " | ".join(head) + " |", "|" + "|".join(" --- " for _ in head) + "|"]
                             + ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows])
        case ("figure", path, caption):
            return f"![{caption}]({path.relative_to(folder).as_posix()})\n\n*{caption}*"
        case ("section", _, blocks):
            return "\n\n".join(_markdown(b, folder) for b in blocks)
    raise ValueError(f"not a report block: {block!r}")


def html_page(title: str, blocks: list[Block]) -> str:
    """The blocks as one HTML file, figures inline: the page is all there is to send."""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{STYLE}</style></head><body>\n{_body(blocks)}\n<script>{SCRIPT}</script>\n</body></html>\n")


def _body(blocks: list[Block]) -> str:
    return "\n".join(filter(None, map(_html, blocks)))


def _html(block: Block) -> str:
    esc = html.escape
    match block:
        case ("h1" | "h2" as tag, text):
            return f"<{tag}>{esc(text)}</{tag}>"
        case ("p", text):
            groups = itertools.groupby(text.split("\n"), key=lambda line: line.startswith("- "))
            return "\n".join("<ul>" + "".join(f"<li>{inline(line[2:])}</li>" for line in group) + "</ul>" if listed
                             else "\n".join(f"<p>{inline(line)}</p>" for line in group) for listed, group in groups)
        case ("md", _):
            return ""
        case ("table", [head, *rows]):
            cells = ["".join(f"<td>{esc(c)}</td>" for c in row) for row in rows]
            return (f"<table><thead><tr>{''.join(f'<th>{esc(h)}</th>' for h in head)}</tr></thead><tbody>"
                    + "".join(f"<tr>{row}</tr>" for row in cells) + "</tbody></table>")
        case ("figure", path, caption):
            data = base64.b64encode(path.read_bytes()).decode()
            return (f'<figure><img src="data:image/png;base64,{data}" alt="{esc(caption)}">'
                    f"<figcaption>{esc(caption)}</figcaption></figure>")
        case ("section", name, blocks):
            return f'<section id="{esc(name)}">{_body(blocks)}</section>'
    raise ValueError(f"not a report block: {block!r}")


def inline(text: str) -> str:
    """Markdown ``**bold**`` → ``<b>``, ```code``` → ``<code>``, everything escaped."""
    text = html.escape(text)
    for mark, tag in (("**", "b"), ("`", "code")):
        text = "".join(f"<{tag}>{p}</{tag}>" if i % 2 else p for i, p in enumerate(text.split(mark)))
    return text
