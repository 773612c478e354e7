"""The potential the Foxglove channel plots is the audit's: `SceneBuilder.ego_potential` (one
step at a time) against the whole-log audit's pair table, on a real town run where two actors
do interact (default `record`: seed 0, no aggression; from step 1119 on)."""

from __future__ import annotations

import numpy as np
import pytest

from sffaudit.audit import AuditConfig, audit
from sffaudit.log import read
from sffaudit.record import record_run
from sffaudit.viz.foxglove_scene import SceneBuilder

STEPS = 1200


@pytest.fixture(scope="module")
def town(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("town") / "town.mcap"
    record_run(path, steps=STEPS, seed=0, start_time_ns=0)
    log = read(path)
    return log, audit(log, AuditConfig(rss=False))


def test_potential_per_step_matches_the_audit_pairs(town) -> None:
    log, result = town
    pairs = result.pairs
    assert len(pairs) >= 20, "the run must hold interacting actors"
    builder = SceneBuilder(log.road_map, specs=log.meta.specs)
    series = log.states
    actors = sorted(set(pairs["a_id"]) | set(pairs["b_id"]))[:3]
    lo = int(pairs["step"].min()) - 3
    checked = 0
    for k in range(lo, series.n_steps):
        st = series.at(k)
        step = int(series.steps[k])
        here = pairs[pairs["step"] == step]
        for actor in actors:
            row = st.index_of(int(actor))
            if row < 0:
                continue
            rho, other = builder.ego_potential(step, float(series.t_s[k]), st, row)
            mine = here[(here["a_id"] == actor) | (here["b_id"] == actor)]
            if mine.empty:
                assert (rho, other) == (0.0, -1)
                continue
            top = mine.loc[mine["rho"].idxmax()]
            assert rho == pytest.approx(float(top["rho"]), rel=1e-12, abs=1e-15)
            assert other == int(top["b_id"] if top["a_id"] == actor else top["a_id"])
            checked += 1
    assert checked >= 20


def test_ego_potential_is_the_audit_ego_max_rho(town) -> None:
    log, result = town
    builder = SceneBuilder(log.road_map, specs=log.meta.specs)
    series = log.states
    ref = np.nan_to_num(result.steps["ego_max_rho"].to_numpy(dtype=float))
    for k in range(0, series.n_steps, 97):
        st = series.at(k)
        row = int(np.flatnonzero(st.is_ego)[0])
        rho, _ = builder.ego_potential(int(series.steps[k]), float(series.t_s[k]), st, row)
        assert rho == pytest.approx(ref[k], rel=1e-12, abs=1e-15)
