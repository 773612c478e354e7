"""Crafted predictor configurations (issue 18, finding 11): every value that used to load and
then crash or allocate gigabytes is refused by `load_checkpoint` in one line naming the .json,
before anything is allocated; the unchanged configuration still loads."""

from __future__ import annotations

import json
import math

import pytest

from sffaudit.errors import ConfigError
from sffaudit.log import read
from sffaudit.predictor.raster import MIN_CELL_M, RasterConfig, build_static_layers

from ._support import ROOT, traced_peak_mb
from .test_fuzz_checkpoint import CFG, PT, _outcome

DOC = json.loads(CFG)

CRAFTED = {
    "oversample_0": ("raster", "static_oversample", 0),
    "oversample_negative": ("raster", "static_oversample", -3),
    "oversample_100000": ("raster", "static_oversample", 100_000),
    "oversample_float": ("raster", "static_oversample", 2.5),
    "res_1e-4": ("raster", "res_m", 1e-4),
    "res_0.02": ("raster", "res_m", 0.02),
    "res_0.05": ("raster", "res_m", 0.05),  # used to need more than 3 GB
    "res_string": ("raster", "res_m", "0.75"),
    "stop_depth_-1e9": ("raster", "stop_depth_m", -1e9),
    "centre_zero": ("raster", "centre_half_width_m", 0.0),
    "speed_scale_huge": ("raster", "speed_scale_mps", 1e30),
    "size_1e6": ("raster", "size_px", 1_000_000),
    "horizon_1e6": ("model", "horizon", 1_000_000),
    "modes_bool": ("model", "n_modes", True),
    "label_dt_negative": ("model", "label_dt_s", -0.2),
    "in_channels_3": ("model", "in_channels", 3),
    "n_features_7": ("model", "n_features", 7),
}


def _with(section: str, key: str, value: object) -> bytes:
    doc = json.loads(CFG)
    doc[section][key] = value
    return json.dumps(doc).encode()


def test_unchanged_configuration_loads() -> None:
    assert _outcome(PT) == "ok"


@pytest.mark.parametrize("name", sorted(CRAFTED))
def test_crafted_configuration_is_refused(name: str) -> None:
    section, key, value = CRAFTED[name]
    assert _outcome(PT, _with(section, key, value)) == "CheckpointError", name


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
def test_json_constants_are_refused(constant: str) -> None:
    text = json.dumps(DOC).replace(f'"res_m": {DOC["raster"]["res_m"]}', f'"res_m": {constant}')
    assert constant in text
    assert _outcome(PT, text.encode()) == "CheckpointError"
    assert math.isfinite(DOC["raster"]["res_m"])


def test_finest_raster_on_a_real_map_is_bounded() -> None:
    """The finest world-grid cell the configuration allows (MIN_CELL_M), drawn on the 466 m
    sample town, allocates well under 500 MB (numpy's allocations, traced)."""
    road = read(ROOT / "recordings" / "sample.mcap").road_map
    config = RasterConfig(res_m=2 * MIN_CELL_M, static_oversample=2)
    layers = []
    peak = traced_peak_mb(lambda: layers.append(build_static_layers(road, config)))
    assert layers[0].rows * layers[0].cols > 3_000_000  # it did draw the fine grid
    assert peak < 500, peak
    with pytest.raises(ConfigError):  # one step finer is refused before anything is drawn
        RasterConfig(res_m=2 * MIN_CELL_M, static_oversample=3)
