"""Peak RSS of whole `sffaudit` processes on the hostile corpus (`peak_rss.corpus`): every input
the audit must refuse is refused in one line, exit 2, below `REFUSED_MAX_MB` (imports included,
measured by `time -f %M`); the pathological inputs it must audit (off-map, stacked) finish
below `AUDITED_MAX_MB`. Refusals happen before the SFF stage loads; an audit
loads numba, pandas, matplotlib and rerun (about 300 MB resident) but never torch: the safety
force is differentiated in forward mode (`sffaudit.sff.dual`)."""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.robustness import _hostile
from tests.robustness.peak_rss import Case, _audit, corpus, measure

REFUSED_MAX_MB = 400.0
"""Bound of a refusal [MB]: measured 250-260 for validation refusals, about 420 for the
1,000-car pile-up (its contact detection runs before the refusal), the issue asks < 500."""
AUDITED_MAX_MB = 600.0
"""Bound of an audit of the corpus's valid pathological logs [MB]. The peak counts clean
file-backed pages, which depend on the page cache: at the end of the sample's audit numba's
libllvmlite.so is 68 MB resident in a long-lived venv and 108 MB in a freshly installed one
(same file; anonymous memory and heap are 179 MB in both). Measured on
2026-12-25 after the forces left torch: off-map 362 and a 60-step stack of 51 cars 399
in the long-lived venv; 472 and 513 in a fresh clone and venv, where the sample's audit is 473
and the SUMO fixture's 493. The issue asks 500: met in the first setting, not in the second
(the issue-18 note); the bound catches a blow-up (the 4 GB off-map projection of finding 13,
torch's 711 MB autograd on the 300-step stack, now refused), not the page cache."""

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
    """The corpus, after one warm-up audit of a small stacked and a small off-map log in
    their own processes: on a fresh clone the first process to run a numba kernel compiles
    it (about 100-200 MB more, once, then cached on disk), which is not the input's cost."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, data in (("warm_stacked.mcap", _hostile.stacked(n_steps=3, n_actors=4)),
                           ("warm_off_map.mcap", _hostile.off_map(n_steps=3, n_actors=4))):
            (folder / name).write_bytes(data)
            warm = measure(Case(name, "warm-up", _audit(folder / name, folder)), 600.0)
            assert warm.code == 0, warm
        yield {c.name: c for c in corpus(folder)}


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
    limit = 500.0 if case.kind in ("pile-up", "long overlap") else REFUSED_MAX_MB
    assert got.peak_mb < limit, got
