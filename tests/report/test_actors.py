"""The drive's own vehicle ids: one lookup for tables, verdict texts and parquet columns."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from sffaudit.report.actors import relabel, vehicle_id, vehicle_ids
from sffaudit.report.parquet import write_parquet


def _sumo_meta(result, ids=("flow_a.0", "ped.7", "bus 3")):
    return dataclasses.replace(result.log.meta, scenario={"sumo_ids": list(ids)})


def test_our_ids_are_the_drive_ids_for_our_own_logs(result):
    meta = result.log.meta
    assert (
        vehicle_id(meta, 3) == "3" and vehicle_id(meta, -1) == "" and vehicle_id(meta, None) == ""
    )
    assert relabel("#3 at fault", meta) == "#3 at fault"


def test_an_imported_drive_is_named_by_its_own_ids(result):
    meta = _sumo_meta(result)
    assert [vehicle_id(meta, a) for a in (0, 1, 2)] == ["flow_a.0", "ped.7", "bus 3"]
    assert list(vehicle_ids(meta, np.array([2, -1, 0, 5]))) == ["bus 3", None, "flow_a.0", "5"]
    assert (
        relabel("#1 at fault; #0 kept it; #12", meta) == "#ped.7 at fault; #flow_a.0 kept it; #12"
    )


def test_parquet_has_the_drive_ids_beside_the_actor_columns(result, tmp_path):
    meta = _sumo_meta(result)
    df = pd.DataFrame(
        {"step": [1, 2, 3], "a_id": [0, 1, 2], "ttc_actor": [2, -1, 0], "rho": [1.0, 2.0, 3.0]}
    )
    write_parquet(df, tmp_path / "p.parquet", meta)
    back = pd.read_parquet(tmp_path / "p.parquet")
    assert list(back.columns) == ["step", "a_id", "a_vehicle", "ttc_actor", "ttc_vehicle", "rho"]
    assert back["a_vehicle"].tolist() == ["flow_a.0", "ped.7", "bus 3"]
    assert back["ttc_vehicle"].tolist()[0] == "bus 3" and pd.isna(back["ttc_vehicle"][1])
    assert b"vehicles" in pq.read_schema(tmp_path / "p.parquet").metadata[b"sffaudit"]
    write_parquet(df, tmp_path / "q.parquet", result.log.meta)  # our own log: no extra columns
    assert list(pd.read_parquet(tmp_path / "q.parquet").columns) == list(df.columns)
