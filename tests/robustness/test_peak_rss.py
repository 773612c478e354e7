"""Peak RSS of whole `sffaudit` processes on the hostile corpus (`peak_rss.corpus`): every input
the audit must refuse is refused in one line, exit 2, below `REFUSED_MAX_MB` (imports included,
measured by `time -f %M`); the pathological inputs it must audit (off-map, stacked) finish
below `AUDITED_MAX_MB`. Refusals happen before torch loads (about 190 MB of it), which keeps
them far below the bound; an audit loads torch, matplotlib and rerun (see the issue-18 note)."""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.robustness.peak_rss import Case, corpus, measure

REFUSED_MAX_MB = 400.0
"""Bound of a refusal [MB]: measured 250-260 for validation refusals, about 420 for the
1,000-car pile-up (its contact detection runs before the refusal), the issue asks < 500."""
AUDITED_MAX_MB = 900.0
"""Bound of an audit of the corpus's valid pathological logs [MB]: measured 541 (off-map) and
711 (stacked: 382,500 pair-steps with rho > 0) on 2026-12-25; torch, pandas, numba, matplotlib
and rerun alone are about 430 resident. Over the issue's 500 MB, said so in the issue-18 note;
the bound catches a blow-up (the 4 GB off-map projection of finding 13), not the libraries."""

PER_CLASS = 2
"""Cases measured per class in the suite (a fresh process each, 2-10 s): the first two of every
class; every case of the corpus is refused in one line by tests/robustness/test_bounds_*.py, and
`python -m tests.robustness.peak_rss` measures the peak of all of them."""


def _sample(cases: list[Case]) -> list[str]:
    """The names of the first PER_CLASS cases of every class."""
    seen: dict[str, int] = {}
    out = []
    for c in cases:
        seen[c.kind] = seen.get(c.kind, 0) + 1
        if seen[c.kind] <= PER_CLASS:
            out.append(c.name)
    return out


with tempfile.TemporaryDirectory() as _tmp:  # the names only; the files are written per test
    NAMES = _sample(corpus(Path(_tmp)))


@pytest.fixture(scope="module")
def cases() -> Iterator[dict[str, Case]]:
    with tempfile.TemporaryDirectory() as tmp:
        yield {c.name: c for c in corpus(Path(tmp))}


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_corpus_peak_rss(name: str, cases: dict[str, Case]) -> None:
    case = cases[name]
    got = measure(case, timeout_s=300.0)
    if case.kind in ("off-map", "stacked"):
        assert got.code == 0, got
        assert got.peak_mb < AUDITED_MAX_MB, got
        return
    assert got.code == 2 and got.first_line.startswith("sffaudit: error: "), got
    assert "Traceback" not in got.first_line
    limit = 500.0 if case.kind == "pile-up" else REFUSED_MAX_MB
    assert got.peak_mb < limit, got
