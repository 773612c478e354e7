"""The registry of names and thresholds every part shares: defined here once, imported everywhere.

Part of the data contract (a leaf: imports nothing), so the simulator, the policies, the audit,
the reports and the benchmark all agree on the spelling of a policy or a level and on where a
brake becomes "hard" without keeping copies that must be synchronised by hand.
"""

from __future__ import annotations

POLICIES: tuple[str, ...] = ("none", "autopilot", "rss", "sff")
"""Ego policy names, in the order tables and plots list them (the paper's Table 1 order):
`none` follows its route and ignores everyone, `autopilot` is the NPC driver with zero aggression,
`rss` the autopilot with an RSS restrictor, `sff` the Safety-Force-Field policy."""

LEVELS: tuple[str, ...] = ("no", "low", "intermediate", "high")
"""NPC aggression levels, mildest first (the paper's No / Low / Intermediate / High). A level's
index in this tuple is the integer the logs and the predictor's dataset use."""

LEVEL_TITLES: tuple[str, ...] = tuple(level.capitalize() for level in LEVELS)
"""The levels as the paper writes them ("No", "Low", "Intermediate", "High"), same order."""

TOWNS: tuple[str, ...] = ("calibrated", "classic")
"""Town presets of the bundled simulator (`simulator.presets`), the default first: `calibrated`,
the town whose danger matches the seed paper's; `classic`, the town of the earlier tables."""

HARD_BRAKE_MPS2: float = 4.05
"""[m/s^2] A hard brake: longitudinal acceleration below minus this (the audit's moments, the
`hard_brakes` metric, the `sudden_braking_ahead` trigger)."""

MOVING_MPS: float = 0.2
"""[m/s] An actor is moving above this speed and stopped at or below it (the SFF policy's creep
rule, the predictor's stopped mode)."""

__all__ = ["HARD_BRAKE_MPS2", "LEVELS", "LEVEL_TITLES", "MOVING_MPS", "POLICIES", "TOWNS"]
