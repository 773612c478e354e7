"""Every benchmark and measurement, in one package (it may import every part below the CLI).

- the paper's table over policies x aggression x seeds: `table` (the sweep), `units` (one run:
  record, audit, summarise), `backends` (local process pool or Ray); the table is rendered by
  `sffaudit.report.bench_table`;
- speed: `speed` (`sffaudit bench speed`), with `peers` (SUMO, highway-env) and the cost timers
  `world_cost`, `sff_cost`, `rss_cost`, `report_cost`;
- `reproduce_predictor`: records the runs and retrains the shipped predictor checkpoint;
- `grid_artefacts`: ego constraint violations under the grid and the exact potential.
"""
