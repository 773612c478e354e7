"""The published benchmark files and the README's results block are what the code writes from
the committed runs.parquet; the splice and its command line refuse bad input in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sffaudit.bench.meta import bench_meta
from sffaudit.bench.publish import BEGIN, END, extract, load_runs, main, readme_block, splice
from sffaudit.bench.stats import ALPHA, logrank_table, paired_differences, survival_summary
from sffaudit.errors import SffauditError
from sffaudit.report.bench_stats import paired_markdown
from sffaudit.report.bench_table import summarize_runs, table_markdown

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "reports" / "bench"


@pytest.fixture(scope="module")
def runs():
    return load_runs(BENCH)


def test_readme_block_is_generated_from_the_committed_runs(runs) -> None:
    committed = extract((ROOT / "README.md").read_text())
    assert committed == readme_block(runs, "reports/bench"), (
        "README results block is stale: run `python -m sffaudit.bench.publish reports/bench "
        "--readme README.md`"
    )


def test_committed_text_files_regenerate_from_runs(runs) -> None:
    assert json.loads((BENCH / "bench_meta.json").read_text()) == bench_meta(runs)
    assert (BENCH / "table.md").read_text() == table_markdown(summarize_runs(runs))
    md = paired_markdown(paired_differences(runs), survival_summary(runs), logrank_table(runs),
                         ALPHA)  # fmt: skip
    assert (BENCH / "paired.md").read_text() == md
    for level in survival_summary(runs)["level"].unique():
        assert (BENCH / f"survival_{level}.png").read_bytes()[:4] == b"\x89PNG"


def test_splice_replaces_only_the_block() -> None:
    text = f"# T\n\nbefore\n{BEGIN}\nold\nlines\n{END}\nafter\n"
    new = splice(text, "new\n")
    assert new == f"# T\n\nbefore\n{BEGIN}\nnew\n{END}\nafter\n"
    assert extract(new) == "new\n" and splice(new, "new\n") == new
    with pytest.raises(SffauditError, match="markers"):
        splice("no markers here\n", "x\n")


def test_command_line_publishes_and_refuses_bad_input(tmp_path, runs, capsys) -> None:
    runs.to_parquet(tmp_path / "runs.parquet")
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{BEGIN}\n{END}\n")
    assert main([str(tmp_path), "--readme", str(readme)]) == 0
    capsys.readouterr()
    assert extract(readme.read_text()) == readme_block(runs, ".")
    for name in ("table.md", "paired.md", "bench_meta.json", "survival_high.png"):
        assert (tmp_path / name).is_file(), name
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "runs.parquet").write_text("not parquet")
    assert main([str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "runs.parquet" in err[0]
    readme.write_text("no markers\n")
    before = (tmp_path / "table.md").stat().st_mtime_ns
    assert main([str(tmp_path), "--readme", str(readme)]) == 2
    assert "markers" in capsys.readouterr().err
    assert (tmp_path / "table.md").stat().st_mtime_ns == before  # refused before writing
