"""The bundled town: 9 signalised 4-way crossroads in a 3x3 grid, 2 lanes per direction, the
border arms joined pairwise by loop roads so the lane graph is strongly connected.

`build_town(cfg)` returns a `sffaudit.log.RoadMap`; `simulator.lanes.LaneGeometry` derives what
simulation needs from any RoadMap (re-exported here for the policies that import it from here).

Arms / directions are numbered 0 = east, 1 = north, 2 = west, 3 = south. A crossroad's signal
group `4 * junction + arm` governs the traffic arriving from that arm; `extra["signal_axis"]`
says 0 for north-south approaches and 1 for east-west ones.
"""

from __future__ import annotations

import numpy as np

from sffaudit.log import RoadMap
from sffaudit.log.roadmap import TURN_LEFT, TURN_NONE, TURN_RIGHT, TURN_STRAIGHT
from simulator.config import TownConfig
from simulator.lanes import resample

_DIRS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
# Perimeter pairing of the 12 border arms, (col, row, arm): joined by loop roads.
_BORDER_PAIRS = (
    ((0, 0, 3), (1, 0, 3)),
    ((2, 0, 3), (2, 0, 0)),
    ((2, 1, 0), (2, 2, 0)),
    ((2, 2, 1), (1, 2, 1)),
    ((0, 2, 1), (0, 2, 2)),
    ((0, 1, 2), (0, 0, 2)),
)


def _bezier(p0, t0, p3, t3, k_m: float, n: int = 400) -> np.ndarray:
    """(n, 2) cubic Bezier from p0 leaving along unit t0 to p3 arriving along unit t3."""
    u = np.linspace(0.0, 1.0, n)[:, None]
    p1, p2 = p0 + k_m * t0, p3 - k_m * t3
    return (1 - u) ** 3 * p0 + 3 * (1 - u) ** 2 * u * p1 + 3 * (1 - u) * u**2 * p2 + u**3 * p3


def _offset(axis: np.ndarray, off_m: float) -> np.ndarray:
    """Shift a dense polyline `off_m` to its right."""
    d = np.gradient(axis, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    right = np.stack([d[:, 1], -d[:, 0]], axis=1)
    return axis + off_m * right


def min_radius_m(poly: np.ndarray) -> float:
    """Smallest radius of curvature of a polyline [m] (inf for a straight line)."""
    d = np.diff(poly, axis=0)
    h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ds = 0.5 * (np.linalg.norm(d[1:], axis=1) + np.linalg.norm(d[:-1], axis=1))
    kappa = np.abs(np.diff(h)) / np.maximum(ds, 1e-9)
    return float(1.0 / kappa.max()) if kappa.size and kappa.max() > 1e-9 else float("inf")


def _loop_axis(pa, ta, pb, tb) -> np.ndarray:
    """Road axis of a border loop from pa (leaving along ta) to pb (arriving along tb); the
    Bezier control length is chosen to maximise the smallest radius."""
    best, best_r = None, -1.0
    for k in np.arange(30.0, 160.0, 5.0):
        c = _bezier(pa, ta, pb, tb, float(k))
        r = min_radius_m(c[::8])
        if r > best_r:
            best, best_r = c, r
    return best


def build_town(cfg: TownConfig | None = None) -> RoadMap:
    """The 3x3 town as a RoadMap (lanes sampled every `cfg.point_spacing_m`)."""
    cfg = cfg or TownConfig()
    w, h, B = cfg.lane_width_m, cfg.junction_half_m, cfg.block_m
    v_lim = cfg.speed_limit_kmh / 3.6
    centers = np.array([[i * B, j * B] for j in range(3) for i in range(3)], dtype=np.float64)

    def jid(i: int, j: int) -> int:
        return j * 3 + i

    lanes: list[np.ndarray] = []
    meta: list[dict] = []  # junction, turn
    in_lane: dict[tuple[int, int, int], int] = {}  # (junction, arm came from, k) -> lane
    out_lane: dict[tuple[int, int, int], int] = {}  # (junction, arm left by, k) -> lane

    def add(poly: np.ndarray, junction: int = -1, turn: int = TURN_NONE) -> int:
        lanes.append(resample(poly, cfg.point_spacing_m))
        meta.append({"junction": junction, "turn": turn})
        return len(lanes) - 1

    # Internal roads between neighbouring crossroads, both directions, lane 0 = left (inner).
    for j in range(3):
        for i in range(3):
            for arm in (0, 1):  # east and north neighbour
                ni, nj = i + (arm == 0), j + (arm == 1)
                if ni > 2 or nj > 2:
                    continue
                for a_from, a_to, (ci, cj), (di, dj) in (
                    (arm, arm + 2, (i, j), (ni, nj)),
                    (arm + 2, arm, (ni, nj), (i, j)),
                ):
                    u = _DIRS[a_from]
                    r = np.array([u[1], -u[0]])
                    for k in range(2):
                        off = (k + 0.5) * w * r
                        p0 = centers[jid(ci, cj)] + u * h + off
                        p1 = centers[jid(di, dj)] - u * h + off
                        ln = add(np.stack([p0, p1]))
                        out_lane[(jid(ci, cj), a_from, k)] = ln
                        in_lane[(jid(di, dj), a_to, k)] = ln

    # Border loops: leave crossroad A by its border arm, come back into crossroad B.
    for (ia, ja, aa), (ib, jb, ab) in _BORDER_PAIRS:
        ca, cb = centers[jid(ia, ja)], centers[jid(ib, jb)]
        da, db = _DIRS[aa], _DIRS[ab]
        pa0, pa1 = ca + da * h, ca + da * (h + cfg.border_stub_m)
        pb0, pb1 = cb + db * h, cb + db * (h + cfg.border_stub_m)
        axis = np.concatenate(
            [
                np.linspace(pa0, pa1, 40, endpoint=False),
                _loop_axis(pa1, da, pb1, -db),
                np.linspace(pb1, pb0, 40)[1:],
            ]
        )
        for k in range(2):
            fwd = add(_offset(axis, (k + 0.5) * w))
            out_lane[(jid(ia, ja), aa, k)] = fwd
            in_lane[(jid(ib, jb), ab, k)] = fwd
            back = add(_offset(axis[::-1], (k + 0.5) * w))
            out_lane[(jid(ib, jb), ab, k)] = back
            in_lane[(jid(ia, ja), aa, k)] = back

    n_road = len(lanes)
    succ: list[list[int]] = [[] for _ in range(n_road)]
    # Connectors: straight from both lanes, left from the left lane, right from the right lane.
    for J in range(9):
        c = centers[J]
        for a in range(4):
            u_in = -_DIRS[a]
            r_in = np.array([u_in[1], -u_in[0]])
            for b, turn, ks in (
                ((a + 2) % 4, TURN_STRAIGHT, ((0, 0), (1, 1))),
                ((a + 3) % 4, TURN_LEFT, ((0, 0),)),
                ((a + 1) % 4, TURN_RIGHT, ((1, 1),)),
            ):
                u_out = _DIRS[b]
                r_out = np.array([u_out[1], -u_out[0]])
                for k_in, k_out in ks:
                    src, dst = in_lane[(J, a, k_in)], out_lane[(J, b, k_out)]
                    p0 = c - u_in * h + (k_in + 0.5) * w * r_in
                    p3 = c + u_out * h + (k_out + 0.5) * w * r_out
                    if turn == TURN_STRAIGHT:
                        poly = np.stack([p0, p3])
                    else:
                        chord = float(np.linalg.norm(p3 - p0))
                        poly = _bezier(p0, u_in, p3, u_out, 0.5523 * chord / np.sqrt(2.0))
                    ln = add(poly, J, turn)
                    succ.append([dst])
                    succ[src].append(ln)

    n = len(lanes)
    left = np.full(n, -1, dtype=np.int32)
    right = np.full(n, -1, dtype=np.int32)
    for (J, a, k), ln in out_lane.items():
        if k == 0:
            right[ln] = out_lane[(J, a, 1)]
        else:
            left[ln] = out_lane[(J, a, 0)]
    speed = np.full(n, v_lim)
    for ln, poly in enumerate(lanes):
        r = min_radius_m(poly)
        if np.isfinite(r):
            speed[ln] = min(v_lim, float(np.sqrt(cfg.turn_lateral_accel_mps2 * r)))

    stop_keys = sorted(in_lane.items(), key=lambda kv: kv[1])
    counts = np.array([p.shape[0] for p in lanes], dtype=np.int64)
    return RoadMap(
        points=np.concatenate(lanes),
        lane_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        width_m=np.full(n, w),
        speed_limit_mps=speed,
        left=left,
        right=right,
        succ_start=np.concatenate([[0], np.cumsum([len(s) for s in succ])]).astype(np.int64),
        succ=np.array([x for s in succ for x in s], dtype=np.int32),
        junction=np.array([m["junction"] for m in meta], dtype=np.int32),
        turn=np.array([m["turn"] for m in meta], dtype=np.int8),
        stop_lane=np.array([ln for _, ln in stop_keys], dtype=np.int32),
        stop_s=np.array(
            [
                float(np.sum(np.linalg.norm(np.diff(lanes[ln], axis=0), axis=1)))
                for _, ln in stop_keys
            ]
        ),
        stop_signal=np.array([4 * J + a for (J, a, _k), _ in stop_keys], dtype=np.int32),
        signal_junction=np.repeat(np.arange(9, dtype=np.int32), 4),
        junction_center=centers,
        junction_radius_m=np.full(9, h * np.sqrt(2.0)),
        name="sffaudit-town-3x3",
        extra={"signal_axis": [int(a % 2 == 0) for _ in range(9) for a in range(4)]},
    )
