"""report.html: self-contained, every log string escaped, the reviewer's sections present."""

from __future__ import annotations

import base64
import re
from html.parser import HTMLParser

from sffaudit.report.synthetic import HOSTILE

ESCAPED = "&lt;script&gt;alert(1)&lt;/script&gt;"


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def _page(report_dir):
    out, _ = report_dir
    return (out / "report.html").read_text(encoding="utf-8")


def test_log_strings_are_escaped_never_raw(report_dir):
    page = _page(report_dir)
    assert "<script" not in page.lower()
    assert HOSTILE not in page
    # rationale, detail, verdict, policy param key and value, scenario value, consistency note
    assert page.count(ESCAPED) >= 8
    parser = _Collect()
    parser.feed(page)
    assert not any(tag == "script" for tag, _ in parser.tags)
    assert HOSTILE in "".join(parser.text)  # the text a reader sees is the original string


def test_page_is_self_contained(report_dir):
    page = _page(report_dir)
    parser = _Collect()
    parser.feed(page)
    assert not re.search(r"(src|href)\s*=\s*['\"]?(https?:|//)", page)
    assert "url(" not in page and "@import" not in page
    imgs = [attrs["src"] for tag, attrs in parser.tags if tag == "img"]
    assert len(imgs) >= 4  # timeline + one scene per moment
    for src in imgs:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [t for t, a in parser.tags if t in ("link", "iframe", "object", "embed")]


def test_sections_and_identity(report_dir, result):
    page = _page(report_dir)
    for section in (
        "kpis",
        "identity",
        "parameters",
        "timeline",
        "blame",
        "trace",
        "consistency",
        "events",
    ):
        assert f"id='{section}'" in page
    assert result.log.sha256 in page
    assert "active_front" in page and "0 (step 180)" in page
    assert "complete log" in page and "TRUNCATED" not in page


def test_invalid_metric_shows_na(report_dir):
    page = _page(report_dir).split("id='metrics'", 1)[1]
    row = re.search(r"<tr><td[^>]*>min TTC \[s\]</td>(.*?)</tr>", page)
    assert row is not None
    assert ">n/a<" in row.group(1) and ">no<" in row.group(1)
    assert ">min_ttc_s<" in row.group(1)  # the registry's name beside the readable one


def test_truncated_log_has_a_banner(truncated_result, tmp_path):
    from sffaudit.report import write_report

    write_report(truncated_result, tmp_path, rrd=False)
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "class='banner'" in page
    assert "audited up to the recovered step 300 of 600 planned" in page
    trace = (tmp_path / "trace.md").read_text(encoding="utf-8")
    assert "audited up to the recovered step 300 of 600 planned" in trace


def test_interrupted_run_has_a_banner(result):
    import dataclasses

    from sffaudit.report.html_report import render_html

    log = dataclasses.replace(
        result.log,
        interrupted=True,
        complete=False,
        end={"steps_written": 400, "interrupted": True, "reason": "KeyboardInterrupt()"},
    )
    page = render_html(dataclasses.replace(result, log=log), {}, "abc")
    assert "INTERRUPTED RUN: the recording stopped after 400 of 400 planned steps" in page
    assert "KeyboardInterrupt()" in page and "class='pill bad'>INTERRUPTED" in page
