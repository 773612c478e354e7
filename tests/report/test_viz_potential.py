"""The ego potential the Foxglove channel plots is the audit's (integration grid) ego max rho,
on a log where the ego does interact (the synthetic audited run of conftest)."""

from __future__ import annotations

import numpy as np

from sffaudit.audit import AuditConfig, audit
from sffaudit.viz.foxglove_scene import EGO_RHO_TOPIC, SceneBuilder


def test_ego_potential_matches_the_grid_audit(result):
    log = result.log
    grid = audit(log, AuditConfig(sff_integration="grid", rss=False)).steps
    ref = np.nan_to_num(grid["ego_max_rho"].to_numpy(dtype=float))
    assert (ref > 0).sum() >= 10, "the fixture must bring the ego into interaction"
    builder = SceneBuilder(log.road_map, specs=log.meta.specs)
    series = log.states
    got = np.zeros(series.n_steps)
    binding = np.full(series.n_steps, -1)
    for k in range(series.n_steps):
        st = series.at(k)
        rows = np.flatnonzero(st.is_ego)
        if rows.size:
            got[k], binding[k] = builder.ego_potential(float(series.t_s[k]), st, int(rows[0]))
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)
    hot = ref > 0
    np.testing.assert_array_equal(binding[hot], grid["ego_rho_actor"].to_numpy()[hot])
    # and the builder emits it on its channel
    k = int(np.flatnonzero(hot)[0])
    st = series.at(k)
    msgs = {t: (cls, data) for t, cls, data in builder.messages(k, float(series.t_s[k]), st)}
    cls, data = msgs[EGO_RHO_TOPIC]
    assert cls.FromString(data).value == got[k]
