"""`bench table --town`: every unit runs the named preset, and the town is part of the run key
(a stored run of another town is not reused)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from sffaudit.bench.table import make_units
from sffaudit.bench.units import _load_done
from sffaudit.errors import ConfigError


def test_units_carry_the_town(tmp_path: Path) -> None:
    units = make_units(2, 50, ["none", "autopilot"], ["no"], tmp_path, town="classic")
    assert {u.town for u in units} == {"classic"} and all(u.key["town"] == "classic" for u in units)
    assert {u.town for u in make_units(1, 50, ["none"], ["no"], tmp_path)} == {"calibrated"}
    with pytest.raises(ConfigError, match="unknown town"):
        make_units(1, 50, ["none"], ["no"], tmp_path, town="town10")


def test_a_stored_run_of_another_town_is_redone(tmp_path: Path) -> None:
    unit = make_units(1, 50, ["none"], ["no"], tmp_path, town="classic")[0]
    unit.log_path.write_bytes(b"")
    unit.summary_path.write_text(json.dumps(unit.key))
    assert _load_done(unit) == unit.key
    assert _load_done(replace(unit, town="calibrated")) is None
