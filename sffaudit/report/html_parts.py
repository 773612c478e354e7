"""HTML building blocks of `report.html`: escaping and tables. Every value goes through `esc`
(html.escape, quotes too) before it reaches the page."""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from typing import Any

from sffaudit.report.fmt import NA, fmt_num


class Html(str):
    """Markup built from escaped parts (a link around an escaped name): `esc` and `table`
    pass it through as it is."""


def esc(value: Any) -> str:
    """HTML-escaped text of any value (quotes too, so it is safe inside attributes); `Html`
    is already markup and is returned unchanged."""
    if isinstance(value, Html):
        return value
    return html.escape(str(value), quote=True)


def kv_table(rows: Iterable[tuple[Any, Any]], header: tuple[str, str] = ("key", "value")) -> str:
    """A two-column table of (key, value) rows, values formatted by `fmt_num`."""
    body = "".join(
        f"<tr><td>{esc(k)}</td><td class='mono'>{esc(fmt_num(v))}</td></tr>" for k, v in rows
    )
    if not body:
        body = "<tr><td colspan='2' class='na'>none recorded</td></tr>"
    return (
        f"<table><thead><tr><th>{esc(header[0])}</th><th>{esc(header[1])}</th></tr></thead>"
        f"<tbody>{body}</tbody></table>"
    )


def table(
    header: Sequence[str], rows: Iterable[Sequence[Any]], num_cols: Iterable[int] = ()
) -> str:
    """A table with `header`; cells of the columns in `num_cols` right-aligned, n/a greyed."""
    nums = set(num_cols)
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for j, v in enumerate(row):
            text = esc(v)
            cls = "num" if j in nums else ""
            if text == NA:
                cls += " na"
            cells.append(f"<td class='{cls.strip()}'>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    if not body:
        body.append(f"<tr><td colspan='{len(header)}' class='na'>none</td></tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
