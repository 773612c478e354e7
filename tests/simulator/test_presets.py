"""Town presets: names, what each sets, CARLA-style approach phasing, spawning near the ego."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sffaudit.errors import ConfigError
from sffaudit.log import LightState
from sffaudit.log.names import TOWNS
from simulator.config import LightConfig, ScenarioConfig
from simulator.lights import LightTiming
from simulator.presets import DEFAULT_PRESET, PRESETS, scenario
from simulator.world import World, town_of


def test_registry_and_default() -> None:
    assert PRESETS == TOWNS and DEFAULT_PRESET == "calibrated"
    for name in PRESETS:
        cfg = scenario(name, "high")
        assert cfg.preset == name and cfg.to_dict()["preset"] == name
        assert cfg.n_npcs == 50 and cfg.aggression.name == "high"
        assert len(cfg.blueprints) == 4


def test_unknown_names_are_refused() -> None:
    with pytest.raises(ConfigError, match="town preset"):
        scenario("town10")
    with pytest.raises(ConfigError, match="aggression"):
        scenario("classic", "reckless")
    with pytest.raises(ConfigError, match="phasing"):
        LightConfig(phasing="random")


def test_classic_is_the_field_defaults() -> None:
    """`classic` is the town every earlier table used: the dataclass defaults, named."""
    assert scenario("classic", "low") == dataclasses.replace(
        ScenarioConfig(aggression="low"), preset="classic"
    )


def test_calibrated_town_is_denser() -> None:
    """Same 50 NPCs on fewer road lane-km: the calibrated town at least twice as dense."""
    road_km = {}
    for name in PRESETS:
        rm, _ = town_of(scenario(name).town)
        road_km[name] = float(rm.lane_length_m[rm.junction < 0].sum()) / 1000.0
    assert road_km["classic"] / road_km["calibrated"] > 2.0


def _states_over_cycle(phasing: str) -> tuple[np.ndarray, np.ndarray]:
    rm, _ = town_of(scenario("classic").town)
    cfg = LightConfig(green_min_s=8.0, green_max_s=12.0, phasing=phasing)
    timing = LightTiming.draw(rm, cfg, np.random.default_rng(4))
    t = np.arange(0.0, 240.0, 0.05)
    return np.stack([timing.states(ti) for ti in t]), rm.signal_junction


def test_approach_phasing_one_arm_at_a_time() -> None:
    states, junction = _states_over_cycle("approach")  # (T, G)
    go = states != int(LightState.RED)
    for j in range(9):
        arms = np.flatnonzero(junction == j)
        assert arms.size == 4
        assert go[:, arms].sum(axis=1).max() == 1  # never two approaches at once
        assert go[:, arms].any(axis=0).all()  # every approach gets its turn
        red = 1.0 - go[:, arms].mean()
        assert 0.70 < red < 0.85  # red about three quarters of the time


def test_axis_phasing_opposite_arms_together() -> None:
    states, junction = _states_over_cycle("axis")
    for j in range(9):
        e, n, w, s = np.flatnonzero(junction == j)
        assert (states[:, e] == states[:, w]).all() and (states[:, n] == states[:, s]).all()
        both = (states[:, e] != int(LightState.RED)) & (states[:, n] != int(LightState.RED))
        assert not both.any()


def _share_on_ego_route(cfg: ScenarioConfig, seeds: range) -> float:
    """Share of NPCs that start on a lane of the ego's route."""
    on = []
    for seed in seeds:
        w = World(cfg)
        obs = w.reset(seed)
        on.append(np.isin(obs.states.lane[1:], obs.route_lanes).mean())
    return float(np.mean(on))


def test_spawn_on_the_ego_route() -> None:
    """With the on-route rule for every NPC (10 NPCs, so the route has room) most NPCs start on
    the ego's route; drawn by lane length alone, few do; the calibrated preset lies between."""
    base = dataclasses.replace(scenario("calibrated"), n_npcs=10)
    every = dataclasses.replace(base, spawn_on_route_share=1.0)
    never = dataclasses.replace(base, spawn_on_route_share=0.0)
    seeds = range(8)
    share_every, share_never = _share_on_ego_route(every, seeds), _share_on_ego_route(never, seeds)
    assert share_every > 0.8 and share_never < 0.3
    assert share_never < _share_on_ego_route(base, seeds) < share_every
    with pytest.raises(ConfigError):
        dataclasses.replace(base, spawn_on_route_share=1.5)


def test_calibrated_is_deterministic() -> None:
    cfg = scenario("calibrated", "high")
    runs = []
    for _ in range(2):
        w = World(cfg)
        w.reset(11)
        for _ in range(200):
            res = w.step(1.0, 0.0)
        runs.append(res.observation.states)
    a, b = runs
    assert np.array_equal(a.x, b.x) and np.array_equal(a.id, b.id)


def test_a_log_says_which_preset_made_it(tmp_path) -> None:
    from sffaudit.log import read
    from sffaudit.log.info import scenario_name
    from sffaudit.record import record_run

    for name in PRESETS:
        path = tmp_path / f"{name}.mcap"
        record_run(path, policy="none", seed=2, steps=5, n_npcs=5, town=name)
        meta = read(path).meta
        assert meta.scenario["preset"] == name
        assert scenario_name(meta.source, meta.scenario) == f"sffaudit town ({name}), 5 NPCs"
    with pytest.raises(ConfigError, match="town preset"):
        record_run(tmp_path / "x.mcap", steps=5, town="nowhere")
