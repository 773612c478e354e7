"""Benchmarks: the paper's table over policies x aggression x seeds, and speed."""
