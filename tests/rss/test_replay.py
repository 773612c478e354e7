"""The audit's batched RSS replay on a real recording of the `rss` policy: equal to the
step-by-step RssChecker replay, and to what the policy recorded in its decisions."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from sffaudit import record
from sffaudit.audit.rss_replay import COLUMNS, replay_rss, replay_rss_stepwise
from sffaudit.log import read


@pytest.fixture(scope="module")
def rss_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("rss") / "rss.mcap"
    # calibrated town, seed 5: the ego never leaves its first lane in these 400 steps, so the
    # route ahead is not in the driven lanes; before the policy recorded its frame lanes the
    # replay's straightest-successor frame disagreed with the policy on 48 steps' accel_max
    record.record_run(path, policy="rss", aggression="high", seed=5, steps=400)
    return read(path)


def test_batched_replay_equals_stepwise_checker(rss_log) -> None:
    col = rss_log.states.column(rss_log.ego_id)
    fast = replay_rss(rss_log, col)
    slow = replay_rss_stepwise(rss_log, col)
    T = rss_log.states.n_steps
    assert list(fast.columns) == list(COLUMNS) and fast.index.tolist() == list(range(T))
    assert fast["rss_valid"].all() and fast["rss_actor"].dtype == np.int64
    assert fast["rss_dangerous"].dtype == bool
    pd.testing.assert_frame_equal(fast, slow, check_exact=True)
    assert fast["rss_dangerous"].any() and (fast["rss_actor"] >= 0).mean() > 0.5
    d = fast[fast["rss_dangerous"]]
    assert (d["rss_lon_current_m"] <= d["rss_lon_safe_m"] + 1e-3).all()
    assert (fast["rss_accel_min_mps2"] == -8.0).all()
    assert set(fast["rss_accel_max_mps2"]) <= {3.5, -3.0, -4.0}


def test_replay_agrees_with_the_policy_decisions(rss_log) -> None:
    """Same binding actor and the same acceleration range at every step (0 disagreements);
    the numbers equal up to the town.json rounding of lane points to 0.1 mm (the audit's map
    is the log's, the policy's the simulator's)."""
    col = rss_log.states.column(rss_log.ego_id)
    fast = replay_rss(rss_log, col)
    dec = rss_log.decisions.drop_duplicates("step", keep="last").set_index("step")
    dec = dec.reindex(rss_log.states.steps)
    assert (dec["binding_actor"].to_numpy() == fast["rss_actor"].to_numpy()).all()
    assert (dec["term.accel_max"].to_numpy() == fast["rss_accel_max_mps2"].to_numpy()).all()
    assert (dec["term.accel_min"].to_numpy() == fast["rss_accel_min_mps2"].to_numpy()).all()
    n_dangerous = np.array([len(x.split(",")) if x else 0 for x in fast["rss_dangerous_ids"]])
    assert (dec["term.n_dangerous"].to_numpy() == n_dangerous).all()
    assert (n_dangerous > 0).sum() > 100  # the run has dangerous steps to agree on
    has = fast["rss_actor"].to_numpy() >= 0
    for term, column in (
        ("lon_safe_m", "rss_lon_safe_m"),
        ("lon_current_m", "rss_lon_current_m"),
        ("lat_safe_m", "rss_lat_safe_m"),
        ("lat_current_m", "rss_lat_current_m"),
        ("accel_max", "rss_accel_max_mps2"),
        ("accel_min", "rss_accel_min_mps2"),
    ):
        rec = dec[f"term.{term}"].to_numpy()[has]
        np.testing.assert_allclose(rec, fast[column].to_numpy()[has], atol=0.05, rtol=0.01)


def test_replay_frame_is_the_recorded_one(rss_log) -> None:
    """Without the recorded frame lanes the replay falls back to the driven lanes and the
    straightest successor, which is not the route the policy checked in this run."""
    col = rss_log.states.column(rss_log.ego_id)
    dec = rss_log.decisions
    lanes = [c for c in dec.columns if c.startswith("term.frame_lane_")]
    assert lanes and dec["term.frame_lane_0"].notna().all()
    blind = replay_rss(replace(rss_log, decisions=dec.drop(columns=lanes)), col)
    fast = replay_rss(rss_log, col)
    differ = fast["rss_accel_max_mps2"].to_numpy() != blind["rss_accel_max_mps2"].to_numpy()
    assert differ.any()


def test_replay_without_ego_is_none(rss_log) -> None:
    assert replay_rss(rss_log, -1) is None
