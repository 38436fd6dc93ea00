"""Reports: Markdown tables of scores and a plain HTML rendering of the Markdown
subset the reports use (headings, paragraphs, tables, code blocks, pictures)."""

from __future__ import annotations

import html

from .metrics import Scores, format_score, mean_note

__all__ = ["score_table", "markdown_to_html"]


def score_table(rows: dict[str, Scores], first_column: str = "labels") -> list[str]:
    """A Markdown table: per-class IoU, mean precision, recall and IoU (in %);
    ``-`` and a footnote where a score is undefined.

    Examples
    --------
    >>> from drivable.metrics import scores_from_confusion
    >>> import numpy as np
    >>> score_table({"perfect": scores_from_confusion(np.eye(3) * 10)})[2]
    '| perfect | 100.0 | 100.0 | 100.0 | 100.0 | 100.0 | **100.0** |'
    """
    out = [
        f"| {first_column} | unknown IoU | drivable IoU | anomaly IoU | mean precision | mean recall | mean IoU |",
        "|---|---|---|---|---|---|---|",
    ]
    f = lambda v: format_score(v, fmt="{:.1f}")  # noqa: E731
    for name, s in rows.items():
        c = s.classes
        out.append(
            f"| {name} | {f(c['unknown'].iou)} | {f(c['drivable'].iou)} | {f(c['anomaly'].iou)} "
            f"| {f(s.mean.precision)} | {f(s.mean.recall)} | **{f(s.miou)}** |"
        )
    note = mean_note(rows)
    return out + (["", note] if note else [])


def _table_row(line: str) -> str | None:
    cells = [c.strip() for c in line.strip("|").split("|")]
    if set("".join(cells)) <= set("-"):
        return None  # the header separator
    return "<tr>" + "".join(f"<td>{html.escape(c).replace('**', '')}</td>" for c in cells) + "</tr>"


def _block(line: str) -> str:
    if line.startswith("# "):
        return f"<h1>{html.escape(line[2:])}</h1>"
    if line.startswith("## "):
        return f"<h2>{html.escape(line[3:])}</h2>"
    if line.startswith("!["):
        src = line[line.index("(") + 1 : -1]
        return f"<p><img src='{html.escape(src)}' style='max-width:100%'></p>"
    return f"<p>{html.escape(line).replace('`', '')}</p>" if line.strip() else ""


def markdown_to_html(lines: list[str], title: str = "drivable report") -> str:
    """A plain HTML page of a report's Markdown lines.

    Examples
    --------
    >>> "<td>a</td>" in markdown_to_html(["| a | b |", "|---|---|"])
    True
    """
    body: list[str] = []
    in_table = in_pre = False
    for ln in lines:
        if ln.startswith("```"):
            body.append("</pre>" if in_pre else "<pre>")
            in_pre = not in_pre
        elif in_pre:
            body.append(html.escape(ln))
        elif ln.startswith("|"):
            if not in_table:
                body.append("<table border='1' cellpadding='4'>")
                in_table = True
            row = _table_row(ln)
            if row:
                body.append(row)
        else:
            if in_table:
                body.append("</table>")
                in_table = False
            block = _block(ln)
            if block:
                body.append(block)
    if in_table:
        body.append("</table>")
    return f"<!doctype html><meta charset='utf-8'><title>{html.escape(title)}</title>\n" + "\n".join(body) + "\n"
