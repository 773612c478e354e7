"""Audits of constructed logs whose right answers are known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sffaudit.audit import AuditConfig, audit_file
from sffaudit.log import Event, EventKind
from tests.audit.scenes import DT_S, constant, crossroad, red_light, straight_road, write_scene

CONFIG = AuditConfig(rss=False)


def test_npc_rear_ends_waiting_ego_is_at_fault(tmp_path: Path) -> None:
    # Ego stands at x = 0; the NPC comes from 60 m behind at 10 m/s and never brakes.
    log = write_scene(
        tmp_path / "rear.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 0.0), constant(-60.0, 0.0, 0.0, 10.0)],
        [0, 0],
        160,
    )
    result = audit_file(log, CONFIG)
    assert len(result.collisions) == 1
    c = result.collisions[0]
    assert {c.a_id, c.b_id} == {0, 1}
    # Contact when the NPC's front reaches the ego's rear: 60 - 4.7 = 55.3 m at 10 m/s.
    assert abs(c.t_s - 5.53) <= 2 * DT_S
    assert c.at_fault == (1,)
    assert c.violation_b.first_step is not None  # the NPC left the SFF constraint
    assert c.violation_a.first_step is None  # the waiting ego never did
    assert result.metrics["at_fault_collisions"].value == 0
    assert result.metrics["collisions"].value == 1
    assert result.metrics["accident_free_steps"].value == c.step


def test_ego_running_red_light_into_crossing_traffic_is_at_fault(tmp_path: Path) -> None:
    # Ego eastbound at 10 m/s, NPC northbound at 10 m/s on green, both 40 m from the centre:
    # they meet in the middle at t = 4 s. The ego crosses its stop line (x = -10) at t = 3 s.
    def events(k: int, st) -> list[Event]:
        out = []
        if k == int(round(3.0 / DT_S)):
            out.append(
                Event(k, k * DT_S, EventKind.RED_LIGHT, 0, x=-10.0, y=0.0, detail="<lane 0>")
            )
        if st.x[0] + 2.35 > -0.925 and st.y[1] + 2.35 > -0.925 and st.x[0] - 2.35 < 0.925:
            out.append(Event(k, k * DT_S, EventKind.COLLISION, 0, other=1))
        return out

    log = write_scene(
        tmp_path / "red.mcap",
        crossroad(),
        [constant(-40.0, 0.0, 0.0, 10.0), constant(0.0, -40.0, np.pi / 2, 10.0)],
        [0, 1],
        200,
        lights=red_light,
        events=events,
    )
    result = audit_file(log, CONFIG)
    assert len(result.collisions) == 1
    c = result.collisions[0]
    assert c.at_fault == (0,)
    assert 0 in c.red_light_runners
    assert result.metrics["red_light_violations"].value == 1
    assert result.metrics["at_fault_collisions"].value == 1


def test_steady_following_at_safe_gap_has_zero_potential(tmp_path: Path) -> None:
    # Both at 10 m/s, 40 m apart (bumper gap 35.3 m > the braking claims with reaction time).
    log = write_scene(
        tmp_path / "follow.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 10.0), constant(40.0, 0.0, 0.0, 10.0)],
        [0, 0],
        200,
    )
    result = audit_file(log, CONFIG)
    assert result.collisions == []
    assert np.all(result.steps["ego_max_rho"].to_numpy() == 0.0)
    assert result.metrics["time_rho_positive_s"].value == 0.0
    assert result.metrics["ego_constraint_violations"].value == 0
    assert result.metrics["accident_free_steps"].value == 200


def test_closing_in_without_braking_raises_potential_and_violation(tmp_path: Path) -> None:
    # Ego at 15 m/s closes on a leader at 5 m/s without braking: rho > 0 and the ego violates.
    log = write_scene(
        tmp_path / "close.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 15.0), constant(60.0, 0.0, 0.0, 5.0)],
        [0, 0],
        100,
    )
    result = audit_file(log, CONFIG)
    assert result.steps["ego_max_rho"].max() > 0
    assert result.metrics["ego_constraint_violations"].value > 0
    first = int(np.flatnonzero(result.steps["ego_max_rho"].to_numpy() > 0)[0])
    assert result.steps["ego_rho_actor"].iloc[first] == 1


def test_truncated_log_is_audited_up_to_the_recovered_step(tmp_path: Path) -> None:
    log = write_scene(
        tmp_path / "full.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 10.0), constant(40.0, 0.0, 0.0, 10.0)],
        [0, 0],
        3000,
    )
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    result = audit_file(cut, CONFIG)
    assert result.log.truncated
    n = len(result.steps)
    assert 0 < n < 3000
    assert result.summary["run"]["truncated"] is True
    assert result.summary["run"]["steps_audited"] == n
    assert result.summary["run"]["steps_planned"] == 3000


@pytest.mark.parametrize("bad", [b"", b"not an mcap file at all" * 10])
def test_bad_input_is_a_clear_error(tmp_path: Path, bad: bytes) -> None:
    from sffaudit.errors import SffauditError

    p = tmp_path / "bad.mcap"
    p.write_bytes(bad)
    with pytest.raises(SffauditError, match="bad.mcap"):
        audit_file(p, CONFIG)


def test_audit_of_an_imported_sumo_drive_finds_the_collisions_sumo_reports(tmp_path: Path) -> None:
    """A drive we did not record: the audit's own collision detection finds every collision
    SUMO reported, at the same step (+-1), and nothing else beyond grazing contacts."""
    from sffaudit.importers.sumo import import_sumo

    fixtures = Path(__file__).resolve().parents[1] / "fixtures" / "sumo"
    out = tmp_path / "sumo.mcap"
    import_sumo(
        fixtures / "fcd.xml.gz",
        fixtures / "grid.net.xml",
        out,
        collisions_path=fixtures / "collisions.xml",
        types_path=fixtures / "vtypes.xml",
    )
    result = audit_file(out, CONFIG)
    assert result.log.meta.ego_id == -1
    reported = [c for c in result.collisions if c.source in ("both", "log")]
    assert len(reported) == 6
    assert all(c.source == "both" for c in reported)  # geometry found each of them
    extra = [c for c in result.collisions if c.source == "geometry"]
    assert all(c.penetration_m < 0.2 for c in extra), extra
    # Without an ego every pair is audited and blame is given per vehicle.
    assert sum(result.summary["at_fault_by_actor"].values()) >= len(reported)
    assert result.metrics["collisions"].value == len(result.collisions)


def test_red_light_runner_rear_ended_by_a_follower_is_not_at_fault(tmp_path: Path) -> None:
    # The ego crossed its stop line (x = -10) on red (logged at step 50, within the 3 s blame
    # window) and stands at x = -8; a follower from 50 m behind at 10 m/s never brakes and hits
    # its rear (t = 4.53 s) before reaching the stop line: a rear-end is the follower's,
    # whoever ran the light.
    def events(k: int, st) -> list[Event]:
        out = []
        if k == 50:
            out.append(
                Event(k, k * DT_S, EventKind.RED_LIGHT, 0, x=-10.0, y=0.0, detail="<lane 0>")
            )
        if st.x[1] + 2.35 > st.x[0] - 2.35:
            out.append(Event(k, k * DT_S, EventKind.COLLISION, 1, other=0))
        return out

    log = write_scene(
        tmp_path / "rear_runner.mcap",
        crossroad(),
        [constant(-8.0, 0.0, 0.0, 0.0), constant(-58.0, 0.0, 0.0, 10.0)],
        [0, 0],
        120,
        lights=red_light,
        events=events,
    )
    result = audit_file(log, CONFIG)
    assert len(result.collisions) == 1
    c = result.collisions[0]
    assert 0 in c.red_light_runners
    assert c.at_fault == (1,) and c.basis != "red_light"
