"""The fused world step equals the step it replaced, bit for bit.

`_legacy_world` holds the driver kernel, the contact kernel and `World` as they were before the
step was fused into one kernel (verbatim). Same seed and ego controls must give the same
observations and events at every step, and the kernels must agree on any rows.
"""

import copy

import numpy as np
import pytest
from _legacy_world import LegacyWorld, _legacy_contacts_kernel, legacy_drive

from sffaudit.log import ActorFlag
from simulator import drivers, world
from simulator.collision import _kernel as contacts_kernel
from simulator.config import AggressionLevel, DriverParams, ScenarioConfig
from simulator.drivers import drive, drive_one, param_vector
from simulator.state import DriverState, Scene
from simulator.world import World

_ARRAY_FIELDS = ("route_lanes", "lane_s_m", "lane_offset_m", "next_connector", "previous_lane")


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _assert_same_observation(a, b) -> None:
    assert (a.step, a.t_s, a.dt_s, a.ego_index, a.destination) == (
        b.step,
        b.t_s,
        b.dt_s,
        b.ego_index,
        b.destination,
    )
    for f in a.states.field_names():
        assert _same_array(getattr(a.states, f), getattr(b.states, f)), f
    assert _same_array(a.lights.ids, b.lights.ids) and _same_array(a.lights.state, b.lights.state)
    for f in _ARRAY_FIELDS:
        assert _same_array(getattr(a, f), getattr(b, f)), f
    assert a.vehicle_specs == b.vehicle_specs


def _ego_controls(k: int) -> tuple[float, float]:
    """A deterministic ego schedule that drives, brakes and turns (so it meets the NPCs)."""
    return 1.5 * np.sin(0.013 * k) + 0.4, 0.12 * np.sin(0.021 * k)


@pytest.mark.parametrize(
    ("aggression", "seed", "steps"),
    [("no", 0, 1500), ("intermediate", 3, 1500), ("high", 7, 2500), ("high", 11, 1500)],
)
def test_world_matches_legacy_step(aggression, seed, steps):
    cfg = ScenarioConfig(aggression=aggression)
    new, old = World(cfg), LegacyWorld(cfg)
    _assert_same_observation(new.reset(seed), old.reset(seed))
    assert new.reset_events == old.reset_events
    kinds = set()
    for k in range(steps):
        a, st = _ego_controls(k)
        rn, ro = new.step(a, st), old.step(a, st)
        _assert_same_observation(rn.observation, ro.observation)
        assert rn.events == ro.events, k
        assert rn.done == ro.done
        kinds.update(e.kind for e in rn.events)
        np.testing.assert_array_equal(new.collided_s, old.collided_s)
        np.testing.assert_array_equal(new.contact, old.contact)
    if aggression == "high":
        assert {"collision", "despawn", "spawn", "red_light"} <= {str(x) for x in kinds}


def _snapshot_scenes(n_scenes: int = 25):
    """Scenes from a running high-aggression town (lane changes, collisions, junctions)."""
    w = World(ScenarioConfig(aggression="high"))
    w.reset(5)
    scenes = []
    for k in range(40 * n_scenes):
        w.step(*_ego_controls(k))
        if k % 40 == 39:
            scenes.append(copy.deepcopy(w))
    return scenes


@pytest.fixture(scope="module")
def scenes():
    return _snapshot_scenes()


def _scene_of(w: World) -> Scene:
    return Scene(
        w.geometry,
        w.x,
        w.y,
        w.yaw,
        w.speed,
        w.length,
        w.width,
        w.wheelbase,
        w.max_accel,
        w.comfort_brake,
        w.max_brake,
        w.max_steer,
        w.speed_factor,
        w.lane,
        w.s,
        w.d,
        w.next_conn,
        w.prev_lane,
        w.flags.copy(),
        w._light_state,
    )


def _copy_state(s: DriverState) -> DriverState:
    return DriverState(s.f.copy(), s.i.copy(), s.b.copy())


@pytest.mark.parametrize("random_lane_changes", [True, False])
def test_drive_matches_legacy_kernel(scenes, random_lane_changes):
    rng = np.random.default_rng(0)
    for w in scenes:
        params = param_vector(
            DriverParams(),
            AggressionLevel.named("high"),
            0.05,
            random_lane_changes=random_lane_changes,
        )
        u = rng.random((w._n, 4))
        for rows in (np.arange(1, w._n), rng.permutation(w._n)[:7], np.array([0])):
            s_new, s_old = _copy_state(w.driver), _copy_state(w.driver)
            sc_new, sc_old = _scene_of(w), _scene_of(w)
            out_new = drive(sc_new, rows, s_new, params, u)
            out_old = legacy_drive(sc_old, rows, s_old, params, u)
            for f in ("accel", "steer", "reason", "binding_row", "binding_dist_m"):
                assert _same_array(getattr(out_new, f), getattr(out_old, f)), f
            assert _same_array(sc_new.flags, sc_old.flags)
            for blk in ("f", "i", "b"):
                assert _same_array(getattr(s_new, blk), getattr(s_old, blk))


def test_drive_one_matches_drive(scenes):
    params = param_vector(
        DriverParams(), AggressionLevel.named("no"), 0.05, random_lane_changes=False
    )
    for w in scenes:
        u = np.ones((w._n, 4))
        for row in (0, 3, w._n - 1):
            s_a, s_b = _copy_state(w.driver), _copy_state(w.driver)
            sc = _scene_of(w)
            ref = drive(sc, np.array([row]), s_a, params, u)
            flags = w.flags.copy()
            got = drive_one(
                row,
                u,
                params,
                *w.geometry.packed,
                w.x,
                w.y,
                w.yaw,
                w.speed,
                w.length,
                w.width,
                w._spec,
                w.lane,
                w.s,
                w.d,
                w.next_conn,
                w.prev_lane,
                flags,
                w._light_state,
                s_b.f,
                s_b.i,
                s_b.b,
            )
            assert got[0] == ref.accel[0] and got[1] == ref.steer[0]
            assert (got[2], got[3], got[4]) == (
                ref.reason[0],
                ref.binding_row[0],
                ref.binding_dist_m[0],
            )
            assert _same_array(flags, sc.flags)
            assert _same_array(s_a.f, s_b.f) and _same_array(s_a.i, s_b.i)


def test_contacts_match_legacy_kernel():
    rng = np.random.default_rng(1)
    n = 30
    c_new, c_old = np.zeros((n, n), bool), np.zeros((n, n), bool)
    out_new, out_old = np.empty((4 * n + 4, 2), np.int64), np.empty((4 * n + 4, 2), np.int64)
    x, y = rng.uniform(0, 40, n), rng.uniform(0, 40, n)
    yaw = rng.uniform(-np.pi, np.pi, n)
    length, width = rng.uniform(3, 9, n), rng.uniform(1.5, 2.6, n)
    total = 0
    for _ in range(200):  # boxes drift: contacts start, persist and end
        x += rng.normal(0, 0.8, n)
        y += rng.normal(0, 0.8, n)
        yaw += rng.normal(0, 0.1, n)
        k_new = contacts_kernel(x, y, yaw, length, width, c_new, out_new)
        k_old = _legacy_contacts_kernel(x, y, yaw, length, width, c_old, out_old)
        assert k_new == k_old
        np.testing.assert_array_equal(out_new[:k_new], out_old[:k_old])
        np.testing.assert_array_equal(c_new, c_old)
        total += k_new
    assert total > 20


def test_observation_never_aliases_the_world():
    w = World()
    obs = w.reset(2)
    before = copy.deepcopy(obs)
    w.step(1.0, 0.1)
    arrays = [getattr(obs.states, f) for f in obs.states.field_names()]
    arrays += [
        obs.lane_s_m,
        obs.lane_offset_m,
        obs.next_connector,
        obs.previous_lane,
        obs.lights.state,
    ]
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
    d = w.driver
    assert np.shares_memory(d.dest_lane, d.i) and np.shares_memory(d.lc_d0, d.f)
    assert np.shares_memory(d.committed, d.b)
    assert w.flags.dtype == np.uint32 and w.flags[0] & ActorFlag.EGO


def test_kernels_watch_the_sources_they_inline():
    stamp = world._step_kernel._cache._cache_file._source_stamp
    names = [name for name, _, _ in stamp[1]]
    assert names == [
        "simulator.drivers",
        "simulator.tracking",
        "simulator.collision",
        "simulator.lights",
        "simulator.dynamics",
        "simulator.lanekernels",
    ]
    assert drivers._drive_kernel._cache._cache_file._source_stamp[1][0][0] == (
        "simulator.lanekernels"
    )


def test_copied_world_keeps_its_rows_bound():
    import pickle

    w = World()
    w.reset(4)
    for k in range(30):
        w.step(*_ego_controls(k))
    for start, clone in ((30, copy.deepcopy), (60, lambda x: pickle.loads(pickle.dumps(x)))):
        c = clone(w)
        assert np.shares_memory(c.x, c._f) and not np.shares_memory(c.x, w._f)
        assert np.shares_memory(c.driver.dest_s, c.driver.f)
        for k in range(start, start + 30):
            _assert_same_observation(
                c.step(*_ego_controls(k)).observation, w.step(*_ego_controls(k)).observation
            )
