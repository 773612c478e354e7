import numpy as np
import pytest

from sffaudit.log import ActorFlag, EventKind
from simulator.bench import world_steps_per_second
from simulator.config import ScenarioConfig
from simulator.world import World


def _run(world: World, seed: int, steps: int):
    """NPC-NPC collisions and red-light crossings over `steps` (ego coasting; the run is
    continued after an ego collision so NPC statistics cover the same span)."""
    world.reset(seed)
    npc_collisions = reds = 0
    for _ in range(steps):
        for e in world.step(0.0, 0.0).events:
            if e.kind == EventKind.COLLISION and e.actor != 0 and e.other != 0:
                npc_collisions += 1
            elif e.kind == EventKind.RED_LIGHT:
                reds += 1
    return npc_collisions, reds


def test_reset_spawns_ego_and_npcs(world_no):
    obs = world_no.reset(5)
    st = obs.states
    assert st.n == 51 and st.id[obs.ego_index] == 0
    assert st.flags[0] & ActorFlag.EGO and not np.any(st.flags[1:] & ActorFlag.EGO)
    assert len(set(st.kind[1:].tolist())) == 4
    d = np.hypot(st.x[:, None] - st.x, st.y[:, None] - st.y) + np.eye(st.n) * 1e9
    assert d.min() >= world_no.config.spawn_clearance_m
    assert len(world_no.reset_events) == 51
    assert obs.route_lanes[-1] == obs.destination[0] and obs.route_lanes[0] == st.lane[0]
    st.validate()


def test_same_seed_identical_states():
    a, b = World(), World()
    a.reset(11)
    b.reset(11)
    for _ in range(400):
        ra, rb = a.step(0.5, 0.01), b.step(0.5, 0.01)
    for f in ra.observation.states.field_names():
        np.testing.assert_array_equal(getattr(ra.observation.states, f),
                                      getattr(rb.observation.states, f))
    b.reset(12)
    for _ in range(5):
        rb = b.step(0.0, 0.0)
    assert not np.array_equal(ra.observation.states.x, rb.observation.states.x)


def test_aggression_levels():
    w_no = World(ScenarioConfig(aggression="no"))
    no = [_run(w_no, seed, 5000) for seed in range(10)]
    w_hi = World(ScenarioConfig(aggression="high"))
    hi = [_run(w_hi, seed, 5000) for seed in range(6)]
    clean_seeds = sum(c == 0 for c, _ in no)
    assert clean_seeds >= 9, no
    no_c, no_r = sum(c for c, _ in no), sum(r for _, r in no)
    hi_c, hi_r = sum(c for c, _ in hi), sum(r for _, r in hi)
    assert hi_r >= 10 * max(no_r, 1), (no, hi)
    assert hi_c >= no_c + 5, (no, hi)


def test_collided_npcs_respawn_with_new_id():
    w = World(ScenarioConfig(aggression="high"))
    w.reset(0)
    despawned, spawned = [], []
    for _ in range(3000):
        for e in w.step(0.0, 0.0).events:
            if e.kind == EventKind.DESPAWN:
                despawned.append(e.actor)
            elif e.kind == EventKind.SPAWN:
                spawned.append(e.actor)
    assert despawned and spawned
    assert min(spawned) >= 51 and len(set(spawned)) == len(spawned)
    assert w.id.size == 51 and len(set(w.id.tolist())) == 51


@pytest.mark.benchmark(group="simulator")
def test_bench_world_step(benchmark):
    sps = benchmark.pedantic(world_steps_per_second, kwargs={"n_steps": 200}, rounds=1)
    assert sps > 0
