"""Help texts keep their square brackets: rich markup would eat an unescaped `[ray]` (shown as
"pip install 'sffaudit'"), so every help text with brackets is escaped and renders literally."""

from __future__ import annotations

import re

import pytest
import typer

from sffaudit.cli import app, main


def _commands() -> list[tuple[list[str], object]]:
    """(argv prefix, click command) for every leaf command of the app."""
    out: list[tuple[list[str], object]] = []

    def walk(prefix: list[str], cmd: object) -> None:
        subs = getattr(cmd, "commands", None)
        if subs:
            for name, sub in subs.items():
                walk([*prefix, name], sub)
        else:
            out.append((prefix, cmd))

    walk([], typer.main.get_command(app))
    return out


def _help(argv: list[str], capfd: pytest.CaptureFixture[str]) -> str:
    try:
        main([*argv, "--help"])
    except SystemExit as exited:  # --help returns normally; a failure would exit non-zero
        assert exited.code in (0, None)
    return " ".join(capfd.readouterr().out.split())


def test_bench_table_help_names_the_ray_extra(
    capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "250")
    assert "pip install 'sffaudit[ray]'" in _help(["bench", "table"], capfd)


def test_every_bracket_in_a_help_text_is_shown(
    capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each option's help, with rich's escapes removed, appears verbatim in the rendered help."""
    monkeypatch.setenv("COLUMNS", "400")  # no wrapping inside the help panels
    checked = 0
    for argv, cmd in _commands():
        texts = [p.help for p in cmd.params if getattr(p, "help", None) and "[" in p.help]
        texts += [cmd.help] if cmd.help and "[" in cmd.help else []
        if not texts:
            continue
        shown = _help(argv, capfd)
        for text in texts:
            literal = " ".join(re.sub(r"\\\[", "[", text).split())
            assert literal in shown, f"sffaudit {' '.join(argv)} --help loses: {literal!r}"
            checked += 1
    assert checked >= 4  # record/audit --predictor, audit --out, bench table --backend
