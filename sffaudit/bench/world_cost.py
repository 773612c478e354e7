"""World cost: `World.step` calls per second of the bundled simulator.

    .venv/bin/python -m sffaudit.bench.world_cost
"""

from __future__ import annotations

import time

from simulator.config import ScenarioConfig
from simulator.world import World


def world_steps_per_second(n_steps: int = 2000, seed: int = 0,
                           config: ScenarioConfig | None = None) -> float:
    """World.step calls per second (51 vehicles by default, ego coasting), after a warm-up."""
    world = World(config)
    world.reset(seed)
    for _ in range(50):  # JIT warm-up
        world.step(0.0, 0.0)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        world.step(0.0, 0.0)
    return n_steps / (time.perf_counter() - t0)


if __name__ == "__main__":
    print(f"{world_steps_per_second():.0f} steps/s")
