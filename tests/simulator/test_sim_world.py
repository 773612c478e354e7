import numpy as np
import pytest

from sffaudit.bench.world_cost import world_steps_per_second
from sffaudit.log import ActorFlag, EventKind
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


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _assert_same_observation(a, b) -> None:
    assert (a.step, a.t_s, a.ego_index, a.destination) == (
        b.step,
        b.t_s,
        b.ego_index,
        b.destination,
    )
    for f in a.states.field_names():
        assert _same_array(getattr(a.states, f), getattr(b.states, f)), f
    assert _same_array(a.lights.state, b.lights.state)
    for f in ("route_lanes", "lane_s_m", "lane_offset_m", "next_connector", "previous_lane"):
        assert _same_array(getattr(a, f), getattr(b, f)), f


def _ego_controls(k: int) -> tuple[float, float]:
    """A deterministic ego schedule that drives, brakes and turns (so it meets the NPCs)."""
    return 1.5 * np.sin(0.013 * k) + 0.4, 0.12 * np.sin(0.021 * k)


def test_step_is_deterministic_to_the_bit():
    """Same seed and controls: identical observations, events and driver memory."""
    a, b = World(ScenarioConfig(aggression="high")), World(ScenarioConfig(aggression="high"))
    _assert_same_observation(a.reset(7), b.reset(7))
    for k in range(1500):
        ra, rb = a.step(*_ego_controls(k)), b.step(*_ego_controls(k))
        _assert_same_observation(ra.observation, rb.observation)
        assert ra.events == rb.events
    for blk in ("f", "i", "b"):
        assert _same_array(getattr(a.driver, blk), getattr(b.driver, blk))
    assert _same_array(a.contact, b.contact) and _same_array(a.collided_s, b.collided_s)


def test_observation_never_aliases_the_world():
    import copy

    w = World()
    obs = w.reset(2)
    before = copy.deepcopy(obs)
    w.step(1.0, 0.1)
    arrays = [getattr(obs.states, f) for f in obs.states.field_names()]
    arrays += [obs.lane_s_m, obs.lane_offset_m, obs.next_connector, obs.previous_lane]
    arrays.append(obs.lights.state)
    live = [w._f, w._i, w._spec, w.flags, w.id, w.kind, w._light_state, w.driver.f, w.driver.i]
    for a in arrays:
        assert not any(np.shares_memory(a, b) for b in live)
    _assert_same_observation(obs, before)
    w.x[:] = 1e6  # the world writes through its named rows into its blocks
    assert w._f[0, 0] == 1e6 and obs.states.x[0] != 1e6


def test_world_rows_are_views_of_its_blocks():
    w = World()
    w.reset(0)
    assert np.shares_memory(w.x, w._f) and np.shares_memory(w.d, w._f)
    assert np.shares_memory(w.wheelbase, w._spec) and np.shares_memory(w.prev_lane, w._i)
    for name in w._actors._fields:  # the kernels' named view is the same rows
        assert getattr(w._actors, name) is getattr(w, name)
    d = w.driver
    assert np.shares_memory(d.dest_lane, d.i) and np.shares_memory(d.lc_d0, d.f)
    assert np.shares_memory(d.committed, d.b) and d.memory.lc_t is d.lc_t
    assert w.flags.dtype == np.uint32 and w.flags[0] & ActorFlag.EGO


def test_copied_world_keeps_its_rows_bound():
    import copy
    import pickle

    w = World()
    w.reset(4)
    for k in range(30):
        w.step(*_ego_controls(k))
    for start, clone in ((30, copy.deepcopy), (60, lambda x: pickle.loads(pickle.dumps(x)))):
        c = clone(w)
        assert np.shares_memory(c.x, c._f) and not np.shares_memory(c.x, w._f)
        assert c._actors.x is c.x and c._buffers.contact is c.contact
        assert np.shares_memory(c.driver.dest_s, c.driver.f)
        for k in range(start, start + 30):
            _assert_same_observation(
                c.step(*_ego_controls(k)).observation, w.step(*_ego_controls(k)).observation
            )
