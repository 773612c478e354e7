"""audit_pairs and the policy fast path agree with the single-step functions; config errors."""

import numpy as np
import pytest
from _sff_roads import grid_town, synthetic_series

from sffaudit.errors import ConfigError
from sffaudit.sff import (
    SffConfig,
    audit_pairs,
    box_pair_potential,
    build_lane_table,
    claimed_sets,
    ego_rho_for_accels,
    force,
    potential,
)


@pytest.fixture(scope="module")
def town():
    rm = grid_town()
    return rm, build_lane_table(rm), synthetic_series(rm, 400, 51, seed=2)


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_audit_pairs_matches_single_step(town, procedure):
    """The batched audit on the slice grid (numba poses per pair) finds exactly the pairs and rho
    of the public single-step potential of each step's claimed sets, and the same forces; no
    pair is pruned by a radius."""
    rm, lanes, series = town
    cfg = SffConfig(procedure=procedure, integration="grid")
    res = audit_pairs(series, lanes, cfg, brake_mps2_by_kind={0: 6.0}, wheelbase_by_kind={0: 2.8},
                      steps=slice(0, 400, 7))
    cols = res.columns
    assert cols["rho"].shape[0] > 0 and np.all(cols["rho"] > 0)
    assert np.all(np.isfinite(cols["margin_a"])) and np.all(np.isfinite(cols["grad_a_px"]))
    checked = 0
    for t_idx, k in enumerate(res.steps):
        st = series.at(int(k))
        c = claimed_sets(st, lanes, cfg, brake_mps2=np.full(st.n, 6.0),
                         wheelbase_m=np.full(st.n, 2.8), t0_s=float(series.t_s[k]))
        i, j = np.triu_indices(st.n, 1)
        rho = potential(c, np.stack([i, j], 1))
        want = {(int(st.id[a]), int(st.id[b])): r for a, b, r in zip(i, j, rho, strict=True)
                if r > 0}
        mine = cols["step"] == k
        got = dict(zip(zip(cols["a_id"][mine].tolist(), cols["b_id"][mine].tolist(), strict=True),
                       cols["rho"][mine], strict=True))
        assert set(got) == set(want)
        for key, r in want.items():
            assert abs(got[key] - r) < 1e-9
        assert res.step_max_rho[t_idx] == pytest.approx(max(want.values(), default=0.0))
        if want:
            a_id, b_id = next(iter(want))
            pair = np.array([[st.index_of(a_id), st.index_of(b_id)]])
            _, ga, _ = force(st, lanes, cfg, pair, brake_mps2=np.full(st.n, 6.0),
                             wheelbase_m=np.full(st.n, 2.8), t0_s=float(series.t_s[k]))
            row = np.flatnonzero(mine & (cols["a_id"] == a_id) & (cols["b_id"] == b_id))[0]
            np.testing.assert_allclose(
                [cols[f"grad_a_{n}"][row] for n in ("px", "py", "yaw", "v")], ga[0], atol=1e-9)
        checked += len(want)
    assert checked > 0


def test_exact_audit_equals_box_pair_potential(town):
    """The audit's exact potentials (brake-straight, its default reaction and margin) are
    exactly what the public `box_pair_potential` gives for each pair-step."""
    _, lanes, series = town
    cfg = SffConfig(procedure="brake-straight")
    res = audit_pairs(series, lanes, cfg, brake_mps2_by_kind={0: 6.0}, wheelbase_by_kind={0: 2.8},
                      steps=slice(0, 400, 11), with_force=False)
    cols = res.columns
    assert cols["rho"].shape[0] > 10
    assert res.pruning["positive"] == cols["rho"].shape[0]
    assert res.pruning["pair_steps"] == sum(
        n * (n - 1) // 2 for n in series.valid[0:400:11].sum(axis=1)
    )

    def box(step: int, actor_id: int) -> dict[str, float]:
        c = series.column(actor_id)
        return {"x_m": series.x[step, c], "y_m": series.y[step, c], "yaw_rad": series.yaw[step, c],
                "v_mps": series.speed[step, c], "accel_mps2": series.accel[step, c],
                "length_m": series.length[step, c], "width_m": series.width[step, c],
                "brake_mps2": 6.0}

    for k, a_id, b_id, rho in zip(cols["step"], cols["a_id"], cols["b_id"], cols["rho"],
                                  strict=True):
        row = int(np.searchsorted(series.steps, k))
        want = box_pair_potential(box(row, int(a_id)), box(row, int(b_id)),
                                  reaction_s=cfg.reaction_s, margin_m=cfg.margin_m,
                                  tail_s=cfg.tail_s)
        assert rho == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_ego_fast_path_matches_potential(town):
    rm, lanes, series = town
    cfg = SffConfig(integration="grid")  # the policy's fast path sums the grid
    for k in range(0, 400, 37):
        st = series.at(k)
        acc = np.linspace(-6, 2, 8)
        brake = np.full(st.n, 6.0)
        t0 = float(series.t_s[k])
        out = ego_rho_for_accels(st, lanes, cfg, ego_row=3, accels_mps2=acc, brake_mps2=brake,
                                 t0_s=t0)
        for c_idx in (0, 7):
            st_c = st.replace(accel=np.where(np.arange(st.n) == 3, acc[c_idx], st.accel))
            cl = claimed_sets(st_c, lanes, cfg, brake_mps2=brake, wheelbase_m=np.full(st.n, 2.8),
                              t0_s=t0)
            others = np.array([j for j in range(st.n) if j != 3])
            rho = potential(cl, np.stack([np.full(others.size, 3), others], 1))
            near = np.hypot(st.x[others] - st.x[3], st.y[others] - st.y[3]) <= 60
            np.testing.assert_allclose(out[c_idx, others], rho * near, atol=1e-9)


def test_config_errors(town):
    rm, lanes, series = town
    with pytest.raises(ConfigError):
        SffConfig(dt_claim_s=0)
    with pytest.raises(ConfigError):
        SffConfig(procedure="swerve")
    st = series.at(0)
    with pytest.raises(ConfigError, match="road map"):
        claimed_sets(st, None, SffConfig(), brake_mps2=np.full(st.n, 6.0),
                     wheelbase_m=np.full(st.n, 2.8), t0_s=0.0)
    with pytest.raises(ConfigError, match="kinds"):
        audit_pairs(series, lanes, SffConfig(), brake_mps2_by_kind={1: 6.0},
                    wheelbase_by_kind={0: 2.8}, steps=slice(0, 2))
