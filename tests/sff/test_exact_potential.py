"""box_pair_potential against an independent exact oracle (exact_oracle.py) on 1,020 random
pairs in six families, closed forms, validation, and the audit's row path.

Run as a script to print the grid sum's error against the exact potential:
`.venv/bin/python tests/sff/test_exact_potential.py`.
"""

from __future__ import annotations

import math

import exact_oracle as oracle
import numpy as np
import pytest
from exact_cases import FAMILIES, all_cases

from sffaudit.errors import ConfigError
from sffaudit.log.types import StateSeries
from sffaudit.sff import SffConfig, audit_pairs, box_pair_potential
from sffaudit.sff.claims import end_time, n_slices
from sffaudit.sff.exact import box_rows
from sffaudit.sff.kernels.claims import lane_args
from sffaudit.sff.kernels.exact import exact_pair_rho
from sffaudit.sff.kernels.pairs import broad_phase
from sffaudit.sff.kernels.potential import pair_rho
from sffaudit.sff.procedure import build_rows

PER_FAMILY = 170  # 6 x 170 = 1,020 pairs
REL, ABS = 1e-6, 1e-9
CASES = all_cases(PER_FAMILY, seed=7)


def _kw(case: tuple) -> dict:
    return {"reaction_s": case[2], "margin_m": case[3]}


@pytest.fixture(scope="module")
def results() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(production, oracle) potentials per family."""
    out = {}
    for fam in FAMILIES:
        got = np.array([box_pair_potential(c[0], c[1], **_kw(c)) for c in CASES[fam]])
        ref = np.array([oracle.potential(c[0], c[1], **_kw(c)) for c in CASES[fam]])
        out[fam] = (got, ref)
    return out


@pytest.mark.parametrize("family", FAMILIES)
def test_agrees_with_the_oracle(results, family):
    got, ref = results[family]
    assert got.shape == (PER_FAMILY,)
    bad = np.abs(got - ref) > REL * np.abs(ref) + ABS
    assert not bad.any(), (family, np.flatnonzero(bad)[:5], got[bad][:5], ref[bad][:5])
    n_pos = int((ref > 0).sum())
    # every family holds both outcomes, and zeros are zeros (no spurious sliver)
    assert n_pos >= 20 and PER_FAMILY - n_pos >= 10, (family, n_pos)
    assert np.all((got > 0) == (ref > 0))


def test_the_special_cases_are_covered(results):
    """The mixed-in cases occur, with positives among them (counted over all families)."""
    counts = {"t0 overlap": [0, 0], "both stopped": [0, 0], "one stopped": [0, 0],
              "short fast": [0, 0], "stop in reaction": [0, 0]}
    for fam in FAMILIES:
        _, ref = results[fam]
        for (a, b, r, m), rho in zip(CASES[fam], ref, strict=True):
            ma, mb = oracle.Motion.of(a, r, m), oracle.Motion.of(b, r, m)
            hits = {
                "t0 overlap": oracle.areas(ma, mb, np.array([0.0]))[0] > 0,
                "both stopped": a["v_mps"] == 0 and b["v_mps"] == 0,
                "one stopped": (a["v_mps"] == 0) != (b["v_mps"] == 0),
                "short fast": a["length_m"] < 0.1 * a["v_mps"],
                "stop in reaction": ma.t_react < r,
            }
            for key, hit in hits.items():
                counts[key][0] += bool(hit)
                counts[key][1] += bool(hit and rho > 0)
    for key, (n, n_pos) in counts.items():
        assert n >= 20 and n_pos >= 5, (key, n, n_pos)


def test_oracle_is_polynomial_between_its_events():
    """The oracle's own check: 8 nodes per event interval and 2 x 6 nodes agree, so the area
    is a low-degree polynomial between the events it found."""
    for fam in FAMILIES:
        for a, b, r, m in CASES[fam][:15]:
            one = oracle.potential(a, b, reaction_s=r, margin_m=m)
            two = oracle.potential(a, b, reaction_s=r, margin_m=m, nodes=6, split=2)
            assert abs(one - two) <= 1e-11 * abs(one) + 1e-12


@pytest.mark.parametrize("family", FAMILIES)
def test_spatial_agrees_with_the_oracle(family):
    got = np.array([box_pair_potential(c[0], c[1], mode="spatial", **_kw(c))
                    for c in CASES[family][:60]])
    ref = np.array([oracle.spatial(c[0], c[1], **_kw(c)) for c in CASES[family][:60]])
    assert np.all(np.abs(got - ref) <= REL * ref + ABS)
    assert np.sum(ref > 0) >= 10


def test_swept_hull_is_the_union_of_the_footprints():
    """The sampled unions converge to the hull from below (no tunnelling once dense)."""
    n_pos = 0
    for a, b, r, m in CASES["oblique"][:12]:
        hull = box_pair_potential(a, b, mode="spatial", reaction_s=r, margin_m=m)
        if hull == 0:
            continue
        n_pos += 1
        coarse = oracle.sampled_union_area(a, b, 50, reaction_s=r, margin_m=m)
        fine = oracle.sampled_union_area(a, b, 1000, reaction_s=r, margin_m=m)
        assert coarse <= fine + 1e-9 and fine <= hull + 1e-9
        assert hull - fine <= 2e-3 * hull + 1e-9
    assert n_pos >= 3


def _parked(x: float, **kw: float) -> dict:
    return {"x_m": x, "y_m": 0.0, "yaw_rad": 0.0, "v_mps": 0.0, "length_m": 4.0,
            "width_m": 2.0, "brake_mps2": 6.0, **kw}


def test_closed_forms():
    assert box_pair_potential(_parked(0.0), _parked(2.0)) == pytest.approx(4.0, abs=1e-12)
    assert box_pair_potential(_parked(0.0), _parked(2.0), mode="spatial") == pytest.approx(4.0)
    same = box_pair_potential(_parked(1.0), _parked(1.0), margin_m=0.25, tail_s=2.5)
    assert same == pytest.approx(4.5 * 2.5 * 2.5, rel=1e-12)
    assert box_pair_potential(_parked(0.0), _parked(4.0)) == 0.0  # touching, no area
    # one car runs into a parked one: the tail holds the final overlap for 1 s
    a = {**_parked(-10.0), "v_mps": 10.0}
    rho = box_pair_potential(a, _parked(0.0))
    assert rho == pytest.approx(oracle.potential(a, _parked(0.0)), rel=1e-12)
    assert rho > 2.0 * (10.0 / 6.0 * 10.0 / 2.0 - 6.0) * 1.0  # at least the tail's share


def test_horizon_cap_binds_as_in_the_audit():
    a = {**_parked(-60.0), "v_mps": 30.0, "brake_mps2": 3.0}  # stops after 10 s
    b = {**_parked(80.0), "yaw_rad": math.pi, "v_mps": 25.0, "brake_mps2": 3.0}
    got = box_pair_potential(a, b, reaction_s=0.5)
    assert got > 0 and got == pytest.approx(oracle.potential(a, b, reaction_s=0.5), rel=REL)


def test_symmetric_and_kernel_order_free():
    a, b, r, m = CASES["random"][3]
    assert box_pair_potential(a, b, **_kw(CASES["random"][3])) == pytest.approx(
        box_pair_potential(b, a, reaction_s=r, margin_m=m), rel=1e-12, abs=1e-15)
    rows = box_rows(a, b, SffConfig(procedure="brake-straight", reaction_s=r, margin_m=m))
    t1 = np.array([9.0, 9.0])
    rho, tw = exact_pair_rho(rows.kernel_rows, lane_args(None), np.array([0, 1]),
                             np.array([1, 0]), np.zeros(2), t1, 4.0, 1e-9)
    assert rho[0] == rho[1] and (np.isnan(tw[0]) and np.isnan(tw[1]) or tw[0] == tw[1])


def test_worst_time_has_overlap():
    for a, b, r, m in CASES["following"][:60]:
        rows = box_rows(a, b, SffConfig(procedure="brake-straight", reaction_s=r, margin_m=m))
        end = float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, SffConfig()))
        rho, tw = exact_pair_rho(rows.kernel_rows, lane_args(None), np.array([0]),
                                 np.array([1]), np.zeros(1), np.array([end]), 4.0, 1e-9)
        if rho[0] == 0:
            assert np.isnan(tw[0])
            continue
        assert 0.0 <= tw[0] < end
        ma, mb = oracle.Motion.of(a, r, m), oracle.Motion.of(b, r, m)
        assert oracle.areas(ma, mb, tw)[0] > 0


@pytest.mark.parametrize(("key", "value"), [
    ("x_m", None), ("v_mps", math.nan), ("yaw_rad", math.inf), ("length_m", -1.0),
    ("width_m", -0.1), ("brake_mps2", 0.0), ("brake_mps2", -3.0), ("accel_mps2", math.nan),
    ("y_m", "east"),
])
def test_validation_names_the_key(key, value):
    bad = _parked(0.0)
    if value is None:
        del bad[key]
    else:
        bad[key] = value
    with pytest.raises(ConfigError, match=key):
        box_pair_potential(bad, _parked(1.0))


def test_validation_of_options():
    with pytest.raises(ConfigError, match="road map"):
        box_pair_potential(_parked(0.0), _parked(1.0), procedure="brake-along-lane")
    with pytest.raises(ConfigError, match="procedure"):
        box_pair_potential(_parked(0.0), _parked(1.0), procedure="swerve")
    with pytest.raises(ConfigError, match="mode"):
        box_pair_potential(_parked(0.0), _parked(1.0), mode="volume")
    with pytest.raises(ConfigError, match="tail_s"):
        box_pair_potential(_parked(0.0), _parked(1.0), tail_s=-1.0)
    with pytest.raises(ConfigError, match="mapping"):
        box_pair_potential([0.0], _parked(1.0))  # type: ignore[arg-type]


CFG = SffConfig(procedure="brake-straight", reaction_s=0.5, margin_m=0.3)
BRAKE = 6.0


def _series(seed: int = 3, n_steps: int = 6, n: int = 8) -> StateSeries:
    """n actors in a 30 m square with random headings and speeds, moving straight."""
    rng = np.random.default_rng(seed)
    x0, y0 = rng.uniform(0, 30, n), rng.uniform(0, 30, n)
    yaw, v = rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 12, n)
    t = np.arange(n_steps) * 0.05
    x = x0 + v * np.cos(yaw) * t[:, None]
    y = y0 + v * np.sin(yaw) * t[:, None]
    shape = (n_steps, n)
    full = np.ones(shape)
    return StateSeries(
        steps=np.arange(n_steps), t_s=t, ids=np.arange(n), valid=np.ones(shape, bool),
        kind=np.zeros(shape, np.int8), x=x, y=y, yaw=full * yaw, speed=full * v,
        accel=full * rng.uniform(-2, 2, n), steer=np.zeros(shape), length=full * 4.6,
        width=full * 1.9, lane=np.zeros(shape, np.int32), flags=np.zeros(shape, np.uint32),
    )


def _box_of(s: StateSeries, k: int, j: int) -> dict:
    return {"x_m": s.x[k, j], "y_m": s.y[k, j], "yaw_rad": s.yaw[k, j], "v_mps": s.speed[k, j],
            "accel_mps2": s.accel[k, j], "length_m": s.length[k, j], "width_m": s.width[k, j],
            "brake_mps2": BRAKE}


def test_audit_rows_give_box_pair_potential():
    """The audit's row path (build_rows over all actor-steps, broad phase, claims.end_time)
    through exact_pair_rho equals box_pair_potential pair by pair."""
    s = _series()
    tt, nn = np.nonzero(s.valid)
    m = tt.shape[0]
    rows = build_rows(
        x=s.x[tt, nn], y=s.y[tt, nn], yaw=s.yaw[tt, nn], v=s.speed[tt, nn],
        a=s.accel[tt, nn], length_m=s.length[tt, nn], width_m=s.width[tt, nn],
        lane=np.zeros(m, np.int64), t0_s=s.t_s[tt], reaction_s=np.full(m, CFG.reaction_s),
        brake_mps2=np.full(m, BRAKE), margin_m=CFG.margin_m, along_lane=False, lanes=None,
    )
    grid = np.full(s.valid.shape, -1, np.int64)
    grid[tt, nn] = np.arange(m)
    ra, rb = broad_phase(grid, rows.x, rows.y, rows.reach_m, CFG.prune_radius_m**2)
    end = end_time(rows.stop_t_s[ra], rows.stop_t_s[rb], rows.t0_s[ra], CFG)
    rho, _ = exact_pair_rho(rows.kernel_rows, lane_args(None), ra, rb, rows.t0_s[ra], end,
                            CFG.blend_m, 1e-9)
    ref = np.array([
        box_pair_potential(_box_of(s, tt[i], nn[i]), _box_of(s, tt[j], nn[j]),
                           reaction_s=CFG.reaction_s, margin_m=CFG.margin_m, tail_s=CFG.tail_s)
        for i, j in zip(ra, rb, strict=True)
    ])
    assert ra.shape[0] >= 20 and np.sum(ref > 0) >= 5
    assert np.allclose(rho, ref, rtol=1e-9, atol=1e-12)


def test_audit_pairs_gives_box_pair_potential():
    s = _series()
    out = audit_pairs(s, None, CFG, brake_mps2_by_kind={0: BRAKE},
                      wheelbase_by_kind={0: 2.8}, with_force=False)
    cols = out.columns
    col_of = {int(i): j for j, i in enumerate(s.ids)}
    for k, a, b, rho in zip(cols["step"], cols["a_id"], cols["b_id"], cols["rho"], strict=True):
        ref = box_pair_potential(_box_of(s, k, col_of[a]), _box_of(s, k, col_of[b]),
                                 reaction_s=CFG.reaction_s, margin_m=CFG.margin_m)
        assert rho == pytest.approx(ref, rel=1e-9)


def grid_errors(per_family: int = PER_FAMILY, dt: float = 0.1) -> dict[str, np.ndarray]:
    """|grid - exact| / exact per family over the pairs with exact > 0: the grid sum
    `pair_rho` on slices k * dt in [0, t_end] against `exact_pair_rho`."""
    out = {}
    for fam, cs in all_cases(per_family, seed=7).items():
        rel = []
        for a, b, r, m in cs:
            cfg = SffConfig(procedure="brake-straight", reaction_s=r, margin_m=m)
            rows = box_rows(a, b, cfg)
            end = np.array([float(end_time(rows.stop_t_s[0], rows.stop_t_s[1], 0.0, cfg))])
            i0, i1, lt = np.array([0]), np.array([1]), lane_args(None)
            ex, _ = exact_pair_rho(rows.kernel_rows, lt, i0, i1, np.zeros(1), end, 4.0, 1e-9)
            count = n_slices(end, np.zeros(1, np.int64), dt).astype(np.int64)
            gr, _ = pair_rho(rows.kernel_rows, lt, i0, i1, np.zeros(1, np.int64), count, 4.0, dt)
            if ex[0] > 0:
                rel.append(abs(gr[0] - ex[0]) / ex[0])
        out[fam] = np.array(rel)
    return out


if __name__ == "__main__":
    errs = grid_errors()
    for fam, e in [*errs.items(), ("all", np.concatenate(list(errs.values())))]:
        print(f"{fam:14s} pairs with rho > 0: {e.size:4d}  grid rel. error median "
              f"{np.median(e):.4f}  p90 {np.quantile(e, 0.9):.4f}  max {e.max():.4f}")
