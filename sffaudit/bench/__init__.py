"""Every benchmark and measurement, in one package (it may import every part below the CLI).

- the paper's table over policies x aggression x seeds: `table` (the sweep), `units` (one run:
  record, audit, summarise, with the run's own provenance), run on `sffaudit.parallel` (local
  process pool or Ray); `stats` (paired bootstrap and Wilcoxon, Kaplan-Meier, log-rank),
  `meta` (bench_meta.json) and `publish` (every published file and the README's results block
  from runs.parquet, rendered by `sffaudit.report.bench_table` and `report.bench_stats`);
  `paired` compares two runs.parquet files (before / after a change);
- speed: `speed` (`sffaudit bench speed`), with `peers` (SUMO, highway-env) and the cost timers
  `world_cost`, `sff_cost`, `rss_cost`, `report_cost`;
- `reproduce_predictor`: records the runs and retrains the shipped predictor checkpoint;
- `grid_artefacts`: ego constraint violations under the grid and the exact potential.
"""
