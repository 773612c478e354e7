"""Labels are finite differences of the logged states; datasets survive save/load and MCAP."""

import numpy as np
import pytest
from predictor_synth import traffic_log

from sffaudit.errors import ConfigError
from sffaudit.log import RunWriter, TrafficLights
from sffaudit.predictor.dataset import (
    DatasetConfig,
    PredictorDataset,
    aggression_name,
    build_dataset,
    samples_from_log,
)


def test_labels_match_finite_differences_of_logged_states():
    log = traffic_log(seed=3, n=10, steps=300)
    ds = samples_from_log(log, DatasetConfig(step_stride=7), np.random.default_rng(0))
    assert len(ds) > 50
    st = log.states
    rng = np.random.default_rng(1)
    for b in rng.choice(len(ds), 20, replace=False):
        k, j = int(ds.step[b]), int(np.flatnonzero(st.ids == ds.actor_id[b])[0])
        yaw0 = st.yaw[k, j]
        for i in range(15):
            k1, k2 = k + 4 * i, k + 4 * (i + 1)  # 0.2 s = 4 steps of 0.05 s
            assert st.valid[k2, j]
            v1 = st.speed[k1, j] * np.array([np.cos(st.yaw[k1, j]), np.sin(st.yaw[k1, j])])
            v2 = st.speed[k2, j] * np.array([np.cos(st.yaw[k2, j]), np.sin(st.yaw[k2, j])])
            a_world = (v2 - v1) / 0.2
            fwd = np.array([np.cos(yaw0), np.sin(yaw0)])
            left = np.array([-np.sin(yaw0), np.cos(yaw0)])
            assert np.isclose(ds.accel[b, i, 0], a_world @ fwd, atol=1e-4)
            assert np.isclose(ds.accel[b, i, 1], a_world @ left, atol=1e-4)
            d = np.array([st.x[k2, j] - st.x[k, j], st.y[k2, j] - st.y[k, j]])
            assert np.isclose(ds.future[b, i, 0], d @ fwd, atol=1e-3)
            assert np.isclose(ds.future[b, i, 1], d @ left, atol=1e-3)
    # the logged accel of this synthetic driver is piecewise constant over each step, so the
    # longitudinal label over the first interval equals the mean of the logged accel
    k, j = int(ds.step[0]), int(np.flatnonzero(st.ids == ds.actor_id[0])[0])
    v = st.speed[k : k + 5, j]
    if np.all(v > 0):
        assert np.isclose(ds.accel[0, 0, 0], st.accel[k : k + 4, j].mean(), atol=1e-4)


def test_only_actors_valid_over_the_whole_horizon_are_sampled():
    log = traffic_log(seed=4, n=10, steps=300)
    ds = samples_from_log(log, DatasetConfig(step_stride=1), np.random.default_rng(0))
    st = log.states
    cols = np.searchsorted(st.ids, ds.actor_id)
    assert np.all(st.valid[ds.step + 60, cols]) and np.all(st.valid[ds.step, cols])
    assert ds.step.max() + 60 < st.n_steps


def test_dataset_npz_round_trip(tmp_path):
    ds = build_dataset([traffic_log(seed=1, n=6, steps=200)], DatasetConfig(step_stride=10))
    path = tmp_path / "ds.npz"
    ds.save(path)
    back = PredictorDataset.load(path)
    assert len(back) == len(ds)
    assert np.array_equal(back.raster_q, ds.raster_q) and np.array_equal(back.accel, ds.accel)


def test_label_interval_must_fit_the_log_step():
    with pytest.raises(ConfigError):
        samples_from_log(traffic_log(n=3, steps=200), DatasetConfig(label_dt_s=0.17),
                         np.random.default_rng(0))


def test_aggression_names_are_read_leniently():
    assert aggression_name({"aggression": "high"}) == "High"
    assert aggression_name({"aggression": 1}) == "Low"
    assert aggression_name({"aggression": {"name": "Intermediate", "ignore_lights": 0.1}}) == (
        "Intermediate")
    assert aggression_name({}) == "unknown"


def test_dataset_from_an_mcap_recording(tmp_path):
    log = traffic_log(seed=2, n=6, steps=200, aggression="Low")
    path = tmp_path / "run.mcap"
    st = log.states
    with RunWriter(path, log.meta, log.road_map) as w:
        for k in range(st.n_steps):
            lights = TrafficLights(ids=log.light_ids.astype(np.int32), state=log.lights[k])
            w.write_step(int(st.steps[k]), float(st.t_s[k]), st.at(k), lights=lights)
    from_file = build_dataset([path], DatasetConfig(step_stride=10))
    in_memory = build_dataset([log], DatasetConfig(step_stride=10))
    assert len(from_file) == len(in_memory) > 0
    assert np.all(from_file.aggression == 1)
    assert np.allclose(from_file.accel, in_memory.accel, atol=1e-4)
    assert np.array_equal(from_file.raster_q, in_memory.raster_q)
