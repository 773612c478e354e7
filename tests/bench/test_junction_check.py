"""bench.junction_check on hand-made audit outputs: which collisions count, and the warning
times read from audit.parquet's rss_dangerous_ids."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from sffaudit.bench import junction_check as jc


def _write(d, collisions: list[dict], dangerous_ids: list[str], ego: int = 0) -> None:
    d.mkdir(parents=True)
    n = len(dangerous_ids)
    steps = pd.DataFrame(
        {"step": np.arange(n), "t_s": np.arange(n) * 0.05, "rss_dangerous_ids": dangerous_ids}
    )
    steps.to_parquet(d / "audit.parquet")
    (d / "summary.json").write_text(json.dumps({"run": {"ego_id": ego}, "collisions": collisions}))


def _coll(step: int, a: int, b: int, at_fault: list[int]) -> dict:
    return {
        "step": step,
        "t_s": step * 0.05,
        "a_id": a,
        "b_id": b,
        "at_fault": at_fault,
        "geometric_class": "active_lateral",
    }


def test_warning_times_and_summary(tmp_path, capsys) -> None:
    # run a: partner 7 dangerous from step 10 to the contact at step 40 (1.5 s), and briefly
    # at steps 2-3 before; a collision the ego is not at fault for is not counted
    ids = [""] * 50
    for k in (2, 3, *range(10, 40)):
        ids[k] = "3,7" if k % 2 else "7"
    _write(tmp_path / "a", [_coll(40, 0, 7, [0]), _coll(45, 0, 3, [3])], ids)
    # run b: partner 5 dangerous only until 0.5 s before contact, then quiet
    ids = [""] * 30
    for k in range(5, 19):
        ids[k] = "5"
    _write(tmp_path / "b", [_coll(29, 5, 0, [0, 5])], ids)
    # run c: a collision between two NPCs only
    _write(tmp_path / "c", [_coll(3, 4, 5, [4])], [""] * 5)
    table = jc.check(tmp_path)
    assert table["run"].tolist() == ["a", "b"] and table["partner"].tolist() == [7, 5]
    assert table["warned_s"].tolist() == pytest.approx([1.5, 0.0])
    assert table["earliest_s"].tolist() == pytest.approx([1.9, 1.2])
    # no recordings beside the audit folders: the TTC columns are left out and said so
    assert table["min_ttc_s"].isna().all() and not table["audit_sees"].any()
    assert jc.main([str(tmp_path)]) == 1  # run b's RSS warning came too late
    out = capsys.readouterr().out
    assert "a: recording not found beside the audit folder; TTC columns left out" in out
    assert (
        "3 audited runs, 2 at-fault ego collisions; RSS dangerous against the partner at least "
        "1 s before contact (without a break): 1/2"
    ) in out
    assert jc.main([str(tmp_path), "--lead-s", "0"]) == 0


def test_partner_id_is_matched_exactly(tmp_path) -> None:
    """Object 17 being dangerous says nothing about partner 7."""
    _write(tmp_path / "a", [_coll(20, 0, 7, [0])], ["17"] * 25)
    assert jc.check(tmp_path)["warned_s"].tolist() == [0.0]


def test_red_light_runner_seen_by_rss_and_ttc(tmp_path) -> None:
    """End to end on a constructed log: the ego runs a red light into a crossing car (both at
    10 m/s from 40 m, the boxes meet at t = t_c), so the constant-velocity TTC to the partner is
    t_c - t: it falls below 2 s 2 s before contact and is one step at the last step."""
    from sffaudit.audit import AuditConfig, audit_file
    from sffaudit.log import Event, EventKind
    from sffaudit.report import write_report
    from tests.audit.scenes import DT_S, constant, crossroad, red_light, write_scene

    def events(k: int, st) -> list[Event]:
        if st.x[0] + 2.35 > -0.925 and st.y[1] + 2.35 > -0.925 and st.x[0] - 2.35 < 0.925:
            return [Event(k, k * DT_S, EventKind.COLLISION, 0, other=1)]
        return []

    log = write_scene(
        tmp_path / "red.mcap",
        crossroad(),
        [constant(-40.0, 0.0, 0.0, 10.0), constant(0.0, -40.0, np.pi / 2, 10.0)],
        [0, 1],
        200,
        lights=red_light,
        events=events,
    )
    write_report(audit_file(log, AuditConfig()), tmp_path / "red", rrd=False)
    table = jc.check(tmp_path)
    assert len(table) == 1
    row = table.iloc[0]
    assert row["partner"] == 1
    assert 0.0 < row["min_ttc_s"] <= 2 * DT_S
    assert abs(row["ttc_lead_s"] - 2.0) <= 2 * DT_S
    assert row["warned_s"] >= 1.0
    assert bool(row["audit_sees"])
    assert jc.main([str(tmp_path)]) == 0
