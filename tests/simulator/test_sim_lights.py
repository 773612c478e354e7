import numpy as np

from sffaudit.log import LightState
from simulator.config import LightConfig
from simulator.lights import LightTiming
from simulator.town import build_town


def test_phases_and_all_red():
    rm = build_town()
    t = LightTiming.draw(rm, LightConfig(), np.random.default_rng(3))
    axis = np.asarray(rm.extra["signal_axis"])
    times = np.arange(0.0, 200.0, 0.05)
    st = np.stack([t.states(x) for x in times])  # (T, G)
    for j in range(9):
        ns = st[:, (rm.signal_junction == j) & (axis == 0)]
        ew = st[:, (rm.signal_junction == j) & (axis == 1)]
        assert np.all(ns == ns[:, :1]) and np.all(ew == ew[:, :1])
        # never both axes non-red at once; all-red intervals exist
        assert not np.any((ns[:, 0] != LightState.RED) & (ew[:, 0] != LightState.RED))
        assert np.any((ns[:, 0] == LightState.RED) & (ew[:, 0] == LightState.RED))
        assert set(np.unique(ns)) == {0, 1, 2}
    t2 = LightTiming.draw(rm, LightConfig(), np.random.default_rng(3))
    np.testing.assert_array_equal(t2.states(37.3), t.states(37.3))
