"""The committed sample recording (sff ego, with Foxglove scene channels) reads and audits."""

from __future__ import annotations

from pathlib import Path

from sffaudit.audit import audit_file
from sffaudit.log.info import info

SAMPLE = Path(__file__).resolve().parents[2] / "recordings" / "sample.mcap"


def test_sample_recording_is_complete_and_audits() -> None:
    summary = info(SAMPLE)
    assert summary["complete"] and not summary["truncated"]
    assert summary["channels"]["/viz/scene"]["schema"] == "foxglove.SceneUpdate"
    result = audit_file(SAMPLE)
    assert len(result.steps) == summary["steps"] == 300
    assert result.log.meta.policy == "sff"
    assert result.consistency["n_flagged"] == 0
