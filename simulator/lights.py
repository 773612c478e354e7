"""Signal phases per crossroad, by `LightConfig.phasing`: "axis", N-S green / yellow / all-red
/ E-W green / yellow / all-red; "approach", each arm in turn (E, N, W, S) green / yellow /
all-red while the other three are red.

Each crossroad draws its green durations (two or four) and its cycle offset from the scenario
seed; `LightTiming` holds the result and is passed to the kernels as is (a named tuple).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sffaudit.log import LightState, RoadMap, TrafficLights
from simulator.config import LightConfig
from simulator.kernels import helper

_GREEN, _YELLOW, _RED = int(LightState.GREEN), int(LightState.YELLOW), int(LightState.RED)


class LightTiming(NamedTuple):
    """Per signal group g (G,): green_start_s / green_s within its junction's cycle [s];
    cycle_s and offset_s (G,) of the group's junction; yellow_s [s] (a float)."""

    green_start_s: np.ndarray
    green_s: np.ndarray
    cycle_s: np.ndarray
    offset_s: np.ndarray
    yellow_s: float

    @classmethod
    def draw(cls, rm: RoadMap, cfg: LightConfig, rng: np.random.Generator) -> LightTiming:
        """Each crossroad's green durations [s] (two for "axis" phasing, four for "approach")
        and cycle offset drawn from `rng`. A phase's slot is its green, yellow and all-red; a
        group's green starts after the slots of the phases before its own."""
        n_j = int(rm.junction_center.shape[0])
        n_groups = rm.signal_junction.size
        if cfg.phasing == "approach":
            n_phase = 4
            phase = np.arange(n_groups) % 4  # group 4 * junction + arm: arm's own phase
        else:
            n_phase = 2
            phase = np.asarray(rm.extra.get("signal_axis", np.zeros(n_groups)), int)
        green = rng.uniform(cfg.green_min_s, cfg.green_max_s, size=(n_j, n_phase))
        slot = green + cfg.yellow_s + cfg.all_red_s
        cycle = slot.sum(axis=1)
        offset = rng.uniform(0.0, 1.0, size=n_j) * cycle
        before = np.cumsum(slot, axis=1) - slot  # (n_j, n_phase) start of each phase's green
        j = rm.signal_junction
        return cls(before[j, phase], green[j, phase], cycle[j], offset[j], float(cfg.yellow_s))

    def states(self, t_s: float) -> np.ndarray:
        """(G,) int8 LightState of every group at time t_s."""
        out = np.empty(self.cycle_s.shape[0], np.int8)
        light_states(float(t_s), self, out)
        return out

    def lights(self, step: int, dt_s: float) -> TrafficLights:
        """`TrafficLights` at step k (t = k * dt_s)."""
        st = self.states(step * dt_s)
        return TrafficLights(ids=np.arange(st.size, dtype=np.int32), state=st)


@helper
def light_states(t_s, timing, out):
    """Write into out (G,) int8 the LightState of every group at time t_s [s]."""
    offset, cycle, start, green = (
        timing.offset_s,
        timing.cycle_s,
        timing.green_start_s,
        timing.green_s,
    )
    yellow = timing.yellow_s
    for g in range(out.shape[0]):
        ph = (t_s + offset[g]) % cycle[g] - start[g]
        if ph < 0.0:
            ph += cycle[g]
        if ph < green[g]:
            out[g] = _GREEN
        elif ph < green[g] + yellow:
            out[g] = _YELLOW
        else:
            out[g] = _RED
