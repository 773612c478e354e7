"""A `run_end` whose `steps_written` is not the number of steps the file holds (finding 2 / 18:
"the close of a recording is either complete or marked interrupted with the true count"): the
reader, `info` (summary path and full walk) and the audit's summary call it interrupted, with
the steps actually read, and keep the claim beside them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sffaudit.cli import main
from sffaudit.log import read
from sffaudit.log.info import info, summary_rows
from tests.robustness import _hostile

N_STEPS = 20


def _claiming(tmp_path: Path, claimed: int) -> Path:
    p = _hostile.parts(N_STEPS)
    p.run_end = {"steps_written": claimed, "interrupted": False, "reason": ""}
    path = tmp_path / f"claims_{claimed}.mcap"
    path.write_bytes(p.build())
    return path


@pytest.mark.parametrize("claimed", [10**15, N_STEPS + 1, 5, 0])
def test_reader_marks_a_miscounted_close_interrupted(tmp_path: Path, claimed: int) -> None:
    run = read(_claiming(tmp_path, claimed))
    assert run.states.n_steps == N_STEPS and run.recovered_steps == N_STEPS
    assert run.interrupted is True and run.complete is False
    assert run.end is not None
    assert run.end["steps_written"] == N_STEPS and run.end["steps_claimed"] == claimed
    assert f"claims {claimed} steps written but the file holds {N_STEPS}" in run.end["reason"]


def test_an_honest_close_stays_complete(tmp_path: Path) -> None:
    run = read(_claiming(tmp_path, N_STEPS))
    assert run.complete and not run.interrupted and "steps_claimed" not in (run.end or {})
    described = info(run.path)
    assert described["complete"] and not described["interrupted"]


def test_info_shows_the_true_count(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _claiming(tmp_path, 10**15)
    described = info(path)  # the summary path (the file has a summary section)
    assert described["interrupted"] and not described["complete"]
    assert described["steps"] == N_STEPS and described["end"]["steps_claimed"] == 10**15
    state = dict(summary_rows(described))["state"]
    assert state.startswith("interrupted") and f"holds {N_STEPS}" in state
    main(["info", str(path), "--format", "json"])
    shown = json.loads(capsys.readouterr().out)
    assert shown["interrupted"] is True and shown["end"]["steps_written"] == N_STEPS


def test_audit_summary_carries_the_interruption(tmp_path: Path) -> None:
    from sffaudit.audit import AuditConfig, audit
    from sffaudit.report.trace_md import truncation_note

    result = audit(read(_claiming(tmp_path, 10**15)), AuditConfig(rss=False))
    run = result.summary["run"]
    assert run["interrupted"] is True and run["complete"] is False
    assert run["steps_audited"] == N_STEPS and run["recovered_steps"] == N_STEPS
    assert truncation_note(result).startswith("INTERRUPTED RUN") and f"holds {N_STEPS}" in (
        truncation_note(result)
    )
