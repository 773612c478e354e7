"""Rule "creep" of the SFF policy: only a stopped ego blocked by stopped actors counts as
blocked, and the creep candidate never raises a potential with a moving actor."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from sffaudit.log import ActorStates
from sffaudit.policies.sff.creep import blocked_time, creep_index


def test_blocked_time_counts_only_standing_behind_stopped_actors():
    dt = 0.05
    assert blocked_time(1.0, dt, 0.0, 1.0, 0.0, False, 1.0) == 1.0 + dt  # stopped blocker
    assert blocked_time(1.0, dt, 0.0, 1.0, 0.0, True, 1.0) == 0.0  # a moving one: reset
    assert blocked_time(1.0, dt, 0.0, -1.0, 0.0, False, 1.0) == 0.0  # nominal waits anyway
    assert blocked_time(1.0, dt, 1.5, 1.0, 0.0, False, 1.0) == 0.0  # moving at creep speed
    assert blocked_time(1.0, dt, 0.0, 1.0, 0.0, None, 1.0) == 1.0  # nobody binds: unchanged


def _states(speeds: list[float]) -> ActorStates:
    n = len(speeds)
    z = np.zeros(n)
    cols = {"id": np.arange(n), "x": np.arange(n) * 6.0, "speed": np.array(speeds)}
    cols.update(length=np.full(n, 4.5), width=np.full(n, 1.8))
    for name in ("kind", "y", "yaw", "accel", "steer", "lane", "flags"):
        cols[name] = z
    return ActorStates.from_arrays(**cols)


def test_creep_takes_the_smallest_candidate_above_creep_accel_only_past_stopped_actors():
    grid = np.array([-8.0, -1.0, 0.0, 0.3, 0.6, 1.0])
    rows = np.array([0, 1, 2])
    rho = np.zeros((grid.size, 2))
    rho[4:, 0] = 0.5  # creeping raises the potential with actor 1
    target = np.zeros(2)
    clear = SimpleNamespace(config=SimpleNamespace(tol=1e-6), creep_clear=lambda *a: True)
    stopped = _states([0.0, 0.0, 0.0])

    def args(pot):
        return rows, grid, rho, 2, target, pot, 0.0, rows, 0.5, None

    assert creep_index(stopped, *args(clear)) == (4, True)
    moving = _states([0.0, 2.0, 0.0])  # the same rise from a moving actor: no creep
    assert creep_index(moving, *args(clear)) == (2, False)
    blocked = SimpleNamespace(config=clear.config, creep_clear=lambda *a: False)
    assert creep_index(stopped, *args(blocked)) == (2, False)
