"""Viewers' formats: the Foxglove scene channel helpers (and the rerun .rrd export)."""
