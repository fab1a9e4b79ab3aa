"""The report's HTML: one self-contained page (figures embedded as base64 PNG) rendered from
the report's own Markdown constructs: headings, tables, images, emphasis and bold, quotes,
and the ``<details>``/``<summary>`` blocks that fold each track's details away.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

#: Raw HTML lines of the Markdown passed through as they are (the folding blocks).
RAW_HTML = re.compile(r"^</?(details|summary)>|^<summary>.*</summary>$")
BOLD = re.compile(r"\*\*(.+?)\*\*")
STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
    "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;"
    "font-size:13px}img{max-width:min(100%,900px)}blockquote{color:#a40}"
    "details{border:1px solid #ddd;padding:0.3em 0.8em;margin:0.4em 0}"
    "summary{cursor:pointer;font-weight:bold}"
)


def _inline(text: str) -> str:
    return BOLD.sub(r"<strong>\1</strong>", html.escape(text))


def render_html(md: str, base_dir: str | Path | None = None) -> str:
    """The HTML page of the report's Markdown ``md``; relative figure links are read from
    ``base_dir`` (the report's folder)."""
    base = Path(base_dir) if base_dir is not None else Path(".")
    out = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>asvsim report</title>",
        f"<style>{STYLE}</style></head><body>",
    ]
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
            else:
                out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if RAW_HTML.match(line):
            out.append(line)
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line[level:].strip())}</h{level}>")
        elif line.startswith("!["):
            cap, src = line[2:].split("](", 1)
            data = base64.b64encode((base / src.rstrip(")")).read_bytes()).decode()
            out.append(f"<img alt='{html.escape(cap)}' src='data:image/png;base64,{data}'>")
        elif line.startswith("> "):
            out.append(f"<blockquote>{_inline(line[2:])}</blockquote>")
        elif line.startswith("*") and line.endswith("*") and not line.startswith("**"):
            out.append(f"<p><em>{html.escape(line.strip('*'))}</em></p>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    if in_table:
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
