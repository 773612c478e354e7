"""Rule "select" of the SFF policy: the candidate grid and the choice from the potentials."""

from __future__ import annotations

import numpy as np
import pytest

from sffaudit.policies.sff.near import near_rows
from sffaudit.policies.sff.select import StepMemory, candidate_grid, select_step
from sffaudit.policies.sff.tables import Bodies
from sffaudit.policies.sff.tuning import SffTuning
from sffaudit.sff import SffConfig

TOL = SffConfig().tol


def _params(**tuning):
    return SffTuning(**tuning).rule_params(SffConfig(margin_m=0.6), 1.0, 0.5)


def _bodies(xs: list[float], speed: float = 0.0) -> Bodies:
    """The ego at the origin heading +x at 5 m/s, and one actor per x in `xs` on its axis."""
    n = len(xs) + 1
    x = np.array([0.0, *xs])
    zeros = np.zeros(n)
    speeds = np.array([5.0] + [speed] * (n - 1))
    ids, kinds, length, width = np.arange(n), np.zeros(n, np.int8), np.full(n, 4.5), np.full(n, 1.8)
    return Bodies(ids, kinds, x, zeros, zeros, speeds, zeros, length, width)


def _select(acc, i_nom, rho, rho_ref=None, rho_prev=None, prev=0.0, jerk=10.0, xs=None, **kw):
    """select_step on candidates `acc` (C,) with potentials rho (C, M) against M actors
    (ahead of the ego by default, or at `xs`), the current acceleration's rho_ref (M,) and the
    previous step's rho_prev (M,)."""
    c, m = rho.shape
    rho_all = np.zeros((c + 1, m + 1))
    rho_all[:c, 1:] = rho
    rho_all[c, 1:] = np.zeros(m) if rho_ref is None else rho_ref
    prev_rho = np.zeros(m) if rho_prev is None else np.asarray(rho_prev, dtype=float)
    hit = np.flatnonzero(prev_rho > 0)
    memory = StepMemory((hit + 1).astype(np.int64), prev_rho[hit], float(prev))
    bodies = _bodies(xs if xs is not None else [10.0 * (j + 1) for j in range(m)])
    rows = np.arange(m + 1)
    grid = np.asarray(acc, dtype=float)
    return select_step(grid, i_nom, rho_all, rows, bodies, memory, jerk, _params(**kw))


def test_zero_potential_stays_zero_and_nominal_wins_when_free():
    acc = np.array([-8.0, -4.0, 0.0, 1.0, 2.0])
    rho = np.array([[0.0], [0.0], [0.0], [0.5], [1.0]])  # leader: more accel, more overlap
    sel = _select(acc, 4, rho, prev=2.0)
    assert acc[sel.index] == 0.0  # the largest acceleration keeping rho at 0
    assert sel.binding == 0 and sel.n_admissible == 3
    free = _select(acc, 3, np.zeros((5, 1)), prev=1.0)
    assert acc[free.index] == 1.0 and free.binding == -1 and free.hit_ids.size == 0


def test_positive_potential_must_not_rise_and_falls_to_braking():
    acc = np.array([-8.0, -4.0, 0.0, 2.0])
    rho = np.array([[0.2], [0.6], [1.0], [1.5]])
    # previously 0.5: only candidates at or below 0.5 are admissible -> -8
    sel = _select(acc, 3, rho, rho_ref=[1.5], rho_prev=[0.5], prev=2.0)
    assert acc[sel.index] == -8.0
    assert sel.admissible.tolist() == [True, False, False, False]
    assert sel.hit_ids.tolist() == [1] and sel.hit_rho.tolist() == [0.2]  # the next step's memory
    # and a positive one must also shrink by `decay` against holding the current acceleration
    clearable = np.array([[0.0], [0.2], [0.5], [0.9]])
    shrink = _select(acc, 3, clearable, rho_ref=[0.6], rho_prev=[1.0], prev=2.0, decay=0.5)
    assert acc[shrink.index] == -4.0 and np.isclose(shrink.target[0], 0.3)


def test_rear_threat_accelerates_away_and_the_same_overlap_ahead_forces_the_procedure():
    acc = np.array([-8.0, -2.0, 0.0, 2.0])
    follower = np.array([3.0, 2.0, 1.0, 0.4])  # braking raises the follower's overlap
    rho = np.stack([np.zeros(4), follower], 1)
    sel = _select(acc, 1, rho, rho_ref=[0.0, 1.0], prev=-2.0, jerk=0.3, xs=[10.0, -10.0])
    assert acc[sel.index] == 2.0  # escapable: accelerating away from it
    front = _select(acc, 1, rho, rho_ref=[0.0, 1.0], prev=-2.0, jerk=0.3, xs=[10.0, 20.0])
    assert front.index == 0 and front.binding == 1  # unavoidable ahead: full braking


def test_jerk_band_yields_to_the_constraint():
    acc, i_nom = candidate_grid(2.0, 2.0, 8.0, 3.0, 0.3)
    rho = np.where(acc[:, None] > -5.0, 1.0, 0.0)  # only hard braking keeps rho at 0
    sel = _select(acc, i_nom, rho, prev=2.0, jerk=0.3)
    assert acc[sel.index] <= -5.0  # far outside the jerk band: the constraint wins
    free = _select(acc, i_nom, np.zeros((acc.size, 1)), prev=0.0, jerk=0.3)
    assert abs(acc[free.index] - 0.0) <= 0.3 + 1e-9 and free.smoothed  # the band limits it


@pytest.mark.parametrize("m", [1, 3, 12])
def test_never_lets_a_potential_rise_when_an_admissible_candidate_exists(m):
    """On random potentials: whenever a candidate keeps every pair at its target, the choice
    does too; a zero potential stays zero; otherwise the choice has the least rise."""
    rng = np.random.default_rng(m)
    acc, i_nom = candidate_grid(1.0, 0.5, 8.0, 3.0, 0.3)
    c = acc.size
    for trial in range(200):
        rho = rng.exponential(0.5, (c, m)) * (rng.random((c, m)) < 0.5)
        rho_ref = rng.exponential(0.5, m) * (rng.random(m) < 0.5)
        prev = rng.exponential(0.5, m) * (trial % 2)
        sel = _select(acc, i_nom, rho, rho_ref, prev, prev=0.5, jerk=0.3)
        reach_zero = rho.min(axis=0) <= 0.0
        if not reach_zero.all():
            continue  # an unavoidable overlap: the procedure or an escape decides
        target = np.minimum(prev, 0.9 * rho_ref)
        ok = np.all(rho <= target + TOL, axis=1)
        if ok.any():
            assert ok[sel.index], trial
            assert np.all(rho[sel.index][target == 0.0] <= TOL)  # zero stays zero
        else:
            rise = np.maximum(rho - target - TOL, 0.0).sum(axis=1)
            assert rise[sel.index] <= rise.min() + TOL


def test_candidate_grid_holds_the_nominal_and_the_last_command_within_the_limits():
    rng = np.random.default_rng(5)
    for _ in range(300):
        nom, prev = rng.uniform(-12.0, 6.0), rng.uniform(-12.0, 6.0)
        brake, top, jerk = rng.uniform(3.0, 9.0), rng.uniform(1.0, 4.0), rng.uniform(0.0, 1.0)
        n = int(rng.integers(2, 12))
        grid, i_nom = candidate_grid(nom, prev, brake, top, jerk, n)
        assert np.all(np.diff(grid) > 0)  # sorted, unique
        assert abs(grid[0] + brake) <= 1e-6 and abs(grid[-1] - top) <= 1e-6
        last = min(max(prev, -brake), top)  # the last command, then its jerk band
        clip = np.clip([nom, last, last - jerk, last + jerk], -brake, top)
        for a in clip:
            assert np.min(np.abs(grid - a)) <= 1e-6
        assert abs(grid[i_nom] - clip[0]) <= 1e-6
        assert n <= grid.size <= n + 8


def test_pruning_keeps_the_actors_whose_claims_can_reach_the_ego():
    """near_rows: the ego first, then the actors within reach of its claim (stopping distance
    plus half diagonals plus slack); a stopped actor 60 m ahead is out of reach, a fast one
    60 m behind is not; n_within counts all within the prune radius."""
    bodies = _bodies([8.0, 60.0, -60.0, 500.0])
    speed = bodies.speed.copy()
    speed[3] = 30.0  # the one 60 m behind closes fast
    bodies = bodies._replace(speed=speed)
    brake, params = np.full(8, 8.0), _params()
    near = near_rows(0, 0.0, bodies, brake, params)
    assert near.rows.tolist() == [0, 1, 3]
    assert near.n_within == 3 and params.prune_radius_m == 60.0
    # accelerating during the reaction time lengthens the ego's reach
    ego_fast = _bodies([36.0])._replace(speed=np.array([12.0, 0.0]))
    assert near_rows(0, 0.0, ego_fast, brake, params).rows.tolist() == [0]
    assert near_rows(0, 3.0, ego_fast, brake, params).rows.tolist() == [0, 1]
