"""trace.md: each moment with its decision, rationale and numbers; verdicts; escaping."""

from __future__ import annotations

import re

from sffaudit.report.trace_md import md_escape, render_trace


def test_md_escape_neutralises_markup():
    s = md_escape("a|b *c* [x](http://y) <b>\nnext `code` _u_ &amp;")
    assert "\n" not in s
    for raw in ("|", "*", "[", "]", "(", ")", "<", ">", "`", "_", "&"):
        assert all(s[i - 1] == "\\" for i, ch in enumerate(s) if ch == raw)


def test_trace_lists_every_moment_and_verdict(result):
    text = render_trace(result)
    headings = re.findall(r"^### (\d+)\. step (\d+) \(t = ([\d.]+) s\): (\S+)", text, re.M)
    assert [int(h[1]) for h in headings] == [m["step"] for m in result.moments]
    assert [h[3] for h in headings] == [m["why"].replace("_", "\\_") for m in result.moments]
    assert text.count("- **decision:**") == len(result.moments)
    assert "chosen accel \\-6 m/s²" in text or "chosen accel -6 m/s²" in text
    assert f"| {md_escape('ego max ρ [m²·s]')} |" in text  # readable, with its unit
    (row,) = [ln for ln in text.splitlines() if ln.startswith("| 200 |")]
    assert "active\\_front" in row and "0 \\(step 180\\)" in row


def test_trace_never_contains_raw_html(result):
    text = render_trace(result)
    assert "<script>" not in text
    assert "\\<script\\>alert\\(1\\)\\</script\\>" in text
