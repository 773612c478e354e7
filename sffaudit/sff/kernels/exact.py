"""The spacetime potential of row pairs in continuous time (numba).

rho_AB = integral over absolute time t in [t0, t_end) of area(A(t) cap B(t)) dt [m^2 s], each
row's footprint (half sizes RHL, RHW of `RowArrays`, margin included) at its own elapsed time
t - RT0, poses as `claims.fill_poses` gives them. The lower row of a pair is clipped by the
higher one (`geometry.rect_area`), so rho is exactly symmetric.

Both rows brake straight (RALONG == 0): EXACT. Each footprint translates along its fixed heading
by an arc length s(t) that is quadratic in t on each motion phase (reaction with the current
acceleration, cut short when a negative one reaches v = 0; braking at RBRAKE; rest). On a phase
the relative offset of the centres is quadratic in t, so each separating-axis coordinate
g_k(t) = n_k . (p_A(t) - p_B(t)) (k over the four edge normals of the two boxes) is a quadratic.
A corner of one box crosses the supporting line of an edge of the other exactly when some g_k
equals one of its eight levels (+-own half size +- the other box's two projected half sizes):
a quadratic equation, solved in closed form (a root is kept only where the corner is on the
edge segment, within 1e-6 m: crossing the line elsewhere changes nothing). Between those
event times (and the phase breakpoints) the overlap polygon keeps its combinatorics, its
vertices are affine in (s_A, s_B), so its area is a polynomial of degree <= 4 in t, and
3-point Gauss-Legendre (exact to degree 5) integrates it exactly. The support (positive
overlap) is found first from the extreme levels only (the separating-axis test, exact for
boxes), so disjoint phases cost a few square roots and no clipping.

Either row braking along a lane (RALONG != 0): adaptive Gauss-Kronrod (`exact_lane`: 3-point
Gauss embedded in 7-point Kronrod, exact to degree 5 and 11, plus the two interval ends). Each
motion phase is cut into up to 8 coarse pieces, each coarse piece into pieces short enough that
the relative motion within one stays below the smallest half size; a (coarse or fine) piece is
skipped only when the separating-axis gap of the exact poses at its two ends, minus how far any
footprint point can move in between (padded rate, plus 0.05 m for lane joints), proves the
footprints stay apart, or when the directional bound of `exact_axis` does (the
projections of the two footprints on one fixed edge normal stay apart: how far a point
moves along that axis is bounded from the lane's heading there and the curvature, chord and
joint bounds of the lanes the claim actually covers, so two cars in neighbouring parallel
lanes keep their lateral gap whatever their speed). Before any of that a sound screen clears
what it can cheaply, so the rule only sees suspect pieces: first, for all pairs in one loop
with inline poses (`exact_axis.window_clear`), the whole window by the reach bound or by the
directional bound on the one piece [t0, t_end) or on its four quarters (four to ten poses a
pair); then per pair (`exact_screen`) the window up to the first time the two could
touch (reach bound from the start poses, as `pairs.first_reachable_slice` in continuous
time), spans of four coarse pieces whose two end nodes (all first-round nodes of a pair in
one `fill_poses` call per row) pass either gap-minus-motion test, and the final rest phase
when the last node's gap exceeds the motion left; a cleared piece has area 0 at every
instant, so rho is unchanged bit for bit (checked on both 5000-step town logs). Where an
edge of the contact (area 0 on one side) lies inside a subinterval it is located (regula
falsi on the separating-axis gap, which changes sign exactly there) and the subinterval split
at it; otherwise a subinterval is accepted when
|K7 - G3| <= rel_tol * max(|rho so far|, |K7|) or <= 1e-12 m^2 s, else bisected, up to depth 24.
Error: |K7 - G3| is the error estimate of the cruder rule, so for a smooth area it bounds the
accepted K7's error with a wide margin; it is an estimate, not a proof. A contact that starts
and ends between two nodes of a piece (a grazing contact: its area is then tiny) is missed, and
a corner crossing an edge inside a subinterval is a kink the estimate may under-rate.
Measured on the 5000-step, 51-actor synthetic town log (straight lanes, actors on the centre
lines, so brake-along-lane moves exactly as brake-straight and the exact method is the
reference), 19,066 pair-steps with rho > 0, rel_tol 1e-9: median relative error 2e-13, 99th
percentile 1.2e-6; 28 contacts of rho <= 2.4e-5 m^2 s missed.

Speed (thread CPU time of exact_pair_rho over all candidate pairs of the audit, on a shared
2-core machine), 5000-step, 51-actor town logs `record --policy autopilot --aggression
intermediate --seed 0` (115,467 candidate pair-steps, 1,901 with rho > 0) and `--seed 1`
(129,720; 1,045): the zero pairs the reach bound does not clear (104,437; 110,398) cost 10.7
(8.0) us a pair before the directional bound and 3.3 (3.1) us with it, 96 % of them cleared
by `window_clear`; exact_pair_rho over the log 1.30 (1.04) s before, 0.47 (0.41) s with it.

Two standing rows (`exact_parts.standing`: no speed, an acceleration <= 0, so a reaction time
holds no motion) open no motion phase: the area is constant and rho is area * (t_end - t0)
from one overlap, no quadrature, no slice grid, no end effects (tests/sff/test_exact_standing.py
against shapely). 51 cars stacked on one spot for 300 steps (tests/robustness, 382,500
overlapping pair-steps): exact_pair_rho 3.45 s -> 1.16 s CPU with this closed form.

What the grid sum `potential.pair_rho` (sum over slices k * dt in [t0, t_end] of area * dt)
gets wrong: both window ends count at full weight (a closed window holds one slice too many
whenever t_end falls on the grid; the rectangle rule is first order) and a short contact gets
a handful of slices or none. Measured against this kernel on the 1,020 random pairs of
tests/sff/test_exact_potential.py (six families, dt 0.1 s, tail 1 s, t0 = 0 on the grid;
`python tests/sff/test_exact_potential.py`), |grid - exact| / exact over the 414 pairs with
exact > 0: median 0.053, 90th percentile 0.50, max 530 (a brief contact hit by one slice at
full weight); per family medians 0.013 (head-on) ... 0.11 (random). On a 5000-step, 51-actor
synthetic town log (191,345 candidate pair-steps) the median is 0.012.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sffaudit.sff.kernels.claims import (
    RALONG,
    LaneArrays,
    RowArrays,
)
from sffaudit.sff.kernels.exact_axis import N_BOUNDS, lane_bounds, window_clear
from sffaudit.sff.kernels.exact_lane import DEPTH_CAP, MAX_PIECES, PIECE_SLACK_M, lane_pair
from sffaudit.sff.kernels.exact_parts import straight_pair
from sffaudit.sff.kernels.exact_screen import MAX_NODES, SCR_ROWS, reach_clears
from sffaudit.sff.kernels.pairs import REACH_SLACK_M, max_normal_rate


@njit(cache=True, inline="always")
def _cannot_meet(
    rm: np.ndarray, a: int, b: int, t0: float, t1: float, kappa: float, blend_m: float
) -> bool:
    """True only if rows a, b provably never overlap in [t0, t1): the reach bound
    (`exact_screen.reach_clears`, the whole-window case of `clear_until`) clears the whole
    window, with a slack of 1e-9 m when both brake straight and 2 * REACH_SLACK_M when a row
    follows a lane. Never True if t0 precedes a row's RT0."""
    straight = rm[a, RALONG] == 0.0 and rm[b, RALONG] == 0.0
    slack = 1e-9 if straight else 2.0 * REACH_SLACK_M
    return t1 > t0 and reach_clears(rm, a, b, t0, t1, kappa, blend_m, slack)


@njit(cache=True)
def cannot_meet(
    ra: RowArrays, lt: LaneArrays, ia: np.ndarray, ib: np.ndarray, t0_s: np.ndarray,
    t_end_s: np.ndarray, blend_m: float,
) -> np.ndarray:
    """(P,) bool: the early-out of `exact_pair_rho` for row pairs (ia, ib) (P,) over windows
    [t0_s, t_end_s) (P,) [s]; True means rho is 0 without any clipping."""
    kappa = max_normal_rate(lt)
    out = np.zeros(ia.shape[0], np.bool_)
    for q in range(ia.shape[0]):
        a, b = min(ia[q], ib[q]), max(ia[q], ib[q])
        out[q] = _cannot_meet(ra.rm, a, b, t0_s[q], t_end_s[q], kappa, blend_m)
    return out


@njit(cache=True)
def exact_pair_rho(
    ra: RowArrays, lt: LaneArrays, ia: np.ndarray, ib: np.ndarray, t0_s: np.ndarray,
    t_end_s: np.ndarray, blend_m: float, rel_tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Spacetime potential of row pairs in continuous time.

    ra, lt: the rows and lane tables (`kernels.claims`); ia, ib (P,) int64 row indices;
    t0_s, t_end_s (P,) [s] the absolute window [t0, t_end) of each pair; blend_m [m] the
    along-lane blend distance; rel_tol the along-lane rule's relative tolerance (unused when
    both rows brake straight: exact). Returns rho (P,) [m^2 s] = integral over the window of
    the overlap area of the two footprints, each at its own elapsed time t - RT0, and
    t_worst_s (P,) [s] the quadrature node of the largest overlap seen (NaN when rho == 0).
    Fixed scratch buffers, no allocation per pair."""
    rm = ra.rm
    p = ia.shape[0]
    rho = np.zeros(p)
    t_worst = np.full(p, np.nan)
    kappa = max_normal_rate(lt)
    buf = np.empty((4, 8))
    brk = np.empty(8)
    ev = np.empty(24)
    inner = np.empty(72)
    geo = np.empty((4, 26))
    kk = MAX_PIECES + 1
    tau = np.empty((2, kk))
    pa = np.empty((6, kk))
    pb = np.empty((6, kk))
    area = np.empty(kk)
    gaps = np.empty((4, kk))
    ntau = np.empty((2, 9))
    stack = np.empty((DEPTH_CAP + 2, 4))
    scr = np.empty((SCR_ROWS, MAX_NODES))
    bd = np.empty((2, N_BOUNDS))
    lb = lane_bounds(lt)
    apart = window_clear(ra, lt, lb, ia, ib, t0_s, t_end_s, blend_m, kappa, PIECE_SLACK_M)
    for q in range(p):
        a, b = min(ia[q], ib[q]), max(ia[q], ib[q])
        t0, t1 = t0_s[q], t_end_s[q]
        if not t1 > t0 or apart[q] or _cannot_meet(rm, a, b, t0, t1, kappa, blend_m):
            continue
        if rm[a, RALONG] == 0.0 and rm[b, RALONG] == 0.0:
            acc, _, tw = straight_pair(rm, a, b, t0, t1, brk, ev, inner, geo, buf)
        else:
            acc, _, tw = lane_pair(ra, lt, a, b, t0, t1, blend_m, rel_tol, kappa, lb, brk,
                                    tau, pa, pb, area, gaps, ntau, stack, buf, scr, bd)
        rho[q] = acc
        if acc > 0.0:
            t_worst[q] = tw
    return rho, t_worst
