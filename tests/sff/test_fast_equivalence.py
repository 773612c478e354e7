"""The numba fast paths equal their numpy references: rectangle clip, row construction, the
audit's broad phase + exact pass + force slice selection, and the policy's fast path."""

import numpy as np
import pytest
from _sff_roads import make_states
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.sff import (
    SffConfig,
    audit_pairs,
    build_lane_table,
    ego_rho_for_accels,
    ego_rho_for_rows,
)
from sffaudit.sff.audit import audit_pairs_reference
from sffaudit.sff.bench import grid_town, synthetic_series
from sffaudit.sff.claims import procedure_rows
from sffaudit.sff.fast import ego_rho_for_accels_reference
from sffaudit.sff.lanes import frame_pose
from sffaudit.sff.potential import spacetime_kernel, spacetime_kernel_reference
from sffaudit.sff.procedure import build_rows
from sffaudit.sff.smooth import smooth_grads

_ROW_FIELDS = (
    "x",
    "y",
    "yaw",
    "v",
    "a",
    "half_len",
    "half_wid",
    "along",
    "lane",
    "path_lanes",
    "path_off",
    "s0",
    "d0",
    "e0",
    "stop_t_s",
    "reach_m",
)


@pytest.fixture(scope="module")
def town():
    rm = grid_town()
    return rm, build_lane_table(rm), synthetic_series(rm, 240, 51, seed=4)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_spacetime_kernel_matches_reference(seed):
    rng = np.random.default_rng(seed)
    r, k = 12, 9
    cx, cy = rng.uniform(-4, 4, (r, k)), rng.uniform(-4, 4, (r, k))
    cyaw = rng.uniform(-4, 4, (r, k))
    if seed % 3 == 0:  # aligned boxes in one lane: collinear edges, exact touching
        cy[:] = 0.0
        cyaw[:] = 0.0
        cx = np.round(cx * 2) / 2
    hl, hw = rng.uniform(0.3, 3, r), rng.uniform(0.3, 2, r)
    if seed % 3 == 0:
        hl[:], hw[:] = 1.0, 0.5
    ia = rng.integers(0, r, 40)
    ib = (ia + rng.integers(1, r, 40)) % r  # distinct rows: a box with itself ties every slice
    n_common = rng.integers(0, k + 1, 40)
    rho, worst = spacetime_kernel(cx, cy, cyaw, hl, hw, ia, ib, n_common, 0.1)
    ref, ref_worst = spacetime_kernel_reference(cx, cy, cyaw, hl, hw, ia, ib, n_common, 0.1)
    np.testing.assert_allclose(rho, ref, rtol=0, atol=1e-12)
    assert np.array_equal(rho > 0, ref > 0)
    assert np.array_equal(worst, ref_worst)


def _assert_rows_equal(fast, ref):
    for name in _ROW_FIELDS:
        a, b = np.asarray(getattr(fast, name)), np.asarray(getattr(ref, name))
        assert a.shape == b.shape, name
        if a.dtype.kind in "fc":
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9, err_msg=name)
        else:
            assert np.array_equal(a, b), name


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_build_rows_matches_reference(town, lanes, procedure):
    _, glanes, series = town
    st_ = series.at(17)
    kw = dict(
        x=st_.x,
        y=st_.y,
        yaw=st_.yaw,
        v=st_.speed,
        a=st_.accel,
        length_m=st_.length,
        width_m=st_.width,
        lane=st_.lane,
        t0_s=np.full(st_.n, 0.85),
        reaction_s=np.full(st_.n, 0.4),
        brake_mps2=np.full(st_.n, 5.0),
        margin_m=0.3,
        along_lane=procedure == "brake-along-lane",
        lanes=glanes,
        blend_m=4.0,
        paths={2: np.array([0, 5, 9])},
    )
    _assert_rows_equal(build_rows(**kw), build_rows(**kw, fast=False))
    # crossroad: off-centre, past the lane ends, a route through the left turn, no map
    s = np.array([-1.5, 3.0, 49.0, 52.0, 10.0])
    lane = np.array([0, 0, 0, 3, 6])
    x, y, h = frame_pose(lanes, None, lane, s, np.array([0.4, -0.7, 0.0, 1.1, -0.2]))
    states = make_states(x, y, h + 0.05, [8, 0, 12, 5, 9], [0.5, -1, -3, 1, 0], lane)
    cfg = SffConfig(procedure=procedure)
    for road in (lanes, None if procedure == "brake-straight" else lanes):
        args = dict(brake_mps2=np.full(5, 4.0), t0_s=0.3, paths={1: np.array([0, 6, 5])})
        fast, _ = procedure_rows(states, road, cfg, **args)
        ref = build_rows(
            x=states.x,
            y=states.y,
            yaw=states.yaw,
            v=states.speed,
            a=states.accel,
            length_m=states.length,
            width_m=states.width,
            lane=states.lane,
            t0_s=np.full(5, 0.3),
            reaction_s=np.full(5, cfg.reaction_s),
            brake_mps2=np.full(5, 4.0),
            margin_m=cfg.margin_m,
            along_lane=procedure == "brake-along-lane",
            lanes=road,
            blend_m=cfg.blend_m,
            paths={1: np.array([0, 6, 5])},
            fast=False,
        )
        _assert_rows_equal(fast, ref)


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_audit_pairs_matches_reference(town, procedure):
    _, lanes, series = town
    cfg = SffConfig(procedure=procedure)
    kw = dict(brake_mps2_by_kind={0: 6.0}, wheelbase_by_kind={0: 2.8}, steps=slice(0, 240, 3))
    fast = audit_pairs(series, lanes, cfg, **kw)
    ref = audit_pairs_reference(series, lanes, cfg, **kw)
    assert fast.columns["rho"].shape[0] > 10
    assert fast.n_candidates == ref.n_candidates
    assert np.array_equal(fast.steps, ref.steps)
    np.testing.assert_allclose(fast.step_max_rho, ref.step_max_rho, rtol=0, atol=1e-9)
    assert list(fast.columns) == list(ref.columns)
    for name, col in ref.columns.items():
        if col.dtype.kind == "i":
            assert np.array_equal(fast.columns[name], col), name
        else:
            np.testing.assert_allclose(fast.columns[name], col, rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_smooth_slice_selection_matches_reference(lanes, procedure):
    rng = np.random.default_rng(7)
    lane = np.array([0, 0, 3, 3, 6, 0])
    s = lanes.length_m[lane] - rng.uniform(0, 14, 6)
    x, y, h = frame_pose(lanes, None, lane, s, rng.uniform(-0.5, 0.5, 6))
    states = make_states(
        x, y, h + rng.uniform(-0.1, 0.1, 6), rng.uniform(4, 12, 6), rng.uniform(-1, 1, 6), lane
    )
    cfg = SffConfig(procedure=procedure)
    rows, lt = procedure_rows(states, lanes, cfg, brake_mps2=np.full(6, 5.0), t0_s=0.07)
    i, j = np.triu_indices(6, 1)
    fast = smooth_grads(rows, lt, cfg, i, j)
    ref = smooth_grads(rows, lt, cfg, i, j, fast=False)
    assert np.count_nonzero(ref[0] > 0) >= 3
    for a, b in zip(fast, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_ego_fast_path_matches_reference(town, lanes, procedure):
    rm, glanes, series = town
    cfg = SffConfig(procedure=procedure)
    acc = np.linspace(-6, 2, 8)
    hits = 0
    found = audit_pairs(
        series,
        glanes,
        cfg,
        brake_mps2_by_kind={0: 6.0},
        wheelbase_by_kind={0: 2.8},
        steps=slice(0, 240, 3),
        with_force=False,
    )
    cases = [
        (int(k), int(a))
        for k, a in zip(found.columns["step"][::7][:5], found.columns["a_id"][::7][:5], strict=True)
    ]
    for k, ego in cases + [(0, 3), (120, 3)]:
        st_ = series.at(k)
        lane = st_.lane.copy()
        lane[(ego + 2) % st_.n] = -1  # needs the projection onto the map
        st_ = st_.replace(lane=lane)
        react = np.full(st_.n, 0.5)
        react[ego] = 0.2
        for path in (None, np.array([3, 7, 11])):
            kw = dict(
                ego_row=ego,
                accels_mps2=acc,
                brake_mps2=np.full(st_.n, 6.0),
                t0_s=float(series.t_s[k]),
                reaction_s=react,
                ego_path=path,
            )
            fast = ego_rho_for_accels(st_, glanes, cfg, **kw)
            ref = ego_rho_for_accels_reference(st_, glanes, cfg, **kw)
            np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
            hits += int(np.count_nonzero(ref))
    assert hits > 0
    # crossroad left turn along the ego's route; and no map at all for brake-straight
    s = np.array([40.0, 35.0, 44.0])
    lane = np.array([0, 3, 0])
    x, y, h = frame_pose(lanes, None, lane, s, np.array([0.2, -0.3, 0.0]))
    states = make_states(x, y, h, [10, 9, 6], [0.5, 0.0, -1.0], lane)
    for road in (lanes, None) if procedure == "brake-straight" else (lanes,):
        kw = dict(
            ego_row=0,
            accels_mps2=acc,
            brake_mps2=np.full(3, 5.0),
            t0_s=0.37,
            ego_path=np.array([0, 6, 5]),
        )
        fast = ego_rho_for_accels(states, road, cfg, **kw)
        ref = ego_rho_for_accels_reference(states, road, cfg, **kw)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
        assert np.any(ref > 0)


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_ego_rho_for_rows_equals_the_sub_states_call(town, procedure):
    """ego_rho_for_rows (one kernel over rows of the full states) gives exactly
    ego_rho_for_accels of the gathered sub-states, also where a lane needs projecting."""
    rm, glanes, series = town
    cfg = SffConfig(procedure=procedure)
    rng = np.random.default_rng(5)
    brake_by_kind = np.array([6.0, 4.5, 7.0])
    hits = 0
    for k in range(0, 240, 12):
        st_ = series.at(k)
        st0 = st_.replace(kind=rng.integers(0, 3, st_.n).astype(np.int8))
        for ego in rng.choice(st_.n, 3, replace=False):
            others = rng.permutation(np.delete(np.arange(st_.n), ego))[: rng.integers(0, 25)]
            d2 = (st0.x[others] - st0.x[ego]) ** 2 + (st0.y[others] - st0.y[ego]) ** 2
            rows = np.concatenate([[ego], others[np.argsort(d2)]]).astype(np.int64)
            st_ = st0
            if k % 36 == 0 and rows.shape[0] > 1:
                lane = st_.lane.copy()
                lane[rows[1]] = -1  # the nearest: the general path projects it
                st_ = st_.replace(lane=lane)
            acc = np.sort(rng.uniform(-6, 2, rng.integers(1, 9)))
            ego_lane = int(st_.lane[ego])
            for path in (None, np.array([ego_lane, 7, 11]), np.array([3, 7, 11], np.int32)):
                got = ego_rho_for_rows(
                    st_,
                    rows,
                    glanes,
                    cfg,
                    accels_mps2=acc,
                    brake_by_kind=brake_by_kind,
                    t0_s=float(series.t_s[k]),
                    ego_reaction_s=1.0,
                    other_reaction_s=0.4,
                    ego_path=path,
                )
                sub = st_.take(rows)
                react = np.full(sub.n, 0.4)
                react[0] = 1.0
                want = ego_rho_for_accels(
                    sub,
                    glanes,
                    cfg,
                    ego_row=0,
                    accels_mps2=acc,
                    brake_mps2=brake_by_kind[sub.kind.astype(np.int64)],
                    t0_s=float(series.t_s[k]),
                    reaction_s=react,
                    ego_path=path,
                )
                assert got.tobytes() == want.tobytes()
                hits += int(np.count_nonzero(want))
    assert hits > 0


def test_soft_step_closed_form_gradient():
    import torch

    from sffaudit.sff.smooth import _soft_step, _soft_step_reference

    z = torch.linspace(-0.4, 0.4, 2001, dtype=torch.float64).reshape(-1, 1) * torch.ones(3)
    z = z + torch.tensor([0.0, 0.013, -0.125], dtype=torch.float64)
    z1, z2 = z.clone().requires_grad_(True), z.clone().requires_grad_(True)
    w = torch.rand(z.shape, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    y1, y2 = _soft_step(z1, 0.25), _soft_step_reference(z2, 0.25)
    assert torch.equal(y1, y2)
    (g1,) = torch.autograd.grad((y1 * w).sum(), z1)
    (g2,) = torch.autograd.grad((y2 * w).sum(), z2)
    np.testing.assert_allclose(g1.numpy(), g2.numpy(), rtol=1e-12, atol=1e-12)
