"""Write and read a full-size run (5000 steps x 51 actors). Speed is measured by the benchmark
functions (`pytest tests/log/test_bench.py --benchmark-enable`), not by timed asserts."""

from __future__ import annotations

from pathlib import Path

import pytest

from sffaudit.log import read
from tests.log.conftest import SyntheticRun, synthetic_run, write_run

T_STEPS, N_ACTORS = 5000, 51


@pytest.fixture(scope="module")
def big_run() -> SyntheticRun:
    return synthetic_run(T_STEPS, N_ACTORS, seed=1)


@pytest.fixture(scope="module")
def big_file(tmp_path_factory: pytest.TempPathFactory, big_run: SyntheticRun) -> Path:
    return write_run(tmp_path_factory.mktemp("bench") / "big.mcap", big_run)


def test_bench_write_5000x51(benchmark, big_run: SyntheticRun, tmp_path: Path) -> None:
    path = tmp_path / "w.mcap"
    benchmark.pedantic(
        lambda: write_run(path, big_run, force=True), rounds=3, iterations=1, warmup_rounds=0
    )
    assert path.stat().st_size > 0


def test_bench_read_5000x51(benchmark, big_file: Path) -> None:
    log = benchmark.pedantic(lambda: read(big_file), rounds=5, iterations=1, warmup_rounds=1)
    assert log.complete and log.recovered_steps == T_STEPS
    assert log.states.x.shape == (T_STEPS, log.states.n_actors) and log.states.n_actors >= N_ACTORS
    assert len(log.decisions) == T_STEPS
