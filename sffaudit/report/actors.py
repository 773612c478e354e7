"""The drive's own vehicle ids in every report file.

Our simulator's actor ids are the drive's ids. An imported drive numbers its vehicles 0..N-1 in
order of first appearance and keeps the source tool's ids in the run metadata (the SUMO importer:
`RunMeta.scenario["sumo_ids"][j]` is the SUMO id of actor j). `vehicle_id` is the one lookup
every table, picture, trace and parquet file of the report goes through.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from sffaudit.log import ActorKind, RunMeta

# Where an importer keeps the drive's own ids (index = our actor id).
_SOURCE_ID_KEYS = ("sumo_ids",)
# Verdict texts of `sffaudit.audit.blame` name actors as "#<id>".
_HASH_ID = re.compile(r"#(\d+)\b")


def source_ids(meta: RunMeta) -> Sequence[str] | None:
    """The drive's own vehicle ids by our actor id, or None when our ids are the drive's ids."""
    scenario = meta.scenario or {}
    for key in _SOURCE_ID_KEYS:
        ids = scenario.get(key)
        if isinstance(ids, (list, tuple)) and ids:
            return [str(i) for i in ids]
    return None


def vehicle_id(meta: RunMeta, actor_id: Any) -> str:
    """The drive's own id of actor `actor_id` (SUMO id for an imported drive, else the number);
    '' for "no actor" (negative, None or NaN)."""
    if actor_id is None:
        return ""
    try:
        a = int(actor_id)
    except (TypeError, ValueError):
        return str(actor_id)
    if a < 0:
        return ""
    ids = source_ids(meta)
    if ids is not None and a < len(ids):
        return ids[a]
    return str(a)


def vehicle_ids(meta: RunMeta, actor_ids: np.ndarray) -> np.ndarray:
    """(K,) object array of `vehicle_id` for each id in `actor_ids` (None for "no actor")."""
    out = np.full(len(actor_ids), None, dtype=object)
    for k, a in enumerate(np.asarray(actor_ids).tolist()):
        name = vehicle_id(meta, a)
        out[k] = name or None
    return out


def relabel(text: str, meta: RunMeta) -> str:
    """`text` with every "#<actor id>" written as "#<drive's id>" (unchanged when our ids are
    the drive's ids)."""
    if source_ids(meta) is None:
        return text
    return _HASH_ID.sub(lambda m: "#" + vehicle_id(meta, int(m.group(1))), text)


def kind_name(states: Any, actor_id: int) -> str:
    """The actor's kind from the log ('car', 'truck', ...; 'actor' when unknown)."""
    col = states.column(int(actor_id))
    if col < 0:
        return "actor"
    kinds = states.kind[states.valid[:, col], col]
    kind = int(kinds[0]) if kinds.size else -1
    return ActorKind(kind).name.lower() if kind in ActorKind._value2member_map_ else "actor"


def actor_name(meta: RunMeta, states: Any, actor_id: int) -> str:
    """'car #12' or, for an imported drive, 'car #flow_3.7' (kind and the drive's own id)."""
    return f"{kind_name(states, actor_id)} #{vehicle_id(meta, actor_id)}"


def with_vehicle_ids(values: Any, meta: RunMeta) -> Any:
    """A moment's `numbers` or `decision` mapping with every actor field (`*_actor`) as the
    drive's own id ('n/a' for none); anything else unchanged."""
    if not isinstance(values, dict):
        return values
    return {
        k: (vehicle_id(meta, v) or "n/a") if str(k).endswith("_actor") else v
        for k, v in values.items()
    }
