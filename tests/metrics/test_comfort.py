"""Comfort from Savitzky-Golay filtered signals, with nuPlan's bounds."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sffaudit.metrics import REGISTRY, MetricContext
from sffaudit.metrics.comfort import NUPLAN_BOUNDS, ComfortBounds
from sffaudit.metrics.comfort_signals import (
    COLUMNS,
    ComfortFilter,
    ego_comfort_signals,
    window_samples,
)

DT = 0.05


def test_polynomials_are_differentiated_exactly() -> None:
    t = np.arange(200) * DT
    accel = 0.5 + 0.3 * t  # linear: jerk 0.3 m/s^3 everywhere, also at the ends
    yaw = 0.1 * t + 0.02 * t**2  # quadratic: yaw rate 0.1 + 0.04 t, yaw acceleration 0.04
    speed = 5.0 + 0.5 * t + 0.15 * t**2
    got = ego_comfort_signals(t, speed, accel, yaw)
    assert np.allclose(got["ego_accel_f_mps2"], accel, atol=1e-9)
    assert np.allclose(got["ego_jerk_mps3"], 0.3, atol=1e-9)
    assert np.allclose(got["ego_yaw_rate_radps"], 0.1 + 0.04 * t, atol=1e-9)
    assert np.allclose(got["ego_yaw_accel_radps2"], 0.04, atol=1e-7)
    assert np.allclose(got["ego_lat_accel_mps2"], speed * (0.1 + 0.04 * t), atol=1e-8)


def test_heading_wrap_is_no_yaw_rate() -> None:
    t = np.arange(100) * DT
    yaw = np.angle(np.exp(1j * (3.0 + 0.2 * t)))  # crosses +pi -> -pi
    got = ego_comfort_signals(t, np.full_like(t, 5.0), np.zeros_like(t), yaw)
    assert np.allclose(got["ego_yaw_rate_radps"], 0.2, atol=1e-9)


def test_one_step_stop_is_not_a_huge_jerk() -> None:
    # Stopping from 0.37 m/s within one 0.05 s step: raw differences give 7.4 / 0.05 = 148.
    t = np.arange(120) * DT
    speed = np.where(np.arange(120) < 60, 0.37, 0.0)
    accel = np.zeros(120)
    accel[59] = -7.4
    assert np.abs(np.diff(accel) / DT).max() == pytest.approx(148.0)
    got = ego_comfort_signals(t, speed, accel, np.zeros(120))
    # the smoothed pulse keeps its area (-0.37 m/s) spread over the 0.8 s window
    assert np.nanmin(got["ego_accel_f_mps2"]) > -7.4 / 4
    assert np.nanmax(np.abs(got["ego_jerk_mps3"])) < 148.0 / 10


def test_windows_follow_the_time_spans_not_sample_counts() -> None:
    cfg = ComfortFilter()
    assert (cfg.accel_window_s, cfg.jerk_window_s, cfg.yaw_window_s) == (0.8, 1.5, 0.5)
    assert [window_samples(w, DT, 1000) for w in (0.8, 1.5, 0.5)] == [17, 31, 11]
    assert [window_samples(w, 0.1, 1000) for w in (0.8, 1.5, 0.5)] == [9, 15, 5]
    assert window_samples(1.5, DT, 20) == 19
    short = ego_comfort_signals(np.arange(2) * DT, np.ones(2), np.ones(2), np.zeros(2))
    assert all(np.isnan(short[c]).all() for c in COLUMNS)


def _ctx(columns: dict[str, np.ndarray], bounds: ComfortBounds | None = None) -> MetricContext:
    n = len(next(iter(columns.values())))
    steps = pd.DataFrame({"step": np.arange(n), "ego_accel_mps2": np.zeros(n)} | columns)
    extra = {"comfort_bounds": bounds} if bounds else None
    return MetricContext(steps, pd.DataFrame(), [], [], DT, 0, extra=extra)


COMFORT = [n for n in REGISTRY.names if REGISTRY.spec(n).description.count("nuPlan")]


def compute_metrics(ctx: MetricContext) -> dict:
    return REGISTRY.compute(ctx, COMFORT)


def _calm(n: int = 50) -> dict[str, np.ndarray]:
    return {c: np.full(n, 0.1) for c in COLUMNS}


def test_comfort_metrics_name_nuplan_bounds() -> None:
    for name, bound in (
        ("max_jerk_mps3", "max_abs_lon_jerk = 4.13"),
        ("min_lon_accel_mps2", "min_lon_accel = -4.05"),
        ("max_lon_accel_mps2", "max_lon_accel = 2.4"),
        ("max_abs_lat_accel_mps2", "max_abs_lat_accel = 4.89"),
        ("max_abs_jerk_mag_mps3", "max_abs_mag_jerk = 8.37"),
        ("max_abs_yaw_rate_radps", "max_abs_yaw_rate = 0.95"),
        ("max_abs_yaw_accel_radps2", "max_abs_yaw_accel = 1.93"),
    ):
        assert bound in REGISTRY.spec(name).description
    assert "nuPlan ego_is_comfortable" in REGISTRY.spec("ego_is_comfortable").description


def test_ego_is_comfortable_checks_each_bound() -> None:
    assert compute_metrics(_ctx(_calm()))["ego_is_comfortable"].value == 1.0
    for column, bad in (
        ("ego_accel_f_mps2", -4.2),
        ("ego_accel_f_mps2", 2.5),
        ("ego_lat_accel_mps2", -5.0),
        ("ego_jerk_mag_mps3", 8.5),
        ("ego_jerk_mps3", -4.2),
        ("ego_yaw_rate_radps", 1.0),
        ("ego_yaw_accel_radps2", -2.0),
    ):
        cols = _calm()
        cols[column] = cols[column].copy()
        cols[column][7] = bad
        m = compute_metrics(_ctx(cols))
        assert m["ego_is_comfortable"].value == 0.0, column
    loose = ComfortBounds(max_abs_lon_jerk_mps3=100.0)
    cols = _calm()
    cols["ego_jerk_mps3"] = np.full(50, 50.0)
    assert compute_metrics(_ctx(cols, loose))["ego_is_comfortable"].value == 1.0
    assert NUPLAN_BOUNDS.max_abs_lon_jerk_mps3 == 4.13


def test_missing_signal_is_not_valid() -> None:
    cols = _calm()
    del cols["ego_yaw_rate_radps"]
    m = compute_metrics(_ctx(cols))
    assert not m["max_abs_yaw_rate_radps"].valid and not m["ego_is_comfortable"].valid
    assert m["max_jerk_mps3"].valid
