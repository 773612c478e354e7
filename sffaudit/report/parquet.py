"""`audit.parquet` and `pairs.parquet` as a reviewer's tools expect them: nulls for "not
applicable" and the unit of every column in the schema.

- an actor column (`*_actor`) holding -1 ("no actor") becomes a nullable Int64 with <NA>;
- +-inf in a float column ("no TTC", "no pair", so no margin) becomes null;
- for an imported drive (its own vehicle ids in the run metadata, `actors.source_ids`), every
  actor column gets a string column beside it with the drive's id: `a_id` -> `a_vehicle`,
  `ttc_actor` -> `ttc_vehicle` (the integer columns stay: they index the log's states);
- every column's unit is in its field metadata (`unit`), from the name's suffix (`_m`, `_s`,
  `_mps`, `_mps2`, `_mps3`, `_rad`) or the table below; the table's metadata (`sffaudit`) says
  what a null means.

The in-memory `AuditResult` tables keep their sentinels (-1, inf): the kernels and the report
read them; only the files change.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sffaudit import atomic
from sffaudit.log import RunMeta
from sffaudit.report.actors import source_ids, vehicle_ids

SUFFIX_UNITS = (
    ("_mps3", "m/s^3"),
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_rad", "rad"),
    ("_m", "m"),
    ("_s", "s"),
)
NAMED_UNITS = {
    "step": "step",
    "ego_x": "m",
    "ego_y": "m",
    "ego_yaw": "rad",
    "rho": "m^2 s",
    "rho_next": "m^2 s",
    "rho_rise": "m^2 s",
    "ego_max_rho": "m^2 s",
    "any_max_rho": "m^2 s",
    "margin_a": "m^2",
    "margin_b": "m^2",
    "ego_min_margin": "m^2",
    # the force is -d rho / d state: m^2 s per unit of the state component
    "ego_force_px": "m s",
    "ego_force_py": "m s",
    "grad_a_px": "m s",
    "grad_a_py": "m s",
    "grad_a_yaw": "m^2 s/rad",
    "grad_a_v": "m s^2",
    "grad_b_px": "m s",
    "grad_b_py": "m s",
    "grad_b_yaw": "m^2 s/rad",
    "grad_b_v": "m s^2",
}
NULL_MEANING = (
    "null: not applicable (an *_actor column: no actor; a time to collision: none within the "
    "horizon; a margin: no pair with positive potential)"
)


VEHICLE_MEANING = (
    "*_vehicle: the drive's own vehicle id (the SUMO id of an imported drive) of the actor "
    "column before it"
)


def unit_of(column: str) -> str:
    """The unit of a column ('' for counts, flags, ids and text)."""
    if column in NAMED_UNITS:
        return NAMED_UNITS[column]
    for suffix, unit in SUFFIX_UNITS:
        if column.endswith(suffix):
            return unit
    return ""


def reviewer_frame(df: pd.DataFrame) -> pd.DataFrame:
    """`df` with -1 actors and +-inf floats as nulls: a shallow copy (the replaced columns are
    new, the others share `df`'s memory; a table of 400k pair-steps is not held twice)."""
    out = df.copy(deep=False)
    for name in out.columns:
        col = out[name]
        if name.endswith("_actor") and pd.api.types.is_integer_dtype(col):
            out[name] = col.astype("Int64").mask(col < 0)
        elif pd.api.types.is_float_dtype(col):
            values = col.to_numpy(dtype=np.float64)
            if np.isinf(values).any():
                out[name] = np.where(np.isinf(values), np.nan, values)
    return out


def vehicle_column(column: str) -> str | None:
    """The name of the drive's-id column beside an actor column ('a_id' -> 'a_vehicle',
    'ttc_actor' -> 'ttc_vehicle'); None for other columns."""
    for suffix in ("_id", "_actor"):
        if column.endswith(suffix) and column != suffix:
            return column[: -len(suffix)] + "_vehicle"
    return None


def with_vehicle_columns(df: pd.DataFrame, meta: RunMeta | None) -> pd.DataFrame:
    """`df` with a `*_vehicle` string column after each actor column when the log carries the
    drive's own vehicle ids; `df` itself otherwise."""
    if meta is None or source_ids(meta) is None:
        return df
    out = df.copy(deep=False)
    for name in list(df.columns):
        target = vehicle_column(name)
        if target and pd.api.types.is_integer_dtype(df[name]) and target not in df.columns:
            names = vehicle_ids(meta, df[name].to_numpy())
            out.insert(out.columns.get_loc(name) + 1, target, pd.array(names, dtype="string"))
    return out


def write_parquet(df: pd.DataFrame, target: Path, meta: RunMeta | None = None) -> Path:
    """Write `reviewer_frame(df)` atomically with per-column units (and, given the log's
    `meta`, the drive's own vehicle ids beside the actor columns)."""
    table = pa.Table.from_pandas(
        reviewer_frame(with_vehicle_columns(df, meta)), preserve_index=False
    )
    fields = [
        f.with_metadata({"unit": unit_of(f.name)}) if unit_of(f.name) else f for f in table.schema
    ]
    schema_meta = dict(table.schema.metadata or {})
    schema_meta[b"sffaudit"] = json.dumps(
        {"nulls": NULL_MEANING, "vehicles": VEHICLE_MEANING}
    ).encode()
    table = table.cast(pa.schema(fields, metadata=schema_meta))
    return atomic.write_with(target, lambda tmp: pq.write_table(table, tmp))
