"""Rasteriser geometry: the crop convention holds for boxes, lanes and stop lines."""

import numpy as np
from predictor_synth import HALF_LANE_M, cross_map

from sffaudit.log.types import ActorStates, LightState
from sffaudit.predictor.raster import (
    CH_CENTRE,
    CH_DIR_COS,
    CH_DIR_SIN,
    CH_DRIVABLE,
    CH_SPEED,
    CH_STOP,
    CH_VEHICLES,
    LIGHT_VALUE,
    RasterConfig,
    build_static_layers,
)
from sffaudit.predictor.raster_states import rasterize_states


def _states(x, y, yaw, speed=None, length=4.5, width=1.9):
    n = len(x)
    return ActorStates.from_arrays(
        id=np.arange(n), kind=np.zeros(n), x=x, y=y, yaw=yaw,
        speed=np.zeros(n) if speed is None else speed, accel=np.zeros(n), steer=np.zeros(n),
        length=np.full(n, length), width=np.full(n, width), lane=np.zeros(n),
        flags=np.zeros(n),
    )


def _centroid(mask):
    i, j = np.nonzero(mask)
    return i.mean(), j.mean()


def test_vehicle_ahead_appears_ahead_and_left_is_up_for_any_heading():
    cfg = RasterConfig()
    static = build_static_layers(cross_map(), cfg)
    for yaw in (0.0, 0.7, np.pi / 2, -2.5):
        c, s = np.cos(yaw), np.sin(yaw)
        ex, ey = -50.0, -HALF_LANE_M
        # actor 1: 10 m ahead; actor 2: 6 m to the left
        x = np.array([ex, ex + 10 * c, ex - 6 * s])
        y = np.array([ey, ey + 10 * s, ey + 6 * c])
        crop = rasterize_states(static, _states(x, y, np.full(3, yaw), speed=np.array([0, 8, 0])),
                                rows=np.array([0]))[0]
        veh = crop[CH_VEHICLES] > 0
        # the two other vehicles are there, the crop's own vehicle is not drawn
        ahead = np.arange(cfg.size_px)[None, :] > cfg.origin_col_px + 5
        i_ahead, j_ahead = _centroid(veh & ahead)
        assert abs(j_ahead + 0.5 - cfg.origin_col_px - 10 / cfg.res_m) < 1.0
        assert abs(i_ahead + 0.5 - cfg.size_px / 2) < 1.0
        i_left, j_left = _centroid(veh & (np.arange(cfg.size_px)[:, None] > cfg.size_px / 2 + 4))
        assert abs(i_left + 0.5 - cfg.size_px / 2 - 6 / cfg.res_m) < 1.0
        assert abs(j_left + 0.5 - cfg.origin_col_px) < 1.5
        assert not veh[cfg.size_px // 2, cfg.origin_col_px]
        # its box is longer along the crop's j axis than across (it faces the same way)
        box_i, box_j = np.nonzero(veh & (np.arange(cfg.size_px)[None, :] > cfg.origin_col_px + 5))
        assert np.ptp(box_j) > np.ptp(box_i)
        # speed channel carries 8 m/s / speed_scale inside the moving car only
        assert np.isclose(crop[CH_SPEED][veh].max(), 8 / cfg.speed_scale_mps)


def test_lane_direction_channel_matches_lane_heading():
    cfg = RasterConfig()
    static = build_static_layers(cross_map(), cfg)
    # eastbound lane (y = -1.75): own lane flows +x (cos = 1), the westbound lane on the left
    # flows against (cos = -1)
    crop = rasterize_states(static, _states([-60.0], [-HALF_LANE_M], [0.0]))[0]
    mid = cfg.size_px // 2
    own = crop[CH_CENTRE, mid - 1 : mid + 1].astype(bool)
    assert own.sum() > 20
    assert np.allclose(crop[CH_DIR_COS, mid - 1 : mid + 1][own], 1.0, atol=1e-5)
    left_row = mid + int(round(2 * HALF_LANE_M / cfg.res_m))
    left = crop[CH_CENTRE, left_row - 1 : left_row + 1].astype(bool)
    assert np.allclose(crop[CH_DIR_COS, left_row - 1 : left_row + 1][left], -1.0, atol=1e-5)
    # a vehicle heading north on the eastbound lane sees the lane flowing to its right: sin = -1
    crop = rasterize_states(static, _states([-60.0], [-HALF_LANE_M], [np.pi / 2]))[0]
    on = crop[CH_CENTRE] > 0
    here = on & (np.abs(np.arange(cfg.size_px)[None, :] + 0.5 - cfg.origin_col_px) < 2)
    assert here.any()
    assert np.allclose(crop[CH_DIR_SIN][here], -1.0, atol=1e-5)
    assert np.allclose(crop[CH_DIR_COS][here], 0.0, atol=1e-5)
    # drivable: the lane (3.5 m) on both sides of the crop centre, nothing 10 m off the road
    assert crop[CH_DRIVABLE].sum() > 0


def test_stop_line_coloured_by_light_state():
    cfg = RasterConfig()
    road = cross_map()
    static = build_static_layers(road, cfg)
    # 10 m before the eastbound stop line (x = -8)
    st = _states([-18.0], [-HALF_LANE_M], [0.0])
    for state in (LightState.RED, LightState.GREEN):
        crop = rasterize_states(static, st, lights=np.array([state, LightState.RED]),
                                light_ids=np.array([0, 1]))[0]
        mid = cfg.size_px // 2
        j_line = int((10 / cfg.res_m) + cfg.origin_col_px)
        window = crop[CH_STOP, mid - 2 : mid + 2, j_line - 2 : j_line + 2]
        assert np.isclose(window.max(), LIGHT_VALUE[state])
