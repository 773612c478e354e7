"""The notebook API: `sffaudit.load`, `sffaudit.audit`, short reprs, the long state table, and
an `import sffaudit` that loads neither numba nor pandas nor torch."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import sffaudit

SAMPLE = Path(__file__).resolve().parents[1] / "recordings" / "sample.mcap"


def test_import_is_light():
    code = (
        "import sys, sffaudit; "
        "print(sorted(m for m in ('numba', 'pandas', 'torch') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_audit_and_report_never_load_torch(tmp_path):
    """The audit's forces are forward-mode (`sff.dual`): a whole audit and report of a
    procedure-claims log keeps torch (about 190 MB resident) out of the process."""
    code = (
        "import sys; from sffaudit.cli import main; sys.argv = ['sffaudit', 'audit', "
        f"{str(SAMPLE)!r}, '-o', {str(tmp_path / 'out')!r}]\n"
        "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"
    assert (tmp_path / "out" / "report.html").exists()


def test_load_and_audit_with_short_reprs():
    log = sffaudit.load(SAMPLE)
    text = repr(log)
    assert len(text) < 300 and "sample.mcap" in text and "steps" in text
    long = log.states_long()
    s = log.states
    assert len(long) == int(s.valid.sum())
    assert list(long.columns[:3]) == ["step", "t_s", "id"]
    k, j = np.argwhere(s.valid)[len(long) // 2]
    row = long[(long["step"] == s.steps[k]) & (long["id"] == s.ids[j])]
    assert float(row["x_m"].iloc[0]) == float(s.x[k, j])
    result = sffaudit.audit(log, rss=False)
    text = repr(result)
    assert len(text) < 400 and "AuditResult(sample.mcap" in text
    assert len(result.steps) == s.n_steps


def test_unknown_attribute_is_an_attribute_error():
    try:
        sffaudit.nothing_here  # noqa: B018
    except AttributeError as exc:
        assert "nothing_here" in str(exc)
    else:
        raise AssertionError("expected AttributeError")
