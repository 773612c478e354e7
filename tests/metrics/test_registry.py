"""The metric registry refuses unknown and duplicate names; metrics say when they are invalid."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sffaudit.errors import ConfigError
from sffaudit.log.findings import AuditEvent, Collision
from sffaudit.metrics import REGISTRY, MetricContext, MetricRegistry, compute_metrics

REQUIRED = (
    "arrivals",
    "accident_free_steps",
    "collisions",
    "at_fault_collisions",
    "red_light_violations",
    "distance_driven_m",
    "mean_speed_mps",
    "hard_brakes",
    "max_jerk_mps3",
    "min_ttc_s",
    "time_rho_positive_s",
    "ego_constraint_violations",
    "rss_dangerous_time_s",
    "rss_sff_disagreements",
)


def _ctx(ego_id: int = 0, n: int = 100) -> MetricContext:
    steps = pd.DataFrame(
        {
            "step": np.arange(n),
            "ego_speed_mps": np.full(n, 10.0),
            "ego_accel_mps2": np.r_[np.zeros(n - 10), np.full(10, -5.0)],
            "ego_jerk_mps3": np.r_[np.zeros(n - 10), -100.0, np.zeros(9)],
            "min_ttc_s": np.r_[np.full(n - 1, np.inf), 2.5],
            "min_ttc_ca_s": np.r_[np.full(n - 1, np.inf), 2.0],
            "min_thw_s": np.r_[np.full(n - 1, np.inf), 1.5],
            "drac_mps2": np.r_[np.zeros(n - 2), 3.0, np.inf],
            "ego_accel_f_mps2": np.r_[np.zeros(n - 10), np.full(10, -5.0)],
            "ego_lat_accel_mps2": np.zeros(n),
            "ego_jerk_mag_mps3": np.r_[np.zeros(n - 10), 100.0, np.zeros(9)],
            "ego_yaw_rate_radps": np.zeros(n),
            "ego_yaw_accel_radps2": np.zeros(n),
            "ego_max_rho": np.r_[np.zeros(n - 4), np.ones(4)],
            "ego_violation": np.r_[np.zeros(n - 2, bool), True, True],
            "rss_dangerous": np.r_[np.zeros(n - 4, bool), True, True, True, True],
            "rss_valid": True,
        }
    )
    events = [
        AuditEvent(step=10, t_s=0.5, kind="arrival", actor=0),
        AuditEvent(step=11, t_s=0.55, kind="arrival", actor=5),
        AuditEvent(step=20, t_s=1.0, kind="red_light", actor=0),
        AuditEvent(step=21, t_s=1.05, kind="red_light", actor=3),
    ]
    collisions = [Collision(row=90, step=90, t_s=4.5, a_id=0, b_id=7, at_fault=(7,))]
    return MetricContext(
        steps=steps,
        pairs=pd.DataFrame(),
        events=events,
        collisions=collisions,
        dt_s=0.05,
        ego_id=ego_id,
    )


def test_every_required_metric_is_registered() -> None:
    assert set(REQUIRED) <= set(REGISTRY.names)


def test_values_with_units() -> None:
    m = compute_metrics(_ctx())
    assert m["arrivals"].value == 1 and m["arrivals"].unit == "count"
    assert m["red_light_violations"].value == 1
    assert m["collisions"].value == 1 and m["at_fault_collisions"].value == 0
    assert m["accident_free_steps"].value == 90
    assert m["distance_driven_m"].value == pytest.approx(99 * 10 * 0.05)
    assert m["hard_brakes"].value == 1
    assert m["max_jerk_mps3"].value == 100
    assert m["min_ttc_s"].value == 2.5 and m["min_ttc_s"].unit == "s"
    assert m["min_ttc_ca_s"].value == 2.0 and m["min_thw_s"].value == 1.5
    assert m["max_drac_mps2"].value == 3.0  # the unavoidable (inf) step is left out
    assert m["min_lon_accel_mps2"].value == -5.0
    assert m["ego_is_comfortable"].value == 0.0  # -5 < nuPlan's -4.05, jerk 100 > 4.13
    assert m["time_rho_positive_s"].value == pytest.approx(0.2)
    assert m["ego_constraint_violations"].value == 2
    assert m["rss_dangerous_time_s"].value == pytest.approx(0.2)
    assert m["rss_sff_disagreements"].value == 0
    assert all(r.valid for r in m.values())


def test_without_ego_ego_metrics_are_invalid_not_zero() -> None:
    m = compute_metrics(_ctx(ego_id=-1))
    assert not m["accident_free_steps"].valid
    assert not m["arrivals"].valid
    assert m["red_light_violations"].value == 2  # every actor's


def test_duplicate_and_unknown_names_are_refused() -> None:
    reg = MetricRegistry()
    reg.register("x", "m", "max", "")(lambda ctx: 1.0)
    with pytest.raises(ConfigError, match="twice"):
        reg.register("x", "m", "max", "")(lambda ctx: 2.0)
    with pytest.raises(ConfigError, match="unknown metric"):
        reg.compute(_ctx(), ["nope"])
