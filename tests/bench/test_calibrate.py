"""`bench calibrate`: counts from the log against the live world, the summary's arithmetic,
the seed rule, and one small end-to-end run through the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sffaudit.bench.calibrate import make_units, run_calibration, summarise, traffic_counts
from sffaudit.errors import ConfigError
from sffaudit.log import ActorFlag, EventKind, read
from sffaudit.record import record_run


def _live_counts(town: str, level: str, seed: int, steps: int) -> dict[str, float]:
    """The same counts taken from the World's own step results (no log in between)."""
    from sffaudit.policies import make_policy
    from sffaudit.record import scenario_config
    from simulator.world import World

    world = World(scenario_config(level, town=town))
    obs = world.reset(seed)
    pol = make_policy("none")
    pol.reset(obs)
    ego = int(obs.states.id[obs.ego_index])
    out = dict.fromkeys(("npc_npc_collisions", "npc_red_light_runs", "npc_blind_lane_changes",
                         "npc_lane_changes"), 0.0)
    n_rows = 1
    for _ in range(steps - 1):
        d = pol.decide(obs)
        res = world.step(d.accel_mps2, d.steer_rad)
        obs = res.observation
        n_rows += 1
        flags = dict(zip(obs.states.id.tolist(), obs.states.flags.tolist(), strict=True))
        for e in res.events:
            if e.actor == ego:
                continue
            if e.kind == EventKind.COLLISION and e.other != ego:
                out["npc_npc_collisions"] += 1
            elif e.kind == EventKind.RED_LIGHT:
                out["npc_red_light_runs"] += 1
            elif e.kind == EventKind.LANE_CHANGE:
                out["npc_lane_changes"] += 1
                out["npc_blind_lane_changes"] += bool(
                    flags[e.actor] & int(ActorFlag.IGNORING_VEHICLES)
                )
        if res.done:
            break
    out["sim_s"] = n_rows * obs.dt_s
    return out


@pytest.mark.parametrize("town", ["calibrated", "classic"])
def test_log_counts_match_the_live_world(tmp_path: Path, town: str) -> None:
    steps = 600
    path = tmp_path / "run.mcap"
    record_run(path, policy="none", aggression="high", seed=7, steps=steps, town=town)
    from_log = traffic_counts(read(path))
    live = _live_counts(town, "high", 7, steps)
    assert from_log == pytest.approx(live)
    assert from_log["npc_lane_changes"] > 0  # the run exercised the counts


def test_units_refuse_bad_names_and_seeds(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="towns"):
        make_units(2, 100, 0, ["town10"], ["no"], tmp_path)
    with pytest.raises(ConfigError, match="towns"):
        make_units(2, 100, 0, ["classic"], ["extreme"], tmp_path)
    units = make_units(2, 100, 300, ["classic", "calibrated"], ["no"], tmp_path)
    assert [(u.town, u.seed) for u in units] == [
        ("classic", 300), ("calibrated", 300), ("classic", 301), ("calibrated", 301)
    ]
    with pytest.raises(ConfigError, match="evaluation range"):
        run_calibration(iterations=5, seed_base=49998, out_dir=tmp_path)


def test_summary_arithmetic() -> None:
    runs = pd.DataFrame(
        {
            "town": ["classic"] * 3,
            "level": ["high"] * 3,
            "seed": [10, 11, 12],
            "steps": [5000] * 3,
            "accident_free_steps": [100.0, 300.0, 5000.0],
            "sim_s": [1800.0, 1800.0, 3600.0],
            "npc_npc_collisions": [1.0, 0.0, 3.0],
            "npc_red_light_runs": [2.0, 2.0, 0.0],
            "npc_blind_lane_changes": [0.0, 1.0, 1.0],
            "npc_lane_changes": [5.0, 5.0, 10.0],
        }
    )
    r = summarise(runs, {"high": 400.0}).iloc[0]
    mean = (100 + 300 + 5000) / 3
    assert r["none_accident_free_steps_mean"] == pytest.approx(mean)
    assert r["ratio_to_paper"] == pytest.approx(mean / 400.0) and not r["within_band"]
    assert r["runs_at_step_cap"] == 1 and r["simulated_h"] == pytest.approx(2.0)
    assert r["npc_npc_collisions_per_h"] == pytest.approx(2.0)
    assert r["npc_red_light_runs_per_h"] == pytest.approx(2.0)
    assert r["npc_blind_lane_changes_per_h"] == pytest.approx(1.0)
    sd = np.std([100, 300, 5000], ddof=1)
    assert r["none_accident_free_steps_ci95"] == pytest.approx(4.302653 * sd / np.sqrt(3), 1e-5)


def test_cli_writes_the_table(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    cmd = [sys.executable, "-m", "sffaudit.cli", "bench", "calibrate", "--iterations", "2",
           "--steps", "200", "--seed-base", "40", "--levels", "high", "--workers", "1",
           "-o", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(out / "calibration.csv")
    assert sorted(table["town"]) == ["calibrated", "classic"]
    assert (table["runs"] == 2).all()
    text = (out / "calibration.md").read_text()
    assert "--seed-base 40" in text and "| calibrated | high | 2 | 40-41 |" in text
    runs = pd.read_csv(out / "calibration_runs.csv")
    assert len(runs) == 4 and (runs["accident_free_steps"] <= 200).all()
    bad = subprocess.run(cmd[:5] + ["--towns", "nowhere", "-o", str(out)],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
