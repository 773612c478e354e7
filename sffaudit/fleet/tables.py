"""The fleet tables: `fleet.parquet` (one row per log), `triggers.parquet`, `collisions.parquet`
and `moments.parquet` (every triggering condition, collision and explained moment across the
fleet), built from the units' records and written atomically.

Rates (`rates`) answer the SOTIF question, how often the system meets a hazardous situation:
count per hour and per 1,000 km of exposure (`fleet.rows`), with the exposure basis named.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from sffaudit.atomic import write_with

TABLES = ("fleet", "triggers", "collisions", "moments")

# Columns of the event tables when the fleet has none (so the files always have a schema).
EMPTY_COLUMNS: dict[str, tuple[str, ...]] = {
    "fleet": ("log", "file", "source", "policy", "level", "steps", "exposure_km", "exposure_h"),
    "triggers": ("log", "step", "t_s", "kind", "actor", "other", "x_m", "y_m", "rho_m2s"),
    "collisions": ("log", "step", "t_s", "a_id", "b_id", "at_fault", "rho_max_m2s", "verdict"),
    "moments": ("log", "step", "t_s", "why", "detail", "rho_m2s"),
}


def build(records: Iterable[dict[str, Any]]) -> dict[str, pd.DataFrame]:
    """The four tables from the units' records (status "ok" only), in the records' order."""
    rows: dict[str, list[dict[str, Any]]] = {name: [] for name in TABLES}
    for rec in records:
        if rec.get("status") != "ok":
            continue
        unit = rec["rows"]
        rows["fleet"].append(unit["fleet"])
        for name in TABLES[1:]:
            rows[name].extend(unit[name])
    out = {}
    for name in TABLES:
        frame = pd.DataFrame(rows[name])
        if frame.empty:
            frame = pd.DataFrame({c: pd.Series(dtype="object") for c in EMPTY_COLUMNS[name]})
        out[name] = frame.reset_index(drop=True)
    return out


def write(tables: dict[str, pd.DataFrame], out: Path) -> dict[str, Path]:
    """Write each table to `out/<name>.parquet` atomically; returns name -> path."""
    paths = {}
    for name, frame in tables.items():
        path = out / f"{name}.parquet"
        write_with(path, lambda tmp, frame=frame: frame.to_parquet(tmp, index=False))
        paths[name] = path
    return paths


def exposure(fleet: pd.DataFrame) -> dict[str, float | str]:
    """Total exposure of the fleet: km, hours and the bases it sums."""
    if fleet.empty:
        return {"km": 0.0, "h": 0.0, "basis": "none"}
    bases = sorted(set(fleet["exposure_basis"].dropna().astype(str)))
    return {
        "km": float(fleet["exposure_km"].sum()),
        "h": float(fleet["exposure_h"].sum()),
        "basis": " + ".join(bases) or "none",
    }


def rates(tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """One row per triggering condition (and for collisions, at-fault collisions): count,
    logs it occurs in, per hour and per 1,000 km of the fleet's exposure (NaN without
    exposure)."""
    exp = exposure(tables["fleet"])
    hours, km = float(exp["h"]), float(exp["km"])
    trig = tables["triggers"]
    coll = tables["collisions"]
    counts: list[tuple[str, int, int]] = []
    if not trig.empty:
        for kind, group in trig.groupby("kind", sort=True):
            counts.append((f"trigger: {kind}", len(group), group["log"].nunique()))
    n_coll = len(coll)
    counts.append(("collision", n_coll, coll["log"].nunique() if n_coll else 0))
    if n_coll and "at_fault" in coll:
        fault = coll[coll["at_fault"].astype(str) != ""]
        counts.append(("collision with a party at fault", len(fault), fault["log"].nunique()))
    frame = pd.DataFrame(counts, columns=["condition", "count", "logs"])
    frame["per_hour"] = frame["count"] / hours if hours > 0 else float("nan")
    frame["per_1000_km"] = frame["count"] / km * 1000.0 if km > 0 else float("nan")
    return frame


def worst_moments(tables: dict[str, pd.DataFrame], top: int = 20) -> pd.DataFrame:
    """The fleet's worst moments, ranked: collisions first (largest pair potential before the
    contact first), then explained moments by the ego's potential; at most `top` rows with
    log, step, t_s, what and rho_m2s."""
    coll = tables["collisions"]
    mom = tables["moments"]
    parts = []
    if not coll.empty:
        parts.append(
            pd.DataFrame(
                {
                    "rank_class": 0,
                    "log": coll["log"],
                    "step": coll["step"],
                    "t_s": coll["t_s"],
                    "what": "collision #"
                    + coll["a_id"].astype(str)
                    + " / #"
                    + coll["b_id"].astype(str)
                    + ": "
                    + coll["verdict"].astype(str),
                    "rho_m2s": coll["rho_max_m2s"],
                }
            )
        )
    if not mom.empty:
        parts.append(
            pd.DataFrame(
                {
                    "rank_class": 1,
                    "log": mom["log"],
                    "step": mom["step"],
                    "t_s": mom["t_s"],
                    "what": mom["why"].astype(str) + ": " + mom["detail"].astype(str),
                    "rho_m2s": mom["rho_m2s"],
                }
            )
        )
    if not parts:
        return pd.DataFrame(columns=["log", "step", "t_s", "what", "rho_m2s"])
    ranked = pd.concat(parts, ignore_index=True).sort_values(
        ["rank_class", "rho_m2s", "log", "step"], ascending=[True, False, True, True]
    )
    return ranked.drop(columns="rank_class").head(top).reset_index(drop=True)
