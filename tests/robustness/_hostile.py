"""Generators of the hostile corpus: logs of our own schema with crafted metadata, indices,
times, events and sizes (issue 18). Each log is built from protobuf messages with the plain
mcap writer, so any field can lie; `parts()` gives a small valid log's pieces to change."""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zstandard
from mcap.writer import CompressionType, Writer

from sffaudit.log.proto import sffaudit_pb2 as pb
from sffaudit.log.writer import file_descriptor_set

from ._support import DT_S, road_map, run_meta

TOPICS = {
    "/sim/state": pb.ActorStates,
    "/sim/lights": pb.TrafficLights,
    "/ego/decision": pb.Decision,
    "/sim/events": pb.Event,
}


@dataclass
class LogParts:
    """The pieces of one log; change any, then `build()`. `run_end` None: no run_end record."""

    meta: dict[str, Any]
    town: dict[str, Any]
    states: list[Any] = field(default_factory=list)
    lights: list[Any] = field(default_factory=list)
    decisions: list[Any] = field(default_factory=list)
    events: list[Any] = field(default_factory=list)
    run_end: Any = None
    meta_text: str | None = None  # raw JSON instead of `meta` (for NaN and the like)

    def build(self, compression: CompressionType = CompressionType.ZSTD) -> bytes:
        import io

        out = io.BytesIO()
        w = Writer(out, chunk_size=1 << 16, compression=compression)
        w.start(profile="", library="hostile")
        text = self.meta_text if self.meta_text is not None else json.dumps(self.meta)
        w.add_metadata("run", {"json": text})
        w.add_attachment(0, 0, "town.json", "application/json", json.dumps(self.town).encode())
        ids = {}
        for topic, cls in TOPICS.items():
            sid = w.register_schema(
                cls.DESCRIPTOR.full_name, "protobuf", file_descriptor_set(cls).SerializeToString()
            )
            ids[topic] = w.register_channel(topic, "protobuf", sid)
        lists = {"/sim/state": self.states, "/sim/lights": self.lights,
                 "/ego/decision": self.decisions, "/sim/events": self.events}
        for topic, msgs in lists.items():
            for m in msgs:
                t_ns = min(int(max(0, m.step) * DT_S * 1e9), 2**63)
                w.add_message(ids[topic], t_ns, m.SerializeToString(), t_ns)
        if self.run_end is not None:
            w.add_metadata("run_end", {"json": json.dumps(self.run_end)})
        w.finish()
        return out.getvalue()


def state_msg(step: int, ids: np.ndarray, x: np.ndarray, y: np.ndarray, lane: np.ndarray,
              yaw: np.ndarray | None = None) -> Any:
    """One `/sim/state` message: cars 4.5 x 1.9 m at 10 m/s, kind 0, actor 0 the ego."""
    n = ids.shape[0]
    return pb.ActorStates(
        step=step, t_s=step * DT_S, n=n, id=ids.tolist(), kind=[0] * n, x=x.tolist(),
        y=y.tolist(), yaw=(np.zeros(n) if yaw is None else yaw).tolist(), speed=[10.0] * n,
        accel=[0.0] * n, steer=[0.0] * n, length=[4.5] * n, width=[1.9] * n,
        lane=lane.tolist(), flags=[1 if i == 0 else 0 for i in ids.tolist()],
    )


def parts(n_steps: int = 20, n_actors: int = 4) -> LogParts:
    """A small valid log: `n_actors` cars on lane 0, one light, a decision per step."""
    meta = run_meta(n_steps).to_dict()
    ids = np.arange(n_actors)
    p = LogParts(meta=meta, town=road_map().to_json_dict(),
                 run_end={"steps_written": n_steps, "interrupted": False, "reason": ""})
    for k in range(n_steps):
        p.states.append(state_msg(k, ids, 10.0 + 12.0 * ids + 0.5 * k, np.zeros(n_actors),
                                  np.zeros(n_actors, dtype=int)))
        p.lights.append(pb.TrafficLights(step=k, t_s=k * DT_S, n=1, ids=[0], states=[2]))
        p.decisions.append(pb.Decision(
            step=k, t_s=k * DT_S, policy="autopilot", force=[0.0] * 4, margin=1.0,
            rationale="keep lane", terms={"gap_m": 12.0}))
    return p


# ============================================================================ the classes
def crafted_metadata() -> dict[str, bytes]:
    """Logs whose run metadata or run_end lies about a type or a range (finding 10, 18)."""
    out: dict[str, bytes] = {}
    meta_changes: dict[str, Any] = {
        "dt_zero": {"dt_s": 0}, "dt_string": {"dt_s": "0.05"}, "dt_negative": {"dt_s": -0.05},
        "dt_null": {"dt_s": None}, "ego_string": {"ego_id": "0"}, "ego_float": {"ego_id": 0.5},
        "scenario_list": {"scenario": [1, 2]}, "seed_null": {"seed": None},
        "policy_null": {"policy": None}, "specs_list": {"vehicle_specs": [1]},
        "steps_planned_negative": {"steps_planned": -5}, "source_int": {"source": 3},
        "ego_absent": {"ego_id": 99}, "dt_1e308": {"dt_s": 1e308},
    }
    for name, change in meta_changes.items():
        p = parts()
        p.meta.update(change)
        out[f"meta_{name}.mcap"] = p.build()
    for name, drop in (("no_wheelbase", "wheelbase_m"), ("no_width", "width_m")):
        p = parts()
        del p.meta["vehicle_specs"]["0"][drop]
        out[f"spec_{name}.mcap"] = p.build()
    for name, value in (("negative_length", -4.5), ("string_brake", "8"), ("nan_like", 1e400),
                        ("zero_brake", 0.0)):
        p = parts()
        p.meta["vehicle_specs"]["0"]["length_m" if "length" in name else "max_brake_mps2"] = value
        out[f"spec_{name}.mcap"] = p.build()
    p = parts()
    del p.meta["ego_id"]
    out["meta_missing_ego.mcap"] = p.build()
    p = parts()
    p.meta_text = json.dumps(p.meta).replace('"dt_s": 0.05', '"dt_s": NaN')
    out["meta_nan_dt.mcap"] = p.build()
    for name, end in (("list", [1]), ("interrupted_no", {"interrupted": "no"}),
                      ("steps_negative", {"steps_written": -1, "interrupted": False})):
        p = parts()
        p.run_end = end
        out[f"run_end_{name}.mcap"] = p.build()
    return out


def crafted_tables() -> dict[str, bytes]:
    """Logs whose tables hold indices outside their tables, non-monotone or non-finite time,
    negative speeds, or events naming steps and actors that do not exist (findings 10, 18)."""
    out: dict[str, bytes] = {}

    def one(name: str, change: Any) -> None:
        p = parts()
        change(p)
        out[f"{name}.mcap"] = p.build()

    def set_state(field_name: str, value: Any, step: int = 3, row: int = 1) -> Any:
        def change(p: LogParts) -> None:
            getattr(p.states[step], field_name)[row] = value
        return change

    one("lane_99999", set_state("lane", 99999))
    one("lane_minus5", set_state("lane", -5))
    one("kind_minus5", set_state("kind", -5))
    one("kind_99", set_state("kind", 99))
    one("speed_negative", set_state("speed", -3.0))
    one("width_zero", set_state("width", 0.0))
    one("x_1e39", set_state("x", 1e39))  # finite, but beyond float32 (viewers cast to it)
    one("length_1e6", set_state("length", 1e6))
    one("speed_1e9", set_state("speed", 1e9))

    def t_equal(p: LogParts) -> None:
        for m in p.states:
            m.t_s = 1.0
    one("t_all_equal", t_equal)

    def t_nan(p: LogParts) -> None:
        p.states[4].t_s = float("nan")
    one("t_nan", t_nan)

    def t_back(p: LogParts) -> None:
        p.states[5].t_s = 0.0
    one("t_backwards", t_back)

    def event(**fields: Any) -> Any:
        def change(p: LogParts) -> None:
            base = {"step": 5, "t_s": 0.25, "kind": "collision", "actor": 0, "other": 1}
            p.events.append(pb.Event(**{**base, **fields}))
        return change

    one("event_step_1e12", event(step=10**12))
    one("event_unknown_actor", event(other=777))
    one("event_unknown_ego", event(actor=555))
    one("event_collision_no_actor", event(actor=-1))
    one("event_kind_bogus", event(kind="teleport"))
    one("event_nan_x", event(x=float("nan")))
    one("event_self_collision", event(actor=1, other=1))

    def light(**fields: Any) -> Any:
        def change(p: LogParts) -> None:
            for key, value in fields.items():
                getattr(p.lights[2], key)[0] = value
        return change

    one("light_id_99999", light(ids=99999))
    one("light_state_9", light(states=9))

    def decision_step(p: LogParts) -> None:
        p.decisions[3].step = 10**9
    one("decision_step_1e9", decision_step)

    def decision_nan(p: LogParts) -> None:
        p.decisions[3].accel_mps2 = float("nan")
    one("decision_nan_accel", decision_nan)
    return out


def bombs() -> dict[str, bytes]:
    """Small logs that would explode the reader (findings 14, 15, 16): many signal ids, a huge
    sparse state table, many term keys, a chunk of zeros, many actors in one step."""
    out: dict[str, bytes] = {}
    p = parts(n_steps=4)
    p.lights = [pb.TrafficLights(step=k, t_s=k * DT_S, n=15_000,
                                 ids=list(range(k * 15_000, (k + 1) * 15_000)),
                                 states=[1] * 15_000) for k in range(4)]
    out["bomb_60k_signals.mcap"] = p.build()

    p = parts(n_steps=1)
    p.states = [state_msg(k, np.array([k]), np.array([10.0]), np.array([0.0]), np.array([0]))
                for k in range(14_000)]
    p.decisions, p.lights = [], []
    out["bomb_sparse_cells.mcap"] = p.build()

    p = parts(n_steps=300)
    for k, d in enumerate(p.decisions):
        d.terms.clear()
        d.terms.update({f"k{k}_{j}": 1.0 for j in range(1000)})
    out["bomb_300k_term_keys.mcap"] = p.build()

    p = parts(n_steps=5, n_actors=1)
    p.states = [state_msg(k, np.arange(20_000), np.full(20_000, 50.0),
                          np.zeros(20_000), np.zeros(20_000, dtype=int)) for k in range(5)]
    out["bomb_20k_actors.mcap"] = p.build()

    out["bomb_zero_chunk.mcap"] = zero_chunk_log(40 << 20)
    return out


def zero_chunk_log(n_zero_bytes: int) -> bytes:
    """The valid small log with one extra zstd chunk of `n_zero_bytes` zeros before its data."""
    from ._support import chunk_record, insert_before_first_chunk, log_bytes

    records = zstandard.ZstdCompressor(level=3).compress(bytes(n_zero_bytes))
    return insert_before_first_chunk(log_bytes(), chunk_record(records, n_zero_bytes))


def off_map(n_steps: int = 40, n_actors: int = 51) -> bytes:
    """A valid log whose actors are all off the map (lane -1, 1 km away): finding 13."""
    p = parts(n_steps=n_steps, n_actors=n_actors)
    for m in p.states:
        m.lane[:] = [-1] * n_actors
        m.y[:] = [1000.0 + 6.0 * i for i in range(n_actors)]
    return p.build()


def stacked(n_steps: int = 300, n_actors: int = 51) -> bytes:
    """`n_actors` cars stacked on one spot for `n_steps` steps (valid, pathological)."""
    p = parts(n_steps=n_steps, n_actors=n_actors)
    for m in p.states:
        m.x[:] = [50.0] * n_actors
        m.speed[:] = [0.0] * n_actors
    return p.build()


def deep_copy(p: LogParts) -> LogParts:
    return copy.deepcopy(p)
