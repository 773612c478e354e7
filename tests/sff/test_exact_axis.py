"""The directional bound of the along-lane exact potential (`kernels.exact_axis`) is sound:
every window `window_clear` clears, and every piece `axis_clear` clears, has the two footprints
at least PIECE_SLACK_M apart (so area 0) at dense sample times, on random pairs of a road with
parallel neighbour lanes, an opposite lane, a left and a right turn and junction connectors.

The footprints at the sample times come from `procedure.poses` (the numpy face of the claim)
and their distance from shapely, not from the kernel under test.
"""

from __future__ import annotations

import numpy as np
import shapely
from _sff_roads import make_states

from sffaudit.log.roadmap import RoadMap
from sffaudit.sff import SffConfig, build_lane_table, procedure_rows
from sffaudit.sff.claims import end_time, rect_corners
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import exact_pair_rho
from sffaudit.sff.kernels.exact_axis import (
    N_BOUNDS,
    axis_clear,
    lane_bounds,
    row_bounds,
    window_clear,
)
from sffaudit.sff.kernels.exact_lane import PIECE_SLACK_M
from sffaudit.sff.kernels.pairs import max_normal_rate
from sffaudit.sff.lanes import frame_pose
from sffaudit.sff.procedure import poses
from sffaudit.sff.profile import distance

N_DENSE = 801


def _road() -> RoadMap:
    """Lanes 0 (y = -1.75) and 1 (y = -5.25) west to east, 2 east to west at y = 1.75, all on
    x in [-60, -10]; from lane 0 the straight connector 3 to lane 4 (x in [10, 60]) or the left
    turn 5 (radius 11.75 m) to lane 6 north at x = 1.75; from lane 1 the right turn 7 (radius
    5 m) to lane 8 south at x = -5."""
    left = np.linspace(-np.pi / 2, 0, 30)
    right = np.linspace(np.pi / 2, 0, 20)
    lanes = [
        np.array([[-60, -1.75], [-10, -1.75]]),
        np.array([[-60, -5.25], [-10, -5.25]]),
        np.array([[-10, 1.75], [-60, 1.75]]),
        np.array([[-10, -1.75], [10, -1.75]]),
        np.array([[10, -1.75], [60, -1.75]]),
        np.stack([-10 + 11.75 * np.cos(left), 10 + 11.75 * np.sin(left)], 1),
        np.array([[1.75, 10], [1.75, 60]]),
        np.stack([-10 + 5 * np.cos(right), -10.25 + 5 * np.sin(right)], 1),
        np.array([[-5, -10.25], [-5, -60]]),
    ]
    succ = [[3, 5], [7], [], [4], [], [6], [], [8], []]
    n = len(lanes)
    none = np.full(n, -1, np.int32)
    return RoadMap(
        points=np.concatenate(lanes).astype(float),
        lane_start=np.concatenate([[0], np.cumsum([len(p) for p in lanes])]),
        width_m=np.full(n, 3.5), speed_limit_mps=np.full(n, 13.9), left=none, right=none,
        succ_start=np.concatenate([[0], np.cumsum([len(s) for s in succ])]),
        succ=np.array([x for s in succ for x in s], np.int32),
        junction=np.array([-1, -1, -1, 0, -1, 0, -1, 0, -1], np.int32),
        turn=np.zeros(n, np.int8), stop_lane=np.zeros(0, np.int32), stop_s=np.zeros(0),
        stop_signal=np.zeros(0, np.int32), signal_junction=np.zeros(0, np.int32),
        junction_center=np.zeros((1, 2)), junction_radius_m=np.array([15.0]),
    )


LANES = build_lane_table(_road())
# start lane and path of an actor: straight on, the left turn, the right turn, the opposite
# lane, straight on from the junction, on the left turn, on the right turn
ROUTES = [(0, [0, 3, 4]), (0, [0, 5, 6]), (1, [1, 7, 8]), (2, [2]), (3, [3, 4]),
          (5, [5, 6]), (7, [7, 8])]


def _pair(rng: np.random.Generator, kind: str):
    """Two actors: 'side' (lanes 0 and 1 at similar s: parallel neighbours), 'opposite'
    (lanes 0 and 2), 'follow' (one route), 'random' (any two routes)."""
    if kind == "side":
        pick = [int(rng.choice([0, 1])), 2]
    elif kind == "opposite":
        pick = [int(rng.choice([0, 1, 4])), 3]
    elif kind == "follow":
        pick = [int(rng.integers(len(ROUTES)))] * 2
    else:
        pick = [int(q) for q in rng.integers(len(ROUTES), size=2)]
    lane = np.array([ROUTES[p][0] for p in pick])
    length = LANES.length_m[lane]
    s = rng.uniform(0.1, 0.95) * length
    if kind in ("side", "opposite", "follow"):
        s[1] = np.clip(s[0] + rng.uniform(-8, 8) * (1 if kind != "opposite" else 3), 0, length[1])
    d, e = rng.uniform(-0.9, 0.9, 2), rng.uniform(-0.15, 0.15, 2)
    x, y, h = frame_pose(LANES, lane, s, d)
    v, a = rng.uniform(0.0, 14.0, 2), rng.uniform(-3.0, 2.0, 2)
    states = make_states(x, y, h + e, v, a, lane)
    cfg = SffConfig(procedure="brake-along-lane", reaction_s=float(rng.uniform(0, 0.8)),
                    margin_m=float(rng.uniform(0, 0.4)))
    paths = {i: np.array(ROUTES[p][1]) for i, p in enumerate(pick)}
    rows, lt = procedure_rows(states, LANES, cfg, brake_mps2=rng.uniform(3, 8, 2), t0_s=0.0,
                              paths=paths)
    end = float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, cfg))
    return rows, lt, cfg, end


def _distances(rows, lt, cfg, t: np.ndarray) -> np.ndarray:
    """Euclidean distance [m] of the two footprints at times t (n,) [s] (shapely)."""
    cx, cy, cyaw = poses(rows, lt, cfg.blend_m, np.broadcast_to(t, (2, t.size)))
    box = [shapely.polygons(rect_corners(cx[i], cy[i], cyaw[i], np.full(t.size, rows.half_len[i]),
                                         np.full(t.size, rows.half_wid[i]))) for i in range(2)]
    return shapely.distance(box[0], box[1])


def _bounds(rows, lt) -> np.ndarray:
    kr, lta = rows.kernel_rows, lane_args(lt)
    bd = np.empty((2, N_BOUNDS))
    lb = lane_bounds(lta)
    row_bounds(kr, lb, 0, bd[0])
    row_bounds(kr, lb, 1, bd[1])
    return bd


def test_a_cleared_window_keeps_the_footprints_apart():
    rng = np.random.default_rng(21)
    kinds = ("side", "opposite", "follow", "random")
    n_clear = {k: 0 for k in kinds}
    n_touch = 0
    for trial in range(240):
        kind = kinds[trial % 4]
        rows, lt, cfg, end = _pair(rng, kind)
        kr, lta = rows.kernel_rows, lane_args(lt)
        one, zero = np.array([1]), np.array([0])
        apart = window_clear(kr, lta, lane_bounds(lta), zero, one, np.zeros(1), np.array([end]),
                             cfg.blend_m, max_normal_rate(lta), PIECE_SLACK_M)[0]
        dist = _distances(rows, lt, cfg, np.linspace(0.0, end, N_DENSE))
        n_touch += dist.min() == 0.0
        if apart:
            n_clear[kind] += 1
            assert dist.min() >= PIECE_SLACK_M * (1 - 1e-9), (trial, kind, dist.min())
            rho, _ = exact_pair_rho(kr, lta, zero, one, np.zeros(1), np.array([end]),
                                    cfg.blend_m, 1e-9)
            assert rho[0] == 0.0
    # the test is not vacuous: windows of neighbours, opposite and random pairs clear (two
    # cars following in one lane close their gap on the lane axis: not for this bound), and
    # some pairs do touch
    assert min(n_clear["side"], n_clear["opposite"], n_clear["random"]) >= 10, n_clear
    assert n_touch >= 10


def test_a_cleared_piece_keeps_the_footprints_apart():
    """`axis_clear` on random pieces [u, w] of random windows, given the poses at the two ends
    only: wherever it clears, the footprints stay apart at dense times inside."""
    rng = np.random.default_rng(22)
    kinds = ("side", "opposite", "follow", "random")
    n_clear = 0
    n_tight = 0
    for trial in range(200):
        rows, lt, cfg, end = _pair(rng, kinds[trial % 4])
        bd = _bounds(rows, lt)
        for _ in range(4):
            u = rng.uniform(0.0, end)
            w = min(u + rng.exponential(0.6), end)
            t = np.array([u, w])
            cx, cy, cyaw = poses(rows, lt, cfg.blend_m, np.broadcast_to(t, (2, 2)))
            arcs = _arcs(rows, t)
            pu = (cx[0, 0], cy[0, 0], cyaw[0, 0], cx[1, 0], cy[1, 0], cyaw[1, 0])
            pw = (cx[0, 1], cy[0, 1], cyaw[0, 1], cx[1, 1], cy[1, 1], cyaw[1, 1])
            if not axis_clear(pu, pw, arcs, bd, cfg.blend_m, PIECE_SLACK_M):
                continue
            n_clear += 1
            dist = _distances(rows, lt, cfg, np.linspace(u, w, 201))
            assert dist.min() >= PIECE_SLACK_M * (1 - 1e-9), (trial, u, w, dist.min())
            n_tight += dist.min() < 1.0
    assert n_clear >= 100 and n_tight >= 10, (n_clear, n_tight)


def _arcs(rows, t: np.ndarray) -> tuple[float, float, float, float]:
    """Arc lengths [m] of rows 0 and 1 at times t = (u, w) [s] (`profile.distance`)."""
    out = []
    for i in range(2):
        for tt in t:
            out.append(float(distance(rows.v[i], rows.a[i], rows.reaction_s[i], rows.brake_mps2[i],
                                      tt)))
    return out[0], out[1], out[2], out[3]
