"""Provenance by code: the seed base in the run key, per-run times written by the run itself,
and bench_meta.json computed from runs.parquet, the same across a resume."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from sffaudit.bench.meta import bench_meta
from sffaudit.bench.table import make_units, run_table
from sffaudit.bench.units import EVAL_SEED_BASE
from sffaudit.errors import ConfigError

TIMES = ("started_unix_s", "ended_unix_s", "wall_s", "cpu_s", "record_s", "audit_s", "session")


def test_seed_base_sets_the_seeds_and_the_key(tmp_path: Path) -> None:
    units = make_units(3, 100, ["sff"], ["high"], tmp_path, seed_base=EVAL_SEED_BASE)
    assert [u.seed for u in units] == [50000, 50001, 50002]
    assert units[1].key["seed_base"] == 50000 and units[1].key["seed"] == 50001
    assert [u.seed for u in make_units(2, 100, ["sff"], ["high"], tmp_path)] == [1000, 1001]
    with pytest.raises(ConfigError, match="seed-base"):
        make_units(1, 100, ["sff"], ["high"], tmp_path, seed_base=-1)


def _meta_rows() -> pd.DataFrame:
    rows = [  # session a: two runs overlapping on two workers; session b an hour later
        ("a", 100.0, 110.0, 9.0), ("a", 105.0, 120.0, 14.0), ("b", 3700.0, 3730.0, 29.0),
    ]  # fmt: skip
    return pd.DataFrame([
        {"policy": "sff", "level": "high", "iteration": i, "seed": 50000 + i, "seed_base": 50000,
         "steps": 300, "session": s, "started_unix_s": t0, "ended_unix_s": t1,
         "wall_s": t1 - t0, "cpu_s": cpu, "record_s": 0.5 * (t1 - t0), "audit_s": 1.0,
         "code_version": "abc", "predictor_sha256": None, "cpu_model": "X", "cpu_cores": 2}
        for i, (s, t0, t1, cpu) in enumerate(rows)
    ])  # fmt: skip


def test_meta_sums_session_spans_not_the_gap_between_them() -> None:
    m = bench_meta(_meta_rows())
    assert m["wall_s_total"] == pytest.approx(20.0 + 30.0)  # not 3730 - 100
    assert [s["wall_s"] for s in m["sessions"]] == [20.0, 30.0]
    assert m["cpu_s_total"] == pytest.approx(52.0) and m["run_wall_s_total"] == 55.0
    assert m["record_s_total"] == 27.5 and m["audit_s_total"] == 3.0
    assert m["seed_range"] == [50000, 50002] and m["evaluation_seeds"] is True
    assert m["machines"] == [{"cpu_model": "X", "cpu_cores": 2}] and m["code_versions"] == ["abc"]
    old = _meta_rows().drop(columns=["session", "cpu_s", "seed_base", "code_version"])
    m_old = bench_meta(old.assign(seed=old["seed"] - 49000))
    assert m_old["wall_s_total"] is None and m_old["cpu_s_total"] is None
    assert m_old["seed_bases"] == [1000] and m_old["evaluation_seeds"] is False
    assert m_old["code_versions"] is None


def test_resume_keeps_the_reused_rows_and_their_times(tmp_path: Path) -> None:
    kw = dict(iterations=1, steps=60, levels=["high"], workers=1, out_dir=tmp_path,
              seed_base=2000)  # fmt: skip
    run_table(policies=["autopilot"], **kw)
    first = pd.read_parquet(tmp_path / "runs.parquet")
    meta1 = json.loads((tmp_path / "bench_meta.json").read_text())
    row = first.iloc[0]
    assert row.seed == 2000 and row.seed_base == 2000 and row.cpu_model and row.cpu_cores >= 1
    assert 0 < row.record_s + row.audit_s <= row.wall_s
    assert row.ended_unix_s - row.started_unix_s == pytest.approx(row.wall_s)
    assert row.cpu_s > 0 and isinstance(row.code_version, str) and row.code_version
    assert meta1["wall_s_total"] == pytest.approx(row.wall_s) and len(meta1["sessions"]) == 1

    run_table(policies=["autopilot", "none"], **kw)  # resumes autopilot, adds none
    second = pd.read_parquet(tmp_path / "runs.parquet").set_index("policy")
    reused = second.loc["autopilot"]
    for col in TIMES:
        assert reused[col] == row[col], col  # the reused row keeps its original figures
    new = second.loc["none"]
    assert new.session > row.session  # computed by the second session
    meta2 = json.loads((tmp_path / "bench_meta.json").read_text())
    assert [s["runs"] for s in meta2["sessions"]] == [1, 1]
    assert meta2["wall_s_total"] == pytest.approx(row.wall_s + new.wall_s)
    assert meta2["cpu_s_total"] == pytest.approx(row.cpu_s + new.cpu_s)

    run_table(policies=["none"], **{**kw, "seed_base": 2100})  # another seed base: redone
    third = pd.read_parquet(tmp_path / "runs.parquet")
    assert third["seed"].tolist() == [2100] and third.iloc[0].session > new.session
