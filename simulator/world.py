"""The world: reset(seed) -> Observation, step(ego control) -> StepResult.

Rows: row 0 is the ego (id 0, flag EGO, driven from outside), rows 1..n_npcs the NPCs (driven
by the NPC driver of `drivers`). A step is act (drivers) -> integrate (bicycle) -> observe
(localise, collide, events). A collided NPC stops and is replaced after `respawn_after_s` by a
new actor (new id) at a free place; an ego collision ends the run. All randomness comes from
generators spawned from the reset seed, so one seed gives bit-identical runs.

The numeric part of a step (drivers, bicycle, localisation, contacts, collision timers, lights)
is one numba call, `step.step_kernel`, on named views (`state.Actors`) of a few per-actor
blocks; Python keeps the random draws, the events, respawns and the observation. An observation
copies each block once and hands out views of the copies, so it never aliases what the world
changes later."""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields, is_dataclass

import numpy as np

from sffaudit.log import ActorFlag, ActorStates, Event, EventKind, RoadMap, TrafficLights
from sffaudit.log.observation import Observation
from simulator.config import ScenarioConfig, TownConfig
from simulator.drivers import drive_params
from simulator.lanes import LaneGeometry
from simulator.lights import LightTiming
from simulator.state import Actors, DriverState
from simulator.step import StepBuffers, step_kernel
from simulator.town import build_town
from simulator.tracking import EV_ARRIVED, EV_LANE_CHANGE, EV_RED, EV_STRAY

EGO_ROW = 0
_F_COLLIDED = int(ActorFlag.COLLIDED)
# The per-actor rows of the world's blocks `_f` (float64), `_spec` (float64) and `_i` (int32).
_F_ROWS = ("x", "y", "yaw", "speed", "accel", "steer", "length", "width", "s", "d")
_SPEC_ROWS = ("wheelbase", "max_accel", "comfort_brake", "max_brake", "max_steer", "speed_factor")
_I_ROWS = ("lane", "next_conn", "prev_lane")
_ROW_VIEWS = frozenset(_F_ROWS + _SPEC_ROWS + _I_ROWS + ("_actors",))


@dataclass(frozen=True)
class StepResult:
    observation: Observation
    events: tuple[Event, ...]
    done: bool


@functools.lru_cache(maxsize=4)
def town_of(cfg: TownConfig) -> tuple[RoadMap, LaneGeometry]:
    """The town of `cfg` and its lane geometry, built once per process (building takes about
    0.6 s, and the benchmark makes a World per run). Shared between Worlds, so their arrays
    are made read-only: nothing may write into the map."""
    road_map = build_town(cfg)
    geometry = LaneGeometry.of(road_map)
    for obj in (road_map, geometry):
        _freeze(obj)
    return road_map, geometry


def _freeze(obj: object) -> None:
    """Mark every numpy array field of a dataclass read-only."""
    if not is_dataclass(obj):
        return
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False


class World:
    """The bundled kinematic town with `config.n_npcs` NPCs and one externally driven ego."""

    def __init__(self, config: ScenarioConfig | None = None) -> None:
        self.config = config or ScenarioConfig()
        self.road_map, self.geometry = town_of(self.config.town)
        self._params = drive_params(self.config.driver, self.config.aggression, self.config.dt_s)
        self._road_lanes = np.flatnonzero(self.road_map.junction < 0)
        self._road_index = np.full(self.road_map.n_lanes, -1, np.int64)  # lane -> road row
        self._road_index[self._road_lanes] = np.arange(self._road_lanes.size)
        self._specs = self.config.vehicle_specs()
        self._n = 1 + self.config.n_npcs
        self._light_ids = np.arange(self.road_map.signal_junction.size, dtype=np.int32)
        self._step = -1

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int) -> Observation:
        """Start a new run; `reset_events` then holds the spawn events of all actors."""
        cfg = self.config
        ss = np.random.SeedSequence(int(seed))
        # Four streams. The ego's destinations have their own, so every policy run on this seed
        # is sent to the same sequence of destinations (the benchmark's paired design): NPC
        # respawns and arrivals, which differ between policies, never shift the ego's draws.
        r_light, r_spawn, r_drive, r_ego = (np.random.default_rng(s) for s in ss.spawn(4))
        self._rng_spawn, self._rng_drive, self._rng_ego_route = r_spawn, r_drive, r_ego
        self._timing = LightTiming.draw(self.road_map, cfg.lights, r_light)
        n = self._n
        self._step = 0
        self._next_id = n
        self._done = False
        # Per-actor arrays are row views of three blocks: one copy of a block snapshots many of
        # them, and the step kernel takes a block as one argument. `_f`: what an observation
        # copies (the ActorStates floats, then lane s and d); `_spec`: blueprint limits in the
        # order the driver kernel takes them; `_i`: lane, next connector, previous lane.
        self._f = np.zeros((10, n))
        self._spec = np.zeros((6, n))
        self._i = np.full((3, n), -1, np.int32)
        self.flags = np.zeros(n, np.uint32)
        self._bind_rows()
        self.lane[:] = 0
        self.id = np.arange(n, dtype=np.int64)
        self.kind = np.zeros(n, np.int8)
        self.collided_s = np.zeros(n)
        self.driver = DriverState.empty(n)
        self.contact = np.zeros((n, n), bool)
        self._pairs = np.empty((4 * n + 4, 2), np.int64)
        weights = np.array([b.spawn_weight for b in cfg.blueprints])
        choice = r_spawn.choice(len(cfg.blueprints), size=n - 1, p=weights / weights.sum())
        bps = [cfg.ego_blueprint] + [cfg.blueprints[c] for c in choice]
        placed = np.zeros(0, np.int64)
        events = []
        for row, bp in enumerate(bps):
            self._set_blueprint(row, bp)
            self._place(row, placed, cfg.spawn_clearance_m, initial=True)
            placed = np.append(placed, row)
            self._new_destination(np.array([row]))
            events.append(self._event(EventKind.SPAWN, row, detail=bp.name))
        self.flags[EGO_ROW] = np.uint32(ActorFlag.EGO)
        self.reset_events = tuple(events)
        self._light_state = self._timing.states(0.0)
        self._ev = np.zeros(n, np.uint8)
        self._lc_from = np.full(n, -1, np.int32)
        self._n_collided = 0
        self._buffers = StepBuffers(self.collided_s, self.contact, self._pairs, self._ev,
                                    self._lc_from)
        self._route_cache = (-1, -1, np.zeros(0, np.int32))
        return self._observe()

    def _bind_rows(self) -> None:
        """Name the rows of the blocks (`self.x` is `self._f[0]`, ...) and bundle them, with
        the flags, as the `Actors` the kernels take."""
        for names, block in ((_F_ROWS, self._f), (_SPEC_ROWS, self._spec), (_I_ROWS, self._i)):
            for name, row in zip(names, block, strict=True):
                setattr(self, name, row)
        self._actors = Actors(**{name: getattr(self, name) for name in Actors._fields})

    def __getstate__(self) -> dict:
        # copy / pickle would turn the row views into independent arrays: keep the blocks only
        return {k: v for k, v in self.__dict__.items() if k not in _ROW_VIEWS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if "_f" in state:
            self._bind_rows()

    def _set_blueprint(self, row: int, bp) -> None:
        self.kind[row] = int(bp.kind)
        self.length[row], self.width[row], self.wheelbase[row] = (
            bp.length_m,
            bp.width_m,
            bp.wheelbase_m,
        )
        self.max_accel[row], self.comfort_brake[row] = bp.max_accel_mps2, bp.comfort_brake_mps2
        self.max_brake[row], self.max_steer[row] = bp.max_brake_mps2, bp.max_steer_rad
        self.speed_factor[row] = bp.speed_factor

    def _lane_weights(self, row: int) -> np.ndarray:
        """(R,) spawn probabilities of the road lanes for `row`: in proportion to length, or
        for an NPC, with probability `spawn_on_route_share`, over the road lanes of the ego's
        route starting less than `spawn_on_route_horizon_m` ahead of it, as length x
        exp(-distance ahead / spawn_on_route_m) (`ScenarioConfig`). No draw is made when the
        share is 0, so such a scenario's random streams are those of a town without the rule."""
        cfg = self.config
        lens = self.geometry.length[self._road_lanes]
        on_route = row != EGO_ROW and cfg.spawn_on_route_share > 0.0
        if on_route and self._rng_spawn.random() < cfg.spawn_on_route_share:
            ahead_m = self._route_ahead_m()
            ok = np.isfinite(ahead_m) & (ahead_m < cfg.spawn_on_route_horizon_m)
            if ok.any():
                w = np.where(ok, lens * np.exp(-np.maximum(ahead_m, 0.0) / cfg.spawn_on_route_m),
                             0.0)
                return w / w.sum()
        return lens / lens.sum()

    def _route_ahead_m(self) -> np.ndarray:
        """(R,) distance [m] along the ego's route from the ego to the start of each road lane
        on it (negative for the ego's own lane; inf for a lane off the route). A step to a
        neighbouring lane on the route advances nothing."""
        g = self.geometry
        route = g.route(int(self.lane[EGO_ROW]), int(self.driver.dest_lane[EGO_ROW]))
        adv = g.length[route].astype(np.float64)
        if route.size > 1:
            prev, nxt = route[:-1], route[1:]
            lateral = (nxt == self.road_map.left[prev]) | (nxt == self.road_map.right[prev])
            adv[:-1][lateral] = 0.0
        start = np.cumsum(adv) - adv - float(self.s[EGO_ROW])
        out = np.full(self._road_lanes.size, np.inf)
        index = self._road_index[route]
        on_road = index >= 0
        np.minimum.at(out, index[on_road], start[on_road])
        return out

    def _place(self, row: int, others: np.ndarray, clearance_m: float, initial: bool) -> bool:
        """Put `row` on a free road-lane spot at least `clearance_m` from `others`, its lane
        drawn with `_lane_weights` (after 10 tries without a free spot, by length alone: the
        ego's neighbourhood may be full)."""
        g, rng = self.geometry, self._rng_spawn
        p_lane = self._lane_weights(row)
        lens = g.length[self._road_lanes]
        for attempt in range(20):
            if attempt == 10:
                p_lane = lens / lens.sum()
            lanes = rng.choice(self._road_lanes, size=32, p=p_lane)
            s = rng.uniform(0.0, 1.0, size=32)
            s = 8.0 + s * np.maximum(g.length[lanes] - 30.0, 1.0)
            x, y, h = g.pose(lanes, s)
            if others.size:
                dist = np.hypot(x[:, None] - self.x[others], y[:, None] - self.y[others]).min(1)
                ok = np.flatnonzero(dist >= clearance_m)
            else:
                ok = np.arange(32)
            if ok.size:
                k = int(ok[0])
                self.x[row], self.y[row], self.yaw[row] = x[k], y[k], h[k]
                self.lane[row], self.s[row], self.d[row] = lanes[k], s[k], 0.0
                self.prev_lane[row] = -1
                self.speed[row] = self.accel[row] = self.steer[row] = 0.0
                return True
        if initial:
            raise RuntimeError("could not place all vehicles: reduce ScenarioConfig.n_npcs")
        return False

    def _new_destination(self, rows: np.ndarray) -> None:
        """Draw a destination for each of `rows`: the ego from its own stream, NPCs from the
        spawn stream."""
        is_ego = rows == EGO_ROW
        if is_ego.any():
            self._draw_destination(rows[is_ego], self._rng_ego_route)
        if not is_ego.all():
            self._draw_destination(rows[~is_ego], self._rng_spawn)

    def _draw_destination(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        g = self.geometry
        lanes = rng.choice(self._road_lanes, size=(rows.size, 2))
        lanes = np.where(lanes[:, 0] == self.lane[rows], lanes[:, 1], lanes[:, 0])
        frac = rng.uniform(0.0, 1.0, size=rows.size)
        self.driver.dest_lane[rows] = lanes
        self.driver.dest_s[rows] = 5.0 + frac * np.maximum(g.length[lanes] - 10.0, 0.0)

    # ------------------------------------------------------------------ step
    def step(self, ego_accel_mps2: float, ego_steer_rad: float) -> StepResult:
        """Advance every actor by dt_s; the ego takes the given controls."""
        if self._step < 0:
            raise RuntimeError("World.step called before World.reset")
        cfg = self.config
        dt = cfg.dt_s
        u = self._rng_drive.random((self._n, 4))
        tracking_collided = self._n_collided != 0
        n_ev, n_pairs, n_hit, n_due = step_kernel(
            u,
            self._params,
            self.geometry.kernel,
            self._actors,
            self.driver.memory,
            self._timing,
            self._light_state,
            self._buffers,
            (float(ego_accel_mps2), float(ego_steer_rad)),
            float((self._step + 1) * dt),
            float(cfg.respawn_after_s),
            tracking_collided,
        )
        self._step += 1
        events: list[Event] = []
        if n_ev:
            self._track_events(self._ev, self._lc_from, events)
        for k in range(n_pairs):
            i, j = int(self._pairs[k, 0]), int(self._pairs[k, 1])
            events.append(self._event(EventKind.COLLISION, i, other=j))
            if i == EGO_ROW:
                self._done = True
        if n_due:
            hit = (self.flags & np.uint32(_F_COLLIDED)) != 0
            self._respawn(np.flatnonzero(hit & (self.collided_s > cfg.respawn_after_s)), events)
            self._n_collided = int(np.count_nonzero((self.flags & np.uint32(_F_COLLIDED)) != 0))
        elif tracking_collided or n_pairs:
            self._n_collided = n_hit
        return StepResult(self._observe(), tuple(events), self._done)

    def _track_events(self, ev: np.ndarray, lc_from: np.ndarray, events: list[Event]) -> None:
        for r in np.flatnonzero(ev & EV_RED):
            events.append(self._event(EventKind.RED_LIGHT, r, detail=f"lane {self.lane[r]}"))
        for r in np.flatnonzero(ev & EV_LANE_CHANGE):
            events.append(
                self._event(EventKind.LANE_CHANGE, r, detail=f"{lc_from[r]}->{self.lane[r]}")
            )
        stray = np.flatnonzero(ev & EV_STRAY)
        if stray.size:
            self._relocalise(stray)
        arrived = np.flatnonzero(ev & EV_ARRIVED)
        if arrived.size:
            if arrived[0] == EGO_ROW:
                events.append(
                    self._event(EventKind.ARRIVAL, EGO_ROW, detail=f"lane {self.lane[EGO_ROW]}")
                )
            self._new_destination(arrived)

    def _respawn(self, rows: np.ndarray, events: list[Event]) -> None:
        for r in rows:
            if r == EGO_ROW:
                continue
            events.append(self._event(EventKind.DESPAWN, r))
            others = np.flatnonzero(np.arange(self._n) != r)
            bp = self.config.blueprint_of(int(self.kind[r]))
            if not self._place(int(r), others, self.config.respawn_clearance_m, initial=False):
                continue  # try again next step
            self.id[r] = self._next_id
            self._next_id += 1
            self.flags[r] = 0
            self.collided_s[r] = 0.0
            self.contact[r, :] = False
            self.contact[:, r] = False
            self.driver.reset_rows(np.array([r]))
            self._new_destination(np.array([r]))
            events.append(self._event(EventKind.SPAWN, r, detail=bp.name))

    def _relocalise(self, rows: np.ndarray) -> None:
        """Global projection for actors that left their lane (heading-gated)."""
        xy = np.stack([self.x[rows], self.y[rows]], axis=1)
        lane, s, d, _ = self.road_map.project(xy, self.yaw[rows])
        ok = lane >= 0
        self.lane[rows[ok]], self.s[rows[ok]], self.d[rows[ok]] = lane[ok], s[ok], d[ok]

    def _event(self, kind: EventKind, row, other: int = -1, detail: str = "") -> Event:
        return Event(
            step=self._step,
            t_s=self._step * self.config.dt_s,
            kind=kind,
            actor=int(self.id[row]),
            other=int(self.id[other]) if other >= 0 else -1,
            x=float(self.x[row]),
            y=float(self.y[row]),
            detail=detail,
        )

    # ------------------------------------------------------------------ observe
    def ego_route(self) -> np.ndarray:
        """(R,) int32 lanes from the ego's lane to its destination (cached per pair)."""
        lane, dest = int(self.lane[EGO_ROW]), int(self.driver.dest_lane[EGO_ROW])
        if self._route_cache[0] != lane or self._route_cache[1] != dest:
            self._route_cache = (lane, dest, self.geometry.route(lane, dest))
        return self._route_cache[2]

    def states(self) -> ActorStates:
        """A copy of the current states of all actors."""
        return self._snapshot()[0]

    def _snapshot(self) -> tuple[ActorStates, np.ndarray, np.ndarray]:
        """Copies of the states, of the (s, d) rows and of the int rows (one copy per block;
        the returned arrays are views of these copies, so they never alias the world)."""
        f = self._f.copy()
        i = self._i.copy()
        x, y, yaw, speed, accel, steer, length, width, _, _ = f
        states = ActorStates(
            self.id.copy(),
            self.kind.copy(),
            x,
            y,
            yaw,
            speed,
            accel,
            steer,
            length,
            width,
            i[0],
            self.flags.copy(),
        )
        return states, f, i

    def _observe(self) -> Observation:
        dt = self.config.dt_s
        states, f, i = self._snapshot()
        drv = self.driver
        return Observation(
            step=self._step,
            t_s=self._step * dt,
            dt_s=dt,
            states=states,
            ego_index=EGO_ROW,
            lights=TrafficLights(self._light_ids, self._light_state.copy()),
            road_map=self.road_map,
            route_lanes=self.ego_route(),
            destination=(int(drv.dest_lane[EGO_ROW]), float(drv.dest_s[EGO_ROW])),
            vehicle_specs=self._specs,
            lane_s_m=f[8],
            lane_offset_m=f[9],
            next_connector=i[1],
            previous_lane=i[2],
        )
