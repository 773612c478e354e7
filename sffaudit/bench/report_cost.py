"""Report cost: timing of the report writers on a synthetic audit (the audit itself is not timed).

`python -m sffaudit.bench.report_cost [steps] [actors]` prints the medians of `measure`.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from sffaudit.report.synthetic import synthetic_result


def measure(n_steps: int = 5000, n_actors: int = 51, repeats: int = 3) -> dict[str, float]:
    """Median wall times [s] of `write_rrd` and of the whole `write_report` (after one warm-up
    call, so library imports and font caches are not counted) for an n_steps x n_actors run."""
    from sffaudit.report import write_report
    from sffaudit.viz.rerun_export import write_rrd

    result = synthetic_result(n_steps=n_steps, n_actors=n_actors)
    rrd_s, report_s = [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_report(result, out)
        for _ in range(repeats):
            t0 = time.perf_counter()
            write_rrd(result, out / "run.rrd")
            rrd_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            write_report(result, out)
            report_s.append(time.perf_counter() - t0)
    return {
        "steps": float(n_steps),
        "actors": float(n_actors),
        "write_rrd_s": statistics.median(rrd_s),
        "write_report_s": statistics.median(report_s),
    }


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:3]]
    for key, value in measure(*args).items():
        print(f"{key}: {value:.3f}")
