"""The SFF numba kernels against independent oracles: the braking profile's closed forms,
shapely polygon intersections of the footprints (slice by slice, summed x dt), the public
single-step potential of claimed sets, finite differences, and properties (symmetry, zero when
far apart)."""

import math

import numpy as np
import pytest
import shapely
from _sff_roads import grid_town, make_states, synthetic_series
from hypothesis import given, settings
from hypothesis import strategies as st

from sffaudit.sff import (
    SffConfig,
    build_lane_table,
    claimed_sets,
    ego_rho_for_accels,
    ego_rho_for_rows,
    potential,
    profile,
)
from sffaudit.sff.claims import procedure_rows, rect_corners
from sffaudit.sff.kernels.geometry import distance, rect_area, stop_time
from sffaudit.sff.lanes import frame_pose
from sffaudit.sff.potential import spacetime_kernel
from sffaudit.sff.procedure import poses
from sffaudit.sff.smooth import smooth_grads

BRAKE = 5.0


@pytest.fixture(scope="module")
def town():
    rm = grid_town()
    return rm, build_lane_table(rm), synthetic_series(rm, 240, 51, seed=4)


def _box(x, y, yaw, hl, hw):
    return shapely.polygons(rect_corners(np.array(x), np.array(y), np.array(yaw),
                                         np.array(hl), np.array(hw)))


def _shapely_area(ax, ay, ayaw, ahl, ahw, bx, by, byaw, bhl, bhw):
    return float(shapely.area(shapely.intersection(_box(ax, ay, ayaw, ahl, ahw),
                                                   _box(bx, by, byaw, bhl, bhw))))


# ------------------------------------------------------------------ the braking profile
@pytest.mark.parametrize("v0, a0, r, b", [(10.0, 0.0, 0.5, 6.0), (8.0, 1.5, 0.7, 4.0),
                                          (12.0, -3.0, 0.5, 6.0), (2.0, -8.0, 1.0, 5.0),
                                          (0.0, 0.0, 0.5, 6.0), (9.0, 2.0, 0.0, 7.0)])
def test_braking_profile_closed_forms(v0, a0, r, b):
    """distance / stop_time (numba) and profile (numpy) against the textbook formulas:
    reaction phase at a0 (stopping early if a0 < 0), then v1^2 / 2b to a standstill."""
    r1 = min(r, v0 / -a0) if a0 < 0 else r
    v1 = v0 + a0 * r1
    want_stop = r1 + v1 / b
    want_total = v0 * r1 + 0.5 * a0 * r1**2 + v1**2 / (2 * b)
    assert stop_time(v0, a0, r, b) == pytest.approx(want_stop, abs=1e-12)
    assert float(profile.stop_time(v0, a0, r, b)) == pytest.approx(want_stop, abs=1e-12)
    for tau in (want_stop, want_stop + 3.0, 1e6):
        assert distance(v0, a0, r, b, tau) == pytest.approx(want_total, abs=1e-9)
    if a0 == 0.0:
        assert distance(v0, a0, r, b, 1e6) == pytest.approx(v0 * r + v0**2 / (2 * b))
    taus = np.linspace(0, want_stop + 1, 301)
    d = np.array([distance(v0, a0, r, b, t) for t in taus])
    np.testing.assert_allclose(d, profile.distance(v0, a0, r, b, taus), rtol=0, atol=1e-12)
    assert np.all(np.diff(d) >= -1e-12)  # never moves backwards
    in1 = taus <= r1
    np.testing.assert_allclose(d[in1], v0 * taus[in1] + 0.5 * a0 * taus[in1] ** 2, atol=1e-12)
    # the speed is the derivative of the distance (central differences)
    h = 1e-6
    for t in taus[1:-1:25]:
        fd = (distance(v0, a0, r, b, t + h) - distance(v0, a0, r, b, t - h)) / (2 * h)
        assert fd == pytest.approx(float(profile.speed(v0, a0, r, b, t)), abs=1e-4)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_rect_area_matches_shapely(seed):
    rng = np.random.default_rng(seed)
    buf = np.empty((4, 8))
    for _ in range(32):
        a = (*rng.uniform(-3, 3, 2), rng.uniform(-4, 4), rng.uniform(0.3, 3), rng.uniform(0.3, 2))
        b = (*rng.uniform(-3, 3, 2), rng.uniform(-4, 4), rng.uniform(0.3, 3), rng.uniform(0.3, 2))
        want = _shapely_area(*a, *b)
        assert rect_area(*a, *b, buf) == pytest.approx(want, abs=1e-10)
        assert rect_area(*b, *a, buf) == pytest.approx(want, abs=1e-10)


def test_rect_area_aligned_and_touching():
    buf = np.empty((4, 8))
    got = [rect_area(0, 0, 0, 2, 1, bx, by, 0, 2, 1, buf)
           for bx, by in ((1.0, 0.0), (3.0, 0.0), (4.0, 0.0), (0.0, 2.0))]
    np.testing.assert_allclose(got, [6.0, 2.0, 0.0, 0.0])


# ------------------------------------------------------------------ the spacetime potential
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_spacetime_kernel_equals_shapely_slice_sum(seed):
    """rho = sum over the common slices of the shapely intersection area x dt; the worst slice
    holds the largest overlap; rho_AB = rho_BA exactly."""
    rng = np.random.default_rng(seed)
    r, k, dt = 10, 9, 0.1
    cx, cy = rng.uniform(-4, 4, (r, k)), rng.uniform(-4, 4, (r, k))
    cyaw = rng.uniform(-4, 4, (r, k))
    if seed % 3 == 0:  # aligned boxes in one lane: collinear edges, exact touching
        cy[:] = 0.0
        cyaw[:] = 0.0
        cx = np.round(cx * 2) / 2
    hl, hw = rng.uniform(0.3, 3, r), rng.uniform(0.3, 2, r)
    if seed % 3 == 0:
        hl[:], hw[:] = 1.0, 0.5
    ia = rng.integers(0, r, 25)
    ib = (ia + rng.integers(1, r, 25)) % r
    count = rng.integers(0, k + 1, 25)
    rho, worst = spacetime_kernel(cx, cy, cyaw, hl, hw, ia, ib, count, dt)
    rho_ba, _ = spacetime_kernel(cx, cy, cyaw, hl, hw, ib, ia, count, dt)
    assert rho.tobytes() == rho_ba.tobytes()
    for q in range(25):
        a, b = ia[q], ib[q]
        areas = [_shapely_area(cx[a, s], cy[a, s], cyaw[a, s], hl[a], hw[a],
                               cx[b, s], cy[b, s], cyaw[b, s], hl[b], hw[b])
                 for s in range(count[q])]
        assert rho[q] == pytest.approx(sum(areas) * dt, abs=1e-10)
        if max(areas, default=0.0) > 1e-9:
            assert areas[worst[q]] == pytest.approx(max(areas), abs=1e-10)
        elif max(areas, default=0.0) == 0.0:
            assert worst[q] == -1


def _straight_claim(x0, y0, yaw, v0, a0, r, b, tau):
    """Closed-form brake-straight footprint centres at elapsed times tau."""
    r1 = min(r, v0 / -a0) if a0 < 0 else r
    v1 = v0 + a0 * r1
    t1 = np.minimum(tau, r1)
    t2 = np.clip(tau - r1, 0.0, v1 / b)
    s = v0 * t1 + 0.5 * a0 * t1**2 + v1 * t2 - 0.5 * b * t2**2
    return x0 + s * math.cos(yaw), y0 + s * math.sin(yaw), r1 + v1 / b


@pytest.mark.parametrize("case", ["head-on", "crossing", "rear-end", "far"])
@pytest.mark.parametrize("t0", [0.0, 0.37])
def test_box_pair_potential_equals_shapely_integral(case, t0):
    """The public grid potential of two constructed boxes (brake-straight) equals the sum of
    shapely slice overlap areas x dt, with the footprints placed by the closed-form profile."""
    layouts = {  # x, y, yaw, v, a of the two actors
        "head-on": ([0.0, 22.0], [0.0, 0.4], [0.0, math.pi], [10.0, 8.0], [0.5, -1.0]),
        "crossing": ([0.0, 12.0], [0.0, -14.0], [0.0, math.pi / 2], [9.0, 11.0], [0.0, 1.0]),
        "rear-end": ([0.0, 9.0], [0.0, 0.0], [0.0, 0.0], [14.0, 2.0], [1.0, -2.0]),
        "far": ([0.0, 200.0], [0.0, 0.0], [0.0, math.pi], [10.0, 10.0], [0.0, 0.0]),
    }
    x, y, yaw, v, a = (np.array(q) for q in layouts[case])
    states = make_states(x, y, yaw, v, a, np.array([-1, -1]))
    cfg = SffConfig(procedure="brake-straight", integration="grid")
    brake = np.array([BRAKE, 6.0])
    cl = claimed_sets(states, None, cfg, brake_mps2=brake, wheelbase_m=np.full(2, 2.8), t0_s=t0)
    rho = potential(cl, np.array([[0, 1], [1, 0]]))
    assert rho[0] == rho[1]  # symmetric, bit for bit
    dt = cfg.dt_claim_s
    k0 = math.ceil(t0 / dt - 1e-9)
    stops = [t0 + _straight_claim(x[i], y[i], yaw[i], v[i], a[i], cfg.reaction_s, brake[i],
                                  np.zeros(1))[2] for i in range(2)]
    end = min(max(stops) + cfg.tail_s, t0 + cfg.max_horizon_s)
    tau = np.arange(k0, math.floor(end / dt + 1e-9) + 1) * dt - t0
    hl, hw = 0.5 * 4.6 + cfg.margin_m, 0.5 * 1.9 + cfg.margin_m
    pa = _straight_claim(x[0], y[0], yaw[0], v[0], a[0], cfg.reaction_s, brake[0], tau)
    pb = _straight_claim(x[1], y[1], yaw[1], v[1], a[1], cfg.reaction_s, brake[1], tau)
    want = dt * sum(_shapely_area(pa[0][k], pa[1][k], yaw[0], hl, hw,
                                  pb[0][k], pb[1][k], yaw[1], hl, hw) for k in range(tau.size))
    assert rho[0] == pytest.approx(want, abs=1e-9)
    assert (want > 0.1) == (case != "far")


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_procedure_rows_closed_forms(lanes, procedure):
    """Rows on the crossroad's straight lanes: lane coordinates, heading error, path offsets,
    stop times and reach by hand."""
    x = np.array([-40.0, 5.0, 1.2, 1.75])
    y = np.array([-1.3, -1.75, -30.0, 0.0])
    yaw = np.array([0.05, -0.02, math.pi / 2 + 0.1, math.pi / 2])
    v = np.array([8.0, 0.0, 12.0, 5.0])
    acc = np.array([0.5, -1.0, -3.0, 1.0])
    lane = np.array([0, 1, 3, -1])  # -1: projected onto the map
    states = make_states(x, y, yaw, v, acc, lane)
    cfg = SffConfig(procedure=procedure)
    rows, _ = procedure_rows(states, lanes, cfg, brake_mps2=np.full(4, 4.0), t0_s=0.3,
                             paths={0: np.array([0, 6, 5])})
    r = cfg.reaction_s
    r1 = np.where(acc < 0, np.minimum(r, v / np.where(acc < 0, -acc, 1.0)), r)
    v1 = v + acc * r1
    np.testing.assert_allclose(rows.stop_t_s, 0.3 + r1 + v1 / 4.0, rtol=0, atol=1e-12)
    sigma = v * r1 + 0.5 * acc * r1**2 + v1**2 / 8.0
    diag = math.hypot(2.3 + cfg.margin_m, 0.95 + cfg.margin_m)
    if procedure == "brake-straight":
        assert not rows.along.any()
        assert not (rows.s0.any() or rows.d0.any() or rows.e0.any())
        np.testing.assert_allclose(rows.reach_m, sigma + diag, atol=1e-12)
        return
    assert rows.along.all()
    assert list(rows.lane) == [0, 1, 3, 4]
    np.testing.assert_allclose(rows.s0, [20.0, 15.0, 30.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(rows.d0, [0.45, 0.0, 0.55, 0.0], atol=1e-9)
    np.testing.assert_allclose(rows.e0, [0.05, -0.02, 0.1, 0.0], atol=1e-9)
    np.testing.assert_allclose(rows.reach_m, sigma + 2 * np.abs(rows.d0) + diag, atol=1e-9)
    # row 0 follows its route 0 -> 6 -> 5; the others the straightest successors
    assert list(rows.path_lanes[0, :3]) == [0, 6, 5]
    assert list(rows.path_lanes[2, :3]) == [3, 4, 5]
    lens = lanes.length_m
    np.testing.assert_allclose(rows.path_off[0, :4], [0, lens[0], lens[0] + lens[6],
                                                       lens[0] + lens[6] + lens[5]])
    assert np.isinf(rows.path_off[0, 4])


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_smooth_slice_selection_equals_shapely(lanes, procedure):
    """The (pair, slice) cells the smooth potential integrates are exactly those where the
    eps/2-grown footprints overlap (shapely); the smooth potential is nearly symmetric."""
    rng = np.random.default_rng(7)
    lane = np.array([0, 0, 3, 3, 6, 0])
    s = lanes.length_m[lane] - rng.uniform(0, 14, 6)
    x, y, h = frame_pose(lanes, lane, s, rng.uniform(-0.5, 0.5, 6))
    states = make_states(
        x, y, h + rng.uniform(-0.1, 0.1, 6), rng.uniform(4, 12, 6), rng.uniform(-1, 1, 6), lane
    )
    cfg = SffConfig(procedure=procedure)
    rows, lt = procedure_rows(states, lanes, cfg, brake_mps2=np.full(6, 5.0), t0_s=0.07)
    i, j = np.triu_indices(6, 1)
    from sffaudit.sff.kernels.claims import lane_args
    from sffaudit.sff.kernels.potential import smooth_hits

    dt, grow = cfg.dt_claim_s, 0.5 * cfg.eps_m
    tau = (np.ceil(0.07 / dt - 1e-9) + np.arange(60)) * dt - 0.07
    tau = np.broadcast_to(tau, (i.size, 60)).copy()
    live = np.arange(60)[None, :] < rng.integers(5, 60, i.size)[:, None]
    hit = smooth_hits(rows.kernel_rows, lane_args(lt), i, j, tau, live, grow, cfg.blend_m)
    assert not hit[~live].any()
    ax, ay, ayaw = poses(rows, lt, cfg.blend_m, tau, sel=i)
    bx, by, byaw = poses(rows, lt, cfg.blend_m, tau, sel=j)
    n_hit = 0
    for q, k in zip(*np.nonzero(live), strict=True):
        a, b = i[q], j[q]
        area = _shapely_area(ax[q, k], ay[q, k], ayaw[q, k], rows.half_len[a] + grow,
                             rows.half_wid[a] + grow, bx[q, k], by[q, k], byaw[q, k],
                             rows.half_len[b] + grow, rows.half_wid[b] + grow)
        if abs(area) > 1e-9 or not hit[q, k]:  # shapely may see a 1e-12 sliver as a touch
            assert hit[q, k] == (area > 0), (q, k, area)
        n_hit += int(hit[q, k])
    assert n_hit >= 10
    ab = smooth_grads(rows, lt, cfg, i, j)[0]
    ba = smooth_grads(rows, lt, cfg, j, i)[0]
    # symmetric up to the quadrature error (A's support is integrated, clipped to B's box)
    np.testing.assert_allclose(ab, ba, rtol=0.05, atol=1e-9)
    assert np.count_nonzero(ab > 0) >= 3


@pytest.mark.parametrize("procedure", ["brake-along-lane", "brake-straight"])
def test_ego_fast_path_equals_claimed_sets_potential(town, lanes, procedure):
    """ego_rho_for_accels[c, j] is the public potential of the claimed sets with the ego
    holding accels[c] (own reaction times, a route, lanes to project), 0 beyond the prune
    radius."""
    _, glanes, series = town
    cfg = SffConfig(procedure=procedure, integration="grid")  # the fast path sums the grid
    acc = np.linspace(-6, 2, 5)
    hits = 0

    def check(states, road, ego, react, path, t0):
        kw = dict(ego_row=ego, accels_mps2=acc, brake_mps2=np.full(states.n, 6.0), t0_s=t0,
                  reaction_s=react, ego_path=path)
        got = ego_rho_for_accels(states, road, cfg, **kw)
        others = np.delete(np.arange(states.n), ego)
        near = np.hypot(states.x[others] - states.x[ego], states.y[others] - states.y[ego])
        near = near <= cfg.prune_radius_m
        for c, a in enumerate(acc):
            st_c = states.replace(accel=np.where(np.arange(states.n) == ego, a, states.accel))
            cl = claimed_sets(st_c, road, cfg, brake_mps2=np.full(states.n, 6.0),
                              wheelbase_m=np.full(states.n, 2.8), t0_s=t0, reaction_s=react,
                              paths=None if path is None else {ego: path})
            rho = potential(cl, np.stack([np.full(others.size, ego), others], 1))
            np.testing.assert_allclose(got[c, others], rho * near, rtol=0, atol=1e-9)
            assert got[c, ego] == 0.0
        return int(np.count_nonzero(got))

    for k, ego in ((0, 3), (60, 8), (120, 3), (180, 20)):
        st_ = series.at(k)
        lane = st_.lane.copy()
        lane[(ego + 2) % st_.n] = -1  # needs the projection onto the map
        st_ = st_.replace(lane=lane)
        react = np.full(st_.n, 0.5)
        react[ego] = 0.2
        for path in (None, np.array([3, 7, 11])):
            hits += check(st_, glanes, ego, react, path, float(series.t_s[k]))
    # crossroad left turn along the ego's route; and no map at all for brake-straight
    s = np.array([40.0, 35.0, 44.0])
    lane = np.array([0, 3, 0])
    x, y, h = frame_pose(lanes, lane, s, np.array([0.2, -0.3, 0.0]))
    states = make_states(x, y, h, [10, 9, 6], [0.5, 0.0, -1.0], lane)
    for road in (lanes, None) if procedure == "brake-straight" else (lanes,):
        hits += check(states, road, 0, np.full(3, cfg.reaction_s), np.array([0, 6, 5]), 0.37)
    assert hits > 0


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


