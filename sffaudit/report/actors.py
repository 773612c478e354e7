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


def vehicle_ids(meta: RunMeta, actor_ids: Any) -> np.ndarray:
    """(K,) object array: the drive's own id (str) of each of `actor_ids` (K,) — the SUMO id for
    an imported drive, else the number — and None for "no actor" (a negative id)."""
    a = np.asarray(actor_ids, dtype=np.int64).reshape(-1)
    out = np.full(a.shape, None, dtype=object)
    known = a >= 0
    ids = source_ids(meta)
    if ids is not None:
        table = np.asarray(ids, dtype=object)
        named = known & (a < table.size)
        out[named] = table[a[named]]
        known &= ~named
    out[known] = a[known].astype(str)
    return out


def vehicle_id(meta: RunMeta, actor_id: Any) -> str:
    """`vehicle_ids` of one id; '' for "no actor" (negative, None or NaN)."""
    if actor_id is None or (isinstance(actor_id, float) and not np.isfinite(actor_id)):
        return ""
    try:
        a = int(actor_id)
    except (TypeError, ValueError):
        return str(actor_id)
    return vehicle_ids(meta, [a])[0] or ""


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
