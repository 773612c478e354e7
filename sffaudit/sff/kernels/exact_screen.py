"""The sound screen of the along-lane exact potential (`kernels.exact_lane`): which parts of a
pair's window provably hold no overlap, found without the adaptive rule (numba).

Two bounds, both on the Euclidean distance D(t) >= 0 between the footprints A(t), B(t):

- Reach (`clear_until`; `reach_clears` for the whole window, without bisection): from the rows'
  start poses (at RT0 <= t0), D(t) > 0 while the start centre distance minus both circumradii
  minus 2 * `pairs.REACH_SLACK_M` exceeds g_a sigma_a(t) + g_b sigma_b(t) (g =
  `pairs.displacement_rate`, sigma the arc length since RT0, nondecreasing in t): the same bound
  as `pairs.first_reachable_slice` and `exact._cannot_meet`, in continuous time (bisection keeps
  the lower end, so it stays sound).
- Nodes (`node_gaps`, `fine_gaps` and the piece test of `exact_lane.lane_pair`): at each node,
  max(centre distance - both circumradii, `sat_gap`) <= D(t_k) (both are lower bounds). On a
  piece [u, w], with M(u, w) = p_a (s_a(w) - s_a(u)) + p_b (s_b(w) - s_b(u)) a bound on how far
  any footprint point moves (p = centre rate + half diagonal * padded heading rate, additive
  over sub-pieces), D(t) >= max(D(u) - M(u, t), D(w) - M(t, w)) >= (D(u) + D(w) - M(u, w)) / 2
  for every t in [u, w]; the piece is clear when (g_u + g_w - M(u, w)) / 2 > PIECE_SLACK_M
  (0.05 m for lane joints).

A piece cleared by either bound has area 0 at every instant, so skipping it leaves rho and the
worst node exactly as the adaptive rule would give them."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import (
    RA,
    RBRAKE,
    RHL,
    RHW,
    RREACT,
    RT0,
    RV,
    RX,
    RY,
    LaneArrays,
    RowArrays,
    fill_poses,
)
from sffaudit.sff.kernels.geometry import distance
from sffaudit.sff.kernels.pairs import EPS_T, displacement_rate

REACH_ITERS = 16  # bisection steps of `clear_until`
# screen buffer rows: 0 absolute node times [s], 1 1.0 where the coarse piece starting at the
# node is cleared by a span test, 2 node indices to evaluate (as floats), 3-5 and 6-8 poses of
# rows a, b (x, y [m], heading [rad]), 9 node gap [m], 10 1.0 once refined by SAT, 11-12 arc
# lengths of rows a, b since their RT0 [m], 13-20 compact scratch of `node_gaps`
SCR_ROWS = 21
MAX_NODES = 48  # coarse screen nodes per pair: <= 5 phases * (COARSE + 1)


@njit(cache=True, inline="always")
def sat_xy(xa: float, ya: float, ha: float, hla: float, hwa: float, xb: float, yb: float,
           hb: float, hlb: float, hwb: float) -> float:
    """Largest separating-axis gap [m] of box a (centre xa, ya [m], heading ha [rad], half
    sizes hla, hwa [m]) and box b over the four edge normals: a lower bound on their Euclidean
    distance (negative if they overlap)."""
    ca, sa = math.cos(ha), math.sin(ha)
    cb, sb = math.cos(hb), math.sin(hb)
    dx, dy = xa - xb, ya - yb
    best = -math.inf
    for j in range(4):
        if j == 0:
            nx, ny, own = cb, sb, hlb
        elif j == 1:
            nx, ny, own = -sb, cb, hwb
        elif j == 2:
            nx, ny, own = ca, sa, hla
        else:
            nx, ny, own = -sa, ca, hwa
        if j < 2:
            proj = hla * abs(nx * ca + ny * sa) + hwa * abs(-nx * sa + ny * ca)
        else:
            proj = hlb * abs(nx * cb + ny * sb) + hwb * abs(-nx * sb + ny * cb)
        best = max(best, abs(nx * dx + ny * dy) - own - proj)
    return best


@njit(cache=True, inline="always")
def _start_gap(rm: np.ndarray, a: int, b: int, t0: float, slack_m: float) -> float:
    """Start centre distance of rows a, b minus both circumradii and slack_m [m]; -inf when
    t0 [s] precedes a row's RT0 (nothing is proven then)."""
    if t0 < rm[a, RT0] - EPS_T or t0 < rm[b, RT0] - EPS_T:
        return -math.inf
    rad = math.hypot(rm[a, RHL], rm[a, RHW]) + math.hypot(rm[b, RHL], rm[b, RHW])
    return math.hypot(rm[a, RX] - rm[b, RX], rm[a, RY] - rm[b, RY]) - rad - slack_m


@njit(cache=True, inline="always")
def _reach(rm: np.ndarray, a: int, b: int, t: float, ga: float, gb: float) -> float:
    """g_a sigma_a(t) + g_b sigma_b(t) [m] at absolute time t [s] (module docstring)."""
    return (ga * distance(rm[a, RV], rm[a, RA], rm[a, RREACT], rm[a, RBRAKE], t - rm[a, RT0])
            + gb * distance(rm[b, RV], rm[b, RA], rm[b, RREACT], rm[b, RBRAKE], t - rm[b, RT0]))


@njit(cache=True)
def reach_clears(
    rm: np.ndarray, a: int, b: int, t0: float, t1: float, kappa: float, blend_m: float,
    slack_m: float,
) -> bool:
    """True exactly when `clear_until` (same arguments) returns t1 [s], without its bisection:
    the reach bound clears the whole window [t0, t1]."""
    gap = _start_gap(rm, a, b, t0, slack_m)
    if not gap > 0.0:
        return False
    ga = displacement_rate(rm, a, kappa, blend_m)
    gb = displacement_rate(rm, b, kappa, blend_m)
    return _reach(rm, a, b, t1, ga, gb) < gap


@njit(cache=True)
def clear_until(
    rm: np.ndarray, a: int, b: int, t0: float, t1: float, kappa: float, blend_m: float,
    slack_m: float,
) -> float:
    """A time t_c in [t0, t1] [s] such that rows a, b provably do not overlap on [t0, t_c]
    (reach bound, module docstring, with `slack_m` [m] taken off the start gap); t0 when
    nothing is proven (then [t0, t0] is claimed only, which the callers never skip), t1 only
    when the whole window is clear."""
    gap = _start_gap(rm, a, b, t0, slack_m)
    if not gap > 0.0:
        return t0
    ga = displacement_rate(rm, a, kappa, blend_m)
    gb = displacement_rate(rm, b, kappa, blend_m)
    if _reach(rm, a, b, t1, ga, gb) < gap:
        return t1
    lo, hi = t0, t1  # reach(lo) < gap (or lo == t0), reach(hi) >= gap
    for _ in range(REACH_ITERS):
        mid = 0.5 * (lo + hi)
        if _reach(rm, a, b, mid, ga, gb) < gap:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def node_gaps(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, blend_m: float, scr: np.ndarray, m: int
) -> None:
    """For the m screen nodes k = scr[2, :m] (as floats): poses of rows a, b at the absolute
    times scr[0, k] [s] (one `fill_poses` call per row) into scr[3:6, k], scr[6:9, k], the
    circle gap (centre distance - both circumradii) [m], a lower bound on their distance,
    into scr[9, k], scr[10, k] = 0 (not yet refined), and the arc lengths
    (`geometry.distance`) [m] into scr[11:13, k]. scr (SCR_ROWS, >= the nodes)."""
    rm = ra.rm
    for j in range(m):
        k = int(scr[2, j])
        scr[13, j], scr[14, j] = scr[0, k] - rm[a, RT0], scr[0, k] - rm[b, RT0]
    fill_poses(ra, a, blend_m, scr[13], m, lt, scr[15:18])
    fill_poses(ra, b, blend_m, scr[14], m, lt, scr[18:21])
    rad = math.hypot(rm[a, RHL], rm[a, RHW]) + math.hypot(rm[b, RHL], rm[b, RHW])
    for j in range(m):
        k = int(scr[2, j])
        for r in range(6):
            scr[3 + r, k] = scr[15 + r, j]
        scr[9, k] = math.hypot(scr[3, k] - scr[6, k], scr[4, k] - scr[7, k]) - rad
        scr[10, k] = 0.0
        scr[11, k] = distance(rm[a, RV], rm[a, RA], rm[a, RREACT], rm[a, RBRAKE], scr[13, j])
        scr[12, k] = distance(rm[b, RV], rm[b, RA], rm[b, RREACT], rm[b, RBRAKE], scr[14, j])


@njit(cache=True, inline="always")
def refine(rm: np.ndarray, a: int, b: int, scr: np.ndarray, k: int) -> None:
    """Raise the gap scr[9, k] [m] of screen node k to the separating-axis gap if larger
    (once; both are lower bounds on the footprints' distance)."""
    if scr[10, k] == 0.0:
        scr[10, k] = 1.0
        scr[9, k] = max(scr[9, k], sat_xy(scr[3, k], scr[4, k], scr[5, k], rm[a, RHL],
                                          rm[a, RHW], scr[6, k], scr[7, k], scr[8, k],
                                          rm[b, RHL], rm[b, RHW]))


@njit(cache=True)
def fine_gaps(
    ra: RowArrays, lt: LaneArrays, a: int, b: int, blend_m: float, u: float, w: float, n: int,
    tau: np.ndarray, pa: np.ndarray, pb: np.ndarray, out: np.ndarray,
) -> None:
    """max(circle gap, separating-axis gap) [m] of rows a, b at the n + 1 times
    u + (w - u) k / n [s] into out[:n + 1] (poses into pa, pb (3, >= n + 1); tau (2, >= n + 1)
    scratch)."""
    rm = ra.rm
    for k in range(n + 1):
        t = u + (w - u) * k / n
        tau[0, k], tau[1, k] = t - rm[a, RT0], t - rm[b, RT0]
    fill_poses(ra, a, blend_m, tau[0], n + 1, lt, pa)
    fill_poses(ra, b, blend_m, tau[1], n + 1, lt, pb)
    hla, hwa, hlb, hwb = rm[a, RHL], rm[a, RHW], rm[b, RHL], rm[b, RHW]
    rad = math.hypot(hla, hwa) + math.hypot(hlb, hwb)
    for k in range(n + 1):
        circ = math.hypot(pa[0, k] - pb[0, k], pa[1, k] - pb[1, k]) - rad
        out[k] = max(circ, sat_xy(pa[0, k], pa[1, k], pa[2, k], hla, hwa,
                                  pb[0, k], pb[1, k], pb[2, k], hlb, hwb))
