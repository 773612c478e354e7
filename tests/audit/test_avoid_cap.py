"""The avoidability cap: at most `AuditConfig.avoid_max_collisions` collisions of a log are
analysed, the ego's first; the others keep an empty avoidability and say so in their verdict."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from sffaudit.audit import audit_file
from tests.audit.scenes import constant, straight_road, write_scene
from tests.audit.test_avoid import CONFIG


def test_cap_analyses_the_ego_collision_first(tmp_path: Path) -> None:
    # Lane 1 (y = 3.5): car 3 (10 m/s from x = 40) hits the standing car 2 at x = 100 first;
    # lane 0: car 1 (10 m/s from x = -80) hits the standing ego 0 at x = 0 later.
    log = write_scene(
        tmp_path / "two.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 0.0), constant(-80.0, 0.0, 0.0, 10.0),
         constant(100.0, 3.5, 0.0, 0.0), constant(40.0, 3.5, 0.0, 10.0)],
        [0, 0, 1, 1],
        200,
    )
    full = audit_file(log, CONFIG).collisions
    assert [(c.a_id, c.b_id) for c in full] == [(2, 3), (0, 1)]
    assert all(c.avoidability for c in full)
    capped = audit_file(log, dataclasses.replace(CONFIG, avoid_max_collisions=1)).collisions
    assert [(c.a_id, c.b_id) for c in capped] == [(2, 3), (0, 1)]
    npc, ego = capped
    assert not npc.avoidability and "avoidability not analysed" in npc.verdict
    assert repr(ego.avoidability) == repr(full[1].avoidability)  # NaN margins compare by repr
    assert ego.verdict == full[1].verdict
