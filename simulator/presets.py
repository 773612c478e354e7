"""Named scenarios ("presets"): the town, its signals and its spawn rule, by name.

A run names its preset (`sffaudit record --town NAME`, `bench ... --town NAME`) and the run
metadata records it (`scenario["preset"]`), so an audit and the benchmark know which town a log
comes from. Every preset keeps the paper's traffic: 50 NPCs of the four kinds, at the same
aggression table (`AggressionLevel`).

| preset | block, stub [m] | road + junction lane-km | signals (green [s]) | NPCs on route |
|---|---|---|---|---|
| `calibrated` (default) | 56, 6 | 5.0 + 3.4 | one approach at a time (8-12) | 40 %, 80 m, 250 m |
| `classic` | 110, 40 | 11.0 + 3.4 | two axes (12-22) | none |

(block: junction spacing; stub: the straight a border loop starts with; NPCs on route: the
share of NPC spawns drawn on the road lanes of the ego's route ahead, the length
scale of that draw and its reach, `ScenarioConfig`.)

`calibrated` is the town tuned so that the blind ego (`--policy none`) meets danger as often as
in the seed paper's CARLA Town10 (accident-free steps within +-25 % of the paper's Table 1 at
every level; `sffaudit bench calibrate` measures it; tuned on seeds 100-299 and 2000-2199): a
compact grid (10 NPCs per road lane-km against 4.5 in `classic`), CARLA's way of cycling a
junction's lights (one approach green at a time, about 10 s each, so every approach is red
three quarters of the cycle and queues form; CARLA documents this cycle for a junction's
traffic-light group), and 40 % of the NPCs spawned on the road ahead of the ego, where it will
meet them (CARLA's spawn points fill the small town the ego starts in). Measured on tuning
seeds: about 95 % of the blind ego's crashes are rear-ends, about half of them into cars
standing in a queue, and the NPCs' aggression changes its accident-free time little (in the
paper too: 406 / 333 / 337 / 318). `classic` is the town every earlier table was measured in,
kept for comparison.
"""

from __future__ import annotations

from collections.abc import Callable

from sffaudit.errors import ConfigError
from sffaudit.log.names import TOWNS
from simulator.config import AggressionLevel, LightConfig, ScenarioConfig, TownConfig

DEFAULT_PRESET = TOWNS[0]


def _classic(aggression: AggressionLevel, n_npcs: int, dt_s: float) -> ScenarioConfig:
    return ScenarioConfig(aggression=aggression, n_npcs=n_npcs, dt_s=dt_s, preset="classic")


def _calibrated(aggression: AggressionLevel, n_npcs: int, dt_s: float) -> ScenarioConfig:
    return ScenarioConfig(
        aggression=aggression,
        n_npcs=n_npcs,
        dt_s=dt_s,
        town=TownConfig(block_m=56.0, border_stub_m=6.0),
        lights=LightConfig(green_min_s=8.0, green_max_s=12.0, phasing="approach"),
        spawn_on_route_share=0.4,
        spawn_on_route_m=80.0,
        preset="calibrated",
    )


_PRESETS: dict[str, Callable[[AggressionLevel, int, float], ScenarioConfig]] = {
    "calibrated": _calibrated,
    "classic": _classic,
}
PRESETS: tuple[str, ...] = TOWNS
"""The preset names, the default first (the shared registry `sffaudit.log.names.TOWNS`)."""
if tuple(_PRESETS) != TOWNS:  # pragma: no cover - a registry edit without a preset
    raise RuntimeError(f"simulator.presets defines {tuple(_PRESETS)}, the registry {TOWNS}")


def scenario(
    preset: str = DEFAULT_PRESET, aggression: str = "no", n_npcs: int = 50, dt_s: float = 0.05
) -> ScenarioConfig:
    """The ScenarioConfig of preset `preset` at aggression level `aggression` (a name of
    `sffaudit.log.names.LEVELS`). `ConfigError` for an unknown preset or level."""
    key = str(preset).strip().lower()
    if key not in _PRESETS:
        raise ConfigError(f"Unknown town preset {preset!r}; use one of {', '.join(PRESETS)}.")
    return _PRESETS[key](AggressionLevel.named(aggression), n_npcs, dt_s)

