"""A small document model — headings, paragraphs, lists, tables, images — rendered to Markdown
and to self-contained HTML, shared by the simulation report and the real-image study."""

from __future__ import annotations

import html
import math
import re


def fmt_number(x, digits=3):
    """A statistic for a table: n/a for missing or non-finite values, fixed or scientific."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if x == 0:
        return "0"
    if abs(x) >= 1000:
        return f"{x:.0f}"
    if abs(x) < 10**-digits:
        return f"{x:.2e}"
    return f"{x:.{digits}f}"


class Doc:
    """Blocks of a report; ``markdown()`` and ``html(title)`` render them."""

    def __init__(self):
        self.blocks = []

    def h(self, level, text, anchor=None):
        self.blocks.append(("h", level, text, anchor))

    def p(self, text):
        self.blocks.append(("p", text))

    def ul(self, items):
        self.blocks.append(("ul", list(items)))

    def table(self, header, rows):
        self.blocks.append(("table", list(header), [list(r) for r in rows]))

    def img(self, src, alt):
        self.blocks.append(("img", src, alt))

    def markdown(self):
        out = []
        for b in self.blocks:
            if b[0] == "h":
                out.append("#" * b[1] + " " + b[2])
            elif b[0] == "p":
                out.append(b[1])
            elif b[0] == "ul":
                out.append("\n".join(f"- {x}" for x in b[1]))
            elif b[0] == "table":

                def cell(x):
                    return str(x).replace("|", "\\|").replace("\n", " ")

                lines = ["| " + " | ".join(cell(x) for x in b[1]) + " |", "|" + "---|" * len(b[1])]
                lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in b[2]]
                out.append("\n".join(lines))
            elif b[0] == "img":
                out.append(f"![{b[2]}]({b[1]})")
        return "\n\n".join(out) + "\n"

    def html(self, title):
        def inline(s):
            s = html.escape(str(s))
            s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
            s = re.sub(r"`(.+?)`", r"<code>\1</code>", s)
            s = re.sub(r"\[([^\]]+)\]\(#([\w-]+)\)", r'<a href="#\2">\1</a>', s)
            # Links to other reports: their HTML twin (X.md -> X.html).
            return re.sub(
                r"\[([^\]]+)\]\(([\w./-]+?)(\.md)?\)",
                lambda m: f'<a href="{m.group(2)}{".html" if m.group(3) else ""}">{m.group(1)}</a>',
                s,
            )

        body = []
        for b in self.blocks:
            if b[0] == "h":
                aid = b[3] or re.sub(r"[^a-z0-9]+", "-", b[2].lower()).strip("-")
                body.append(f'<h{b[1]} id="{aid}">{inline(b[2])}</h{b[1]}>')
            elif b[0] == "p":
                body.append(f"<p>{inline(b[1])}</p>")
            elif b[0] == "ul":
                body.append("<ul>" + "".join(f"<li>{inline(x)}</li>" for x in b[1]) + "</ul>")
            elif b[0] == "table":
                head = "".join(f"<th>{inline(x)}</th>" for x in b[1])
                rows = "".join("<tr>" + "".join(f"<td>{inline(x)}</td>" for x in r) + "</tr>" for r in b[2])
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif b[0] == "img":
                body.append(
                    f'<figure><img src="{html.escape(b[1])}" alt="{html.escape(b[2])}">'
                    f"<figcaption>{inline(b[2])}</figcaption></figure>"
                )
        style = (
            "body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;line-height:1.4}"
            "table{border-collapse:collapse;margin:1em 0;font-size:13px}td,th{border:1px solid #ccc;"
            "padding:3px 7px;text-align:right}th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}"
            "img{max-width:100%}figure{margin:1em 0}figcaption{color:#555;font-size:13px}"
        )
        return (
            f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
        )
