"""The SFF theorem for the exact potential: under exact execution of both procedures the
potential never rises, and it falls by exactly the overlap lived through.

2,004 random pairs (exact_cases, reaction 0, brake-straight). Both actors execute their
procedures in closed form (the oracle's kinematics) to t0 = k h for h = 0.05, 0.1, 0.037 s; the
potential is recomputed from the new states through the audit's rows (`build_rows`, absolute
t0) with the audit's end rule (`claims.end_time`).
"""

from __future__ import annotations

import exact_oracle as oracle
import numpy as np
import pytest
from exact_cases import FAMILIES, all_cases

from sffaudit.sff import SffConfig
from sffaudit.sff.claims import end_time
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import exact_pair_rho
from sffaudit.sff.procedure import ProcedureRows, build_rows

CFG = SffConfig(procedure="brake-straight", reaction_s=0.0, margin_m=0.0, tail_s=1.0)
N_STEPS = 6
TOL = 1e-9  # a rise beyond TOL * max(1, rho) [m^2 s] fails


def _pairs() -> list[tuple[dict, dict]]:
    """Pairs with the margin baked into the sizes (reaction 0 throughout)."""
    out = []
    for cs in all_cases(334, seed=11).values():
        for a, b, _, m in cs:
            out.append(tuple({**box, "length_m": box["length_m"] + 2 * m,
                              "width_m": box["width_m"] + 2 * m} for box in (a, b)))
    return out


PAIRS = _pairs()
P = len(PAIRS)
IA, IB = 2 * np.arange(P), 2 * np.arange(P) + 1


def _rows(boxes: list[dict], t0: float) -> ProcedureRows:
    def col(key: str) -> np.ndarray:
        return np.array([bx.get(key, 0.0) for bx in boxes], dtype=np.float64)

    m = len(boxes)
    return build_rows(
        x=col("x_m"), y=col("y_m"), yaw=col("yaw_rad"), v=col("v_mps"), a=col("accel_mps2"),
        length_m=col("length_m"), width_m=col("width_m"), lane=np.zeros(m, np.int64),
        t0_s=np.full(m, t0), reaction_s=np.zeros(m), brake_mps2=col("brake_mps2"),
        margin_m=0.0, along_lane=False, lanes=None,
    )


def _rho(rows: ProcedureRows, t0: float, t1: np.ndarray | None = None) -> np.ndarray:
    if t1 is None:
        t1 = end_time(rows.stop_t_s[IA], rows.stop_t_s[IB], t0, CFG)
    rho, _ = exact_pair_rho(rows.kernel_rows, lane_args(None), IA, IB, np.full(P, t0), t1,
                            CFG.blend_m, 1e-9)
    return rho


BOXES = [box for pair in PAIRS for box in pair]
MOTIONS = [oracle.Motion.of(box, 0.0, 0.0) for box in BOXES]


def _boxes_at(t: float) -> list[dict]:
    """Every box's state after executing its procedure for t [s] (closed form)."""
    return [m.after(box, t) for m, box in zip(MOTIONS, BOXES, strict=True)]


@pytest.fixture(scope="module")
def runs() -> dict[float, list[tuple[ProcedureRows, np.ndarray]]]:
    """Per step size: the rows and potentials at t0 = k h, k = 0 ... N_STEPS."""
    out = {}
    for h in (0.05, 0.1, 0.037):
        seq = []
        for k in range(N_STEPS + 1):
            rows = _rows(_boxes_at(k * h), k * h)
            seq.append((rows, _rho(rows, k * h)))
        out[h] = seq
    return out


def test_the_horizon_cap_does_not_bind(runs):
    rows, _ = runs[0.1][0]
    end = np.maximum(rows.stop_t_s[IA], rows.stop_t_s[IB]) + CFG.tail_s
    assert end.max() < CFG.max_horizon_s
    assert P >= 2000


@pytest.mark.parametrize("h", [0.05, 0.1, 0.037])
def test_rho_never_rises(runs, h):
    seq = runs[h]
    n_fall = 0
    for (_, before), (_, after) in zip(seq[:-1], seq[1:], strict=True):
        rise = after - before
        assert np.all(rise <= TOL * np.maximum(1.0, before)), rise.max()
        n_fall += int(np.sum(rise < -1e-6))
    assert n_fall >= 200  # many pairs live through overlap: the check is not vacuous
    assert np.sum(seq[0][1] > 0) >= 500


def _end(rows: ProcedureRows, t0: float) -> np.ndarray:
    return end_time(rows.stop_t_s[IA], rows.stop_t_s[IB], t0, CFG)


@pytest.mark.parametrize("h", [0.05, 0.1, 0.037])
def test_drop_is_the_overlap_lived_through(runs, h):
    """While an actor of the pair still moves, the audit's end (last stop + tail) is the same
    absolute time before and after the step, and rho falls by exactly the overlap of
    [t0, t0 + h). Once both stand still, their stop time is "now" and the end slides with it:
    rho is then area * tail, constant (no rise, no fall)."""
    seq = runs[h]
    n_moving = n_still = 0
    for k in range(N_STEPS):
        (rows, before), (new, after) = seq[k], seq[k + 1]
        lived = _rho(rows, k * h, np.full(P, (k + 1) * h))
        fixed = np.abs(_end(new, (k + 1) * h) - _end(rows, k * h)) <= 1e-9
        gap = np.abs((before - after) - lived)
        assert np.all(gap[fixed] <= TOL * np.maximum(1.0, before[fixed]))
        still = ~fixed  # both stopped at the new t0: rho = final overlap * tail
        tail = _rho(new, (k + 1) * h, np.full(P, (k + 1) * h + 1e-3)) / 1e-3 * CFG.tail_s
        assert np.allclose(after[still], tail[still], rtol=1e-9, atol=1e-12)
        n_moving += int(np.sum(fixed & (lived > 0)))
        n_still += int(np.sum(still & (after > 0)))
    assert n_moving >= 300 and n_still >= 50


@pytest.mark.parametrize("h", [0.05, 0.1, 0.037])
def test_a_held_end_falls_by_the_lived_overlap(runs, h):
    """With the old absolute end held fixed, the fall is exactly the lived overlap for every
    pair, standing ones included."""
    seq = runs[h]
    end0 = _end(seq[0][0], 0.0)
    before = seq[0][1]
    for k in range(1, N_STEPS + 1):
        rows_prev = seq[k - 1][0]
        after = _rho(seq[k][0], k * h, end0)
        lived = _rho(rows_prev, (k - 1) * h, np.full(P, k * h))
        assert np.all(np.abs((before - after) - lived) <= TOL * np.maximum(1.0, before))
        before = after


def test_lived_overlap_matches_the_oracle(runs):
    """For a subset, the overlap of [t0, t0 + h) against the oracle's integral."""
    h = 0.1
    rows, _ = runs[h][2]
    lived = _rho(rows, 2 * h, np.full(P, 3 * h))
    boxes = _boxes_at(2 * h)
    hits = np.flatnonzero(lived > 0)
    assert hits.size >= 150
    for q in hits[:150]:
        ma = oracle.Motion.of(boxes[2 * q], 0.0, 0.0)
        mb = oracle.Motion.of(boxes[2 * q + 1], 0.0, 0.0)
        ref, _ = oracle.integral(ma, mb, 0.0, h)
        assert abs(lived[q] - ref) <= 1e-6 * ref + 1e-9, (q, lived[q], ref)


def test_a_sliding_horizon_breaks_the_theorem():
    """The check has teeth: with t_end = t0 + 3 s (a horizon that slides with "now") new
    overlap enters the window and rho rises for some pairs."""
    h = 0.1
    before = _rho(_rows(_boxes_at(0.0), 0.0), 0.0, np.full(P, 3.0))
    after = _rho(_rows(_boxes_at(h), h), h, np.full(P, 3.0 + h))
    assert np.sum(after - before > 1e-3) >= 10


def test_families_all_take_part():
    assert len(PAIRS) == 334 * len(FAMILIES)
