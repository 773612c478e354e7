"""Option values and inputs the CLI must refuse (issue 18, findings 9, 12, 19, 20): exit code 2
and one line on stderr, before any work; nothing is written."""

from __future__ import annotations

from pathlib import Path

import pytest

from sffaudit.cli import main

from ._support import write_log

SHIPPED = str(Path(__file__).resolve().parents[2] / "sffaudit" / "predictor" / "predictor.pt")

OPTIONS = {
    "record_seed_-1": ["record", "-o", "{tmp}/r.mcap", "--seed", "-1"],
    "record_steps_0": ["record", "-o", "{tmp}/r.mcap", "--steps", "0"],
    "record_npcs_-1": ["record", "-o", "{tmp}/r.mcap", "--npcs", "-1"],
    "record_predictor_alone": ["record", "-o", "{tmp}/r.mcap", "--policy", "sff", "--predictor",
                               SHIPPED],
    "demo_steps_-5": ["demo", "-o", "{tmp}/demo", "--steps", "-5"],
    "bench_speed_steps_-1": ["bench", "speed", "--steps", "-1", "-o", "{tmp}/s.md"],
    "bench_table_workers_-2": ["bench", "table", "--workers", "-2", "-o", "{tmp}/b"],
    "bench_table_steps_0": ["bench", "table", "--steps", "0", "-o", "{tmp}/b"],
    "bench_table_iterations_0": ["bench", "table", "--iterations", "0", "-o", "{tmp}/b"],
    "bench_table_missing_predictor": ["bench", "table", "--predictor", "{tmp}/missing.pt",
                                      "-o", "{tmp}/b"],
    "train_minutes_nan": ["train-predictor", "{tmp}/short.mcap", "-o", "{tmp}/p.pt",
                          "--max-minutes", "nan"],
    "train_minutes_inf": ["train-predictor", "{tmp}/short.mcap", "-o", "{tmp}/p.pt",
                          "--max-minutes", "inf"],
    "train_minutes_0": ["train-predictor", "{tmp}/short.mcap", "-o", "{tmp}/p.pt",
                        "--max-minutes", "0"],
    "train_seed_-1": ["train-predictor", "{tmp}/short.mcap", "-o", "{tmp}/p.pt", "--seed", "-1"],
    "train_epochs_0": ["train-predictor", "{tmp}/short.mcap", "-o", "{tmp}/p.pt", "--epochs", "0"],
    "train_empty_recording": ["train-predictor", "{tmp}/empty.mcap", "-o", "{tmp}/p.pt"],
    "eval_short_recording": ["eval-predictor", SHIPPED, "{tmp}/short.mcap"],
    "eval_empty_recording": ["eval-predictor", SHIPPED, "{tmp}/empty.mcap"],
    "audit_predictor_alone": ["audit", "{tmp}/short.mcap", "-o", "{tmp}/a", "--predictor",
                              SHIPPED],
}


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("cli_bounds")
    write_log(tmp / "short.mcap", n_steps=10)  # 0.5 s, shorter than the 3 s label horizon
    write_log(tmp / "empty.mcap", n_steps=0)
    return tmp


@pytest.mark.parametrize("name", sorted(OPTIONS))
def test_refused_in_one_line(name: str, logs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = sorted(p.name for p in logs.iterdir())
    argv = [a.replace("{tmp}", str(logs)) for a in OPTIONS[name]]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert exc.value.code == 2, (name, exc.value.code, err)
    assert len(err.splitlines()) == 1 and err.startswith("sffaudit: error: "), (name, err)
    assert "Traceback" not in err and "nan" not in captured.out.lower(), name
    assert sorted(p.name for p in logs.iterdir()) == before, name
