"""write_report: every file, strict JSON, parquet round trip, atomic replacement."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from sffaudit.errors import InputFileError
from sffaudit.report import REPORT_FILES, write_report
from sffaudit.report.parquet import reviewer_frame


def _strict_json(path):
    def bad(token):
        raise AssertionError(f"{path.name} contains the non-JSON token {token}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=bad)


def test_every_file_is_written_and_named(report_dir):
    out, paths = report_dir
    assert set(paths) == set(REPORT_FILES)
    for name, path in paths.items():
        assert path == out / name
        assert path.stat().st_size > 0
    assert not list(out.glob(".*tmp*")), "temporary files left behind"


def test_parquet_round_trips_the_tables(report_dir, result):
    """The files hold the tables with nulls for "no actor" / "no TTC" and a unit per column."""
    out, _ = report_dir
    steps = pd.read_parquet(out / "audit.parquet")
    pd.testing.assert_frame_equal(steps, reviewer_frame(result.steps.reset_index(drop=True)))
    for name in ("ego_rho_actor", "ttc_actor", "rss_actor"):
        assert not (steps[name] == -1).any()
        assert steps[name].isna().sum() == int((result.steps[name] < 0).sum())
    assert not np.isinf(steps.select_dtypes("float").to_numpy()).any()
    schema = pq.read_schema(out / "audit.parquet")
    assert schema.field("ego_speed_mps").metadata[b"unit"] == b"m/s"
    assert schema.field("ego_max_rho").metadata[b"unit"] == b"m^2 s"
    assert b"nulls" in schema.metadata[b"sffaudit"]
    pairs = pd.read_parquet(out / "pairs.parquet")
    assert len(pairs) == len(result.pairs) > 0
    np.testing.assert_array_equal(pairs["rho"].to_numpy(), result.pairs["rho"].to_numpy())


def test_json_files_are_strict_and_nan_becomes_null(report_dir, result):
    out, _ = report_dir
    summary = _strict_json(out / "summary.json")
    assert summary["nan_value"] is None and summary["worst_margin"] is None
    assert summary["metrics"]["min_ttc_s"]["value"] is None
    assert summary["metrics"]["min_ttc_s"]["valid"] is False
    events = _strict_json(out / "events.json")
    assert [e["kind"] for e in events["events"]] == [e.kind for e in result.events]
    (collision,) = events["collisions"]
    assert collision["at_fault"] == [0]
    assert collision["violation_b"]["first_step"] is None
    assert events["sha256"] == result.log.sha256


def test_rrd_can_be_skipped(result, tmp_path):
    paths = write_report(result, tmp_path, rrd=False)
    assert "run.rrd" not in paths and not (tmp_path / "run.rrd").exists()


def test_a_failure_keeps_old_files_and_others_untouched(result, tmp_path, monkeypatch):
    write_report(result, tmp_path, rrd=False)
    old_html = (tmp_path / "report.html").read_bytes()
    keep = tmp_path / "notes.txt"
    keep.write_text("reviewer notes")

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr("sffaudit.report.html_report.render_html", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        write_report(result, tmp_path, rrd=False)
    assert (tmp_path / "report.html").read_bytes() == old_html
    assert keep.read_text() == "reviewer notes"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [*(n for n in REPORT_FILES if n != "run.rrd"), "notes.txt"]
    )


def test_atomic_writer_removes_its_temporary_file_on_error(tmp_path):
    from sffaudit.atomic import write_with

    target = tmp_path / "x.parquet"
    target.write_text("old")

    def half_then_fail(tmp):
        tmp.write_text("half")
        raise OSError("interrupted")

    from sffaudit.errors import OutputError

    with pytest.raises(OutputError, match="the previous file is unchanged"):
        write_with(target, half_then_fail)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.parquet"]


def test_out_dir_that_is_a_file_is_a_user_error(result, tmp_path):
    f = tmp_path / "not_a_dir"
    f.write_text("x")
    with pytest.raises(InputFileError, match="not a folder"):
        write_report(result, f, rrd=False)


def test_jsonable_converts_numpy_and_non_finite():
    from sffaudit.report.jsonsafe import dumps

    doc = json.loads(
        dumps({"a": np.float32(1.5), "b": np.array([1.0, np.inf]), "c": (np.int64(2),), 3: None})
    )
    assert doc == {"a": 1.5, "b": [1.0, None], "c": [2], "3": None}


def test_report_files_get_the_usual_permissions(report_dir):
    import os

    out, paths = report_dir
    mask = os.umask(0)
    os.umask(mask)
    for path in paths.values():
        assert path.stat().st_mode & 0o777 == 0o666 & ~mask, path.name
