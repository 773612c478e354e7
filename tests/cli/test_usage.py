"""Usage errors and missing extras: exit code 2 and exactly ONE line on stderr, no traceback.

Run in-process through `sffaudit.cli.main` (the console script's entry point), which is what the
`sffaudit` command calls; one subprocess test checks the real command the same way.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from sffaudit.cli import main

BAD_USAGES = {
    "unknown option": (["record", "--bogus"], "No such option: --bogus"),
    "unknown top-level option": (["--bogus"], "No such option: --bogus"),
    "missing argument": (["audit"], "Missing argument"),
    "not an integer": (["record", "--steps", "abc"], "'--steps'"),
    "unknown command": (["frobnicate"], "No such command 'frobnicate'"),
    "unknown policy": (["record", "--policy", "yolo"], "'yolo' is not one of"),
    "unknown aggression": (["record", "--aggression", "extreme"], "'extreme' is not one of"),
    "unknown format": (["info", "--format", "xml", "x.mcap"], "'xml' is not one of"),
    "unknown backend": (["bench", "table", "--backend", "nowhere"], "'nowhere' is not one of"),
    "unknown claimed sets": (["audit", "x.mcap", "--claimed-sets", "guess"], "'guess'"),
    "extra argument": (["record", "surplus"], "unexpected extra argument"),
    "missing option": (["import", "sumo"], "Missing option '--fcd'"),
}


def run_main(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of `sffaudit ARGS` run in this process."""
    with pytest.raises(SystemExit) as exited:
        main(args)
    out, err = capsys.readouterr()
    code = exited.value.code
    return (code if isinstance(code, int) else 1), out, err


@pytest.mark.parametrize("name", sorted(BAD_USAGES))
def test_bad_usage_is_one_line_and_exit_2(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    args, fragment = BAD_USAGES[name]
    code, out, err = run_main(args, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("sffaudit: error: ") and fragment in lines[0], lines[0]
    assert "--help)" in lines[0]  # says where to read the usage
    assert "Traceback" not in err and out == ""


@pytest.mark.parametrize("args", [[], ["bench"], ["import"]])
def test_a_group_alone_prints_its_help_and_exits_2(
    args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run_main(args, capsys)
    assert code == 2
    assert "Usage: sffaudit" in out and "Commands" in out
    assert err == ""


def test_help_exits_0_and_lists_the_choices(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "200")
    main(["record", "--help"])  # exit code 0: main returns without SystemExit
    out = capsys.readouterr().out
    assert "none|autopilot|rss|sff" in out
    assert "no|low|intermediate|high" in out
    assert "procedure|predictor" in out


def test_missing_extra_names_the_extra(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    code, out, err = run_main(["bench", "table", "--backend", "ray", "--iterations", "1"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "pip install 'sffaudit[ray]'" in lines[0], err
    assert out == ""


def test_the_real_command_gives_one_line_and_exit_2() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "sffaudit.cli", "record", "--bogus"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("sffaudit: error: No such option: --bogus")
    assert lines[0].endswith("(see sffaudit record --help)")
    assert r.stdout == ""
