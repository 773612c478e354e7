"""Import a SUMO drive (FCD + network [+ vTypes] [+ collisions]) into our MCAP log format.

`load_sumo` reads and checks every input (the FCD is scanned once, streamed) and returns a
`SumoDrive` whose `iter_steps()` streams converted `ActorStates` and events step by step;
`import_sumo` writes them with `RunWriter`. Our actor ids are assigned in order of first
appearance in the FCD; `RunMeta.scenario["sumo_ids"][j]` is the SUMO id of actor j. Bodies
follow the driven path (`sumo_body`); signal states come from the network's programs or SUMO's
tls-state output (`sumo_signals`); a vehicle whose front enters a junction lane while its link
shows red gets a `red_light` event.
"""

from __future__ import annotations

import hashlib
import os
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from sffaudit.atomic import exclusive
from sffaudit.errors import ConfigError, OutputExistsError
from sffaudit.importers.sumo_body import PathBodies
from sffaudit.importers.sumo_collisions import SumoCollision, read_collisions
from sffaudit.importers.sumo_events import collision_events, red_light_events
from sffaudit.importers.sumo_fcd import FcdIndex, FcdLimits, iter_fcd, scan_fcd
from sffaudit.importers.sumo_fcd import step_of as fcd_step_of
from sffaudit.importers.sumo_net import SumoNet, read_net
from sffaudit.importers.sumo_signals import TlsStates, read_tls_states
from sffaudit.importers.sumo_vtypes import VType, default_vtype, read_vtypes, sized_types
from sffaudit.importers.xmlstream import SumoInputError
from sffaudit.log.types import (
    SCHEMA_VERSION,
    ActorFlag,
    ActorStates,
    Event,
    EventKind,
    RunMeta,
    TrafficLights,
)
from sffaudit.log.writer import RunWriter

_VERSION_PACKAGES = ("sffaudit", "numpy", "eclipse-sumo")
STEER_MIN_SPEED_MPS = 0.5  # below this the yaw rate says little about the wheel angle


@dataclass(frozen=True)
class ImportSummary:
    """What an import wrote: counts, the step length [s], the duration [s] and the ego."""

    out_path: Path
    n_steps: int
    n_actors: int
    n_lanes: int
    dt_s: float
    duration_s: float
    ego_id: int
    n_collisions: int
    n_collisions_unmatched: int
    has_acceleration: bool
    unknown_types: tuple[str, ...] = ()
    n_red_light: int = 0


@dataclass(frozen=True)
class SumoStep:
    """One converted step: states of the vehicles present and the events at this step."""

    step: int
    t_s: float
    states: ActorStates
    events: tuple[Event, ...]


@dataclass(frozen=True)
class SumoDrive:
    """Checked inputs of one import, ready to stream. Actor tables are (N,) by our id."""

    fcd_path: Path
    net: SumoNet
    index: FcdIndex
    kind: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray
    wheelbase_m: np.ndarray
    max_steer_rad: np.ndarray
    ego_id: int
    collisions: dict[int, list[tuple[int, int, SumoCollision]]]
    n_collisions_unmatched: int
    vtypes: dict[str, VType]
    unknown_types: tuple[str, ...]
    scenario: dict[str, object] = field(default_factory=dict)
    tls: TlsStates | None = None
    tls_path: Path | None = None

    @property
    def n_actors(self) -> int:
        return int(self.kind.shape[0])

    @property
    def n_steps(self) -> int:
        return fcd_step_of(self.index.t_end_s, self.index, self.fcd_path) + 1

    def light_table(self) -> np.ndarray:
        """LightState (T, G) int8 of every signal group at every step of the time grid: from
        the tls-state output when given, else from the network's static programs."""
        t_s = self.index.t0_s + self.index.dt_s * np.arange(self.n_steps)
        where = (
            f"tls-state file {self.tls_path}"
            if self.tls is not None
            else (f"network file {self.net.road_map.name}")
        )
        return self.net.signals.lights(t_s, self.net.programs, self.tls, where)

    def vehicle_specs(self) -> dict[str, dict[str, object]]:
        """One spec per ActorKind value: the vType most actors of that kind use."""
        by_kind: dict[int, Counter[str]] = defaultdict(Counter)
        for j, t in enumerate(self.index.types):
            by_kind[int(self.kind[j])][t] += 1
        specs: dict[str, dict[str, object]] = {}
        for kind, counts in sorted(by_kind.items()):
            type_id = counts.most_common(1)[0][0]
            vt = self.vtypes.get(type_id, default_vtype(type_id))
            specs[str(kind)] = vt.spec().to_dict()
        return specs

    def meta(
        self,
        package_versions: dict[str, str] | None = None,
        git_commit: str = "unknown",
    ) -> RunMeta:
        return RunMeta(
            schema_version=SCHEMA_VERSION,
            source="sumo",
            seed=0,
            dt_s=self.index.dt_s,
            steps_planned=self.n_steps,
            policy="sumo" if self.ego_id >= 0 else "none",
            policy_params={},
            scenario=self.scenario,
            ego_id=self.ego_id,
            vehicle_specs=self.vehicle_specs(),
            package_versions=package_versions or _package_versions(),
            git_commit=git_commit,
        )

    def iter_steps(
        self, limits: FcdLimits | None = None, lights: np.ndarray | None = None
    ) -> Iterator[SumoStep]:
        """Stream the FCD again and convert each timestep (vectorised over its vehicles).
        `lights` (T, G) from `light_table` adds the red-light events."""
        n = self.n_actors
        dt = self.index.dt_s
        prev_step = np.full(n, -2, np.int64)
        prev_speed = np.zeros(n)
        prev_yaw = np.zeros(n)
        prev_lane = np.full(n, -1, np.int32)
        bodies = PathBodies(self.length_m, dt)
        lane_index = self.net.lane_index
        lane_cache: dict[str, int] = {}
        for raw in iter_fcd(self.fcd_path, self.index, limits):
            j = raw.ids
            speed = raw.speed_mps
            x, y, yaw, body_m = bodies.place(
                raw.step, j, raw.x_front_m, raw.y_front_m, raw.angle_deg, speed, self.length_m[j]
            )
            continuing = prev_step[j] == raw.step - 1
            accel = np.where(
                np.isnan(raw.accel_mps2),
                np.where(continuing, (speed - prev_speed[j]) / dt, 0.0),
                raw.accel_mps2,
            )
            yaw_rate = np.where(continuing, _wrap(yaw - prev_yaw[j]) / dt, 0.0)
            steer = np.arctan(
                self.wheelbase_m[j] * yaw_rate / np.maximum(speed, STEER_MIN_SPEED_MPS)
            )
            steer = np.where(
                speed < 0.1, 0.0, np.clip(steer, -self.max_steer_rad[j], self.max_steer_rad[j])
            )
            lanes = np.array(
                [_lookup(lane_cache, lane_index, s) for s in raw.lanes], dtype=np.int32
            )
            flags = np.where(j == self.ego_id, np.uint32(ActorFlag.EGO), np.uint32(0))
            finite = np.isfinite(x) & np.isfinite(y) & np.isfinite(speed) & np.isfinite(accel)
            if not np.all(finite):
                bad = self.index.sumo_ids[int(j[np.flatnonzero(~finite)[0]])]
                raise SumoInputError(
                    f"FCD file {self.fcd_path} gives vehicle {bad!r} at time="
                    f"{raw.t_s + self.index.t0_s:g} values whose conversion overflows; the "
                    "file is damaged."
                )
            states = ActorStates.from_arrays(
                id=j,
                kind=self.kind[j],
                x=x,
                y=y,
                yaw=yaw,
                speed=speed,
                accel=accel,
                steer=steer,
                length=body_m,
                width=self.width_m[j],
                lane=lanes,
                flags=flags,
            )
            reds = red_light_events(raw, lanes, prev_lane[j], continuing, lights, self.net)
            prev_step[j] = raw.step
            prev_speed[j] = speed
            prev_yaw[j] = yaw
            prev_lane[j] = lanes
            events = reds + collision_events(
                raw.step, raw.t_s, states, self.collisions.get(raw.step, ())
            )
            yield SumoStep(raw.step, raw.t_s, states, events)


def _lookup(cache: dict[str, int], lane_index: dict[str, int], sumo_lane: str) -> int:
    hit = cache.get(sumo_lane)
    if hit is None:
        hit = cache[sumo_lane] = lane_index.get(sumo_lane, -1)
    return hit


def _wrap(angle_rad: np.ndarray) -> np.ndarray:
    return (angle_rad + np.pi) % (2 * np.pi) - np.pi


def _package_versions() -> dict[str, str]:
    out = {}
    for name in _VERSION_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_sumo(
    fcd_path: str | Path,
    net_path: str | Path,
    *,
    collisions_path: str | Path | None = None,
    types_path: str | Path | None = None,
    ego_id: str | None = None,
    dt_s: float | None = None,
    limits: FcdLimits | None = None,
    tls_path: str | Path | None = None,
    default_size_m: tuple[float, float] | None = None,
) -> SumoDrive:
    """Read and check every input; the FCD is only scanned here. Raises `SumoInputError`
    (bad or unsafe file; vehicle types without sizes unless `default_size_m` = (length,
    width) [m] is given) or `ConfigError` (an `ego_id` that is not in the FCD)."""
    fcd_path, net_path = Path(fcd_path), Path(net_path)
    limits = limits or FcdLimits()
    vtypes = read_vtypes(types_path, limits.xml) if types_path is not None else {}
    net = read_net(net_path, limits.xml)
    tls = read_tls_states(tls_path, limits.xml) if tls_path is not None else None
    index = scan_fcd(fcd_path, dt_s, limits)
    resolved = [vtypes.get(t) for t in index.types]
    unknown = tuple(sorted({t for t, v in zip(index.types, resolved, strict=True) if v is None}))
    table = sized_types(index.types, resolved, unknown, default_size_m, fcd_path, types_path)
    kind = np.array([int(v.kind) for v in table], dtype=np.int8)
    length_m = np.array([v.length_m for v in table], dtype=np.float64)
    spec_steer = np.array([v.spec().max_steer_rad for v in table], dtype=np.float64)

    our_ego = -1
    if ego_id is not None:
        try:
            our_ego = index.sumo_ids.index(ego_id)
        except ValueError:
            raise ConfigError(
                f"--ego {ego_id!r} is not a vehicle of FCD file {fcd_path}; give a SUMO "
                "vehicle id that appears in it."
            ) from None

    id_of = {sid: j for j, sid in enumerate(index.sumo_ids)}
    collisions: dict[int, list[tuple[int, int, SumoCollision]]] = defaultdict(list)
    unmatched = 0
    if collisions_path is not None:
        cpath = Path(collisions_path)
        for c in read_collisions(cpath, limits.xml):
            a, b = id_of.get(c.collider), id_of.get(c.victim)
            k = round((c.time_s - index.t0_s) / index.dt_s)
            if a is None or b is None or k < 0 or c.time_s > index.t_end_s + 0.5 * index.dt_s:
                unmatched += 1
                continue
            collisions[int(k)].append((a, b, c))

    scenario: dict[str, object] = {
        "fcd": fcd_path.name,
        "fcd_sha256": _sha256(fcd_path),
        "net": net_path.name,
        "net_sha256": _sha256(net_path),
        "time_offset_s": index.t0_s,
        "sumo_ids": list(index.sumo_ids),
        "sumo_types": list(index.types),
        "sumo_lane_ids": list(net.road_map.extra.get("sumo_lane_ids", [])),
        "lights": f"tls-state file {Path(tls_path).name}"
        if tls_path is not None
        else ("static programs of the network"),
    }
    if default_size_m is not None and unknown:
        scenario["default_size_m"] = list(default_size_m)
        scenario["types_without_size"] = list(unknown)
    for key, p in (("types", types_path), ("collisions", collisions_path), ("tls", tls_path)):
        if p is not None:
            scenario[key] = Path(p).name
            scenario[f"{key}_sha256"] = _sha256(Path(p))
    if ego_id is not None:
        scenario["sumo_ego_id"] = ego_id
    return SumoDrive(
        fcd_path=fcd_path,
        net=net,
        index=index,
        kind=kind,
        length_m=length_m,
        width_m=np.array([v.width_m for v in table], dtype=np.float64),
        wheelbase_m=np.array([v.spec().wheelbase_m for v in table], dtype=np.float64),
        max_steer_rad=spec_steer,
        ego_id=our_ego,
        collisions=dict(collisions),
        n_collisions_unmatched=unmatched,
        vtypes=vtypes,
        unknown_types=unknown,
        scenario=scenario,
        tls=tls,
        tls_path=Path(tls_path) if tls_path is not None else None,
    )


def import_sumo(
    fcd_path: str | Path,
    net_path: str | Path,
    out_path: str | Path,
    *,
    collisions_path: str | Path | None = None,
    types_path: str | Path | None = None,
    ego_id: str | None = None,
    dt_s: float | None = None,
    force: bool = False,
    package_versions: dict[str, str] | None = None,
    git_commit: str = "unknown",
    limits: FcdLimits | None = None,
    tls_path: str | Path | None = None,
    default_size_m: tuple[float, float] | None = None,
) -> ImportSummary:
    """Convert a SUMO drive into an MCAP log at `out_path`.

    The log is written to `<out_path>.partial` and renamed on success, so a failed import
    leaves no half-written log. `package_versions`/`git_commit` let the caller (the CLI) put
    its provenance in the metadata. Raises `SumoInputError`, `ConfigError`, `OutputExistsError`.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    # owned from the "exists" check to the rename: two imports to one path never both succeed
    with exclusive(out_path):
        if out_path.exists() and not force:
            raise OutputExistsError(f"{out_path} exists; pass --force to overwrite it.")
        drive = load_sumo(
            fcd_path,
            net_path,
            collisions_path=collisions_path,
            types_path=types_path,
            ego_id=ego_id,
            dt_s=dt_s,
            limits=limits,
            tls_path=tls_path,
            default_size_m=default_size_m,
        )
        tmp = out_path.with_name(out_path.name + ".partial")
        table = drive.light_table()
        light_ids = np.arange(table.shape[1], dtype=np.int32)
        n_steps = n_events = n_red = 0
        last_t = 0.0
        ok = False
        writer = RunWriter(
            tmp, drive.meta(package_versions, git_commit), drive.net.road_map, force=True
        )
        try:
            for s in drive.iter_steps(limits, table):
                lights = TrafficLights(ids=light_ids, state=table[s.step])
                writer.write_step(s.step, s.t_s, s.states, lights=lights, events=s.events)
                n_steps += 1
                n_red += sum(e.kind == EventKind.RED_LIGHT for e in s.events)
                n_events += sum(e.kind == EventKind.COLLISION for e in s.events)
                last_t = s.t_s
            ok = True
        finally:
            writer.close(interrupted=not ok, reason="" if ok else "import failed")
            if not ok:
                tmp.unlink(missing_ok=True)
        os.replace(tmp, out_path)
    return ImportSummary(
        out_path=out_path,
        n_steps=n_steps,
        n_actors=drive.n_actors,
        n_lanes=drive.net.road_map.n_lanes,
        dt_s=drive.index.dt_s,
        duration_s=last_t,
        ego_id=drive.ego_id,
        n_collisions=n_events,
        n_collisions_unmatched=drive.n_collisions_unmatched
        + sum(len(v) for v in drive.collisions.values())
        - n_events,
        has_acceleration=drive.index.has_acceleration,
        unknown_types=drive.unknown_types,
        n_red_light=n_red,
    )


__all__ = ["ImportSummary", "SumoDrive", "SumoInputError", "SumoStep", "import_sumo", "load_sumo"]
