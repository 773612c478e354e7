"""Speed of the avoidability analysis (`sffaudit.audit.avoid`): wall time per collision on one
core, warm (after the audit that found the collisions), for logs given on the command line:

    python -m sffaudit.bench.avoid_speed LOG.mcap [LOG.mcap ...]

prints one line per log: steps x actors, collisions, seconds per collision (median of 3).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path


def avoid_seconds_per_collision(path: Path, repeats: int = 3) -> tuple[int, int, int, float]:
    """(steps, actors, collisions, median wall time [s] of the whole analysis / collision)."""
    from sffaudit.audit import AuditConfig, audit
    from sffaudit.audit.avoid import AvoidConfig, avoidability
    from sffaudit.audit.run import sff_config_for
    from sffaudit.log import read

    log = read(path)
    config = AuditConfig(rss=False)
    result = audit(log, config)
    n = len(result.collisions)
    if n == 0:
        return log.states.n_steps, log.states.n_actors, 0, float("nan")
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        avoidability(log.states, log.road_map, log.meta.specs, result.collisions,
                     sff_config_for(config), log.dt_s, AvoidConfig(window_s=config.avoid_window_s))
        times.append(time.perf_counter() - t)
    return log.states.n_steps, log.states.n_actors, n, statistics.median(times) / n


def main(argv: list[str]) -> None:
    for name in argv:
        steps, actors, n, per = avoid_seconds_per_collision(Path(name))
        text = "no collision" if n == 0 else f"{per:.3f} s per collision"
        print(f"{Path(name).name}: {steps} steps x {actors} actors, {n} collisions, {text}")


if __name__ == "__main__":
    main(sys.argv[1:])
