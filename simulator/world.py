"""The world: reset(seed) -> Observation, step(ego control) -> StepResult.

Rows: row 0 is the ego (id 0, flag EGO, driven from outside), rows 1..n_npcs the NPCs (driven
by `drivers.drive`). A step is act (drivers) -> integrate (bicycle) -> observe (localise,
collide, events). A collided NPC stops and is replaced after `respawn_after_s` by a new actor
(new id) at a free place; an ego collision ends the run. All randomness comes from generators
spawned from the reset seed, so one seed gives bit-identical runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sffaudit.log import ActorFlag, ActorStates, Event, EventKind, TrafficLights
from sffaudit.log.observation import Observation
from simulator.collision import new_contacts
from simulator.config import ScenarioConfig
from simulator.drivers import drive, param_vector
from simulator.dynamics import bicycle_step_inplace
from simulator.lights import LightTiming
from simulator.state import DriverState, Scene
from simulator.town import LaneGeometry, build_town
from simulator.tracking import EV_ARRIVED, EV_LANE_CHANGE, EV_RED, EV_STRAY, track

EGO_ROW = 0


@dataclass(frozen=True)
class StepResult:
    observation: Observation
    events: tuple[Event, ...]
    done: bool


class World:
    """The bundled kinematic town with `config.n_npcs` NPCs and one externally driven ego."""

    def __init__(self, config: ScenarioConfig | None = None) -> None:
        self.config = config or ScenarioConfig()
        self.road_map = build_town(self.config.town)
        self.geometry = LaneGeometry.from_road_map(self.road_map)
        self._params = param_vector(self.config.driver, self.config.aggression, self.config.dt_s)
        self._road_lanes = np.flatnonzero(self.road_map.junction < 0)
        self._specs = self.config.vehicle_specs()
        self._n = 1 + self.config.n_npcs
        self._npc_rows = np.arange(1, self._n, dtype=np.int64)
        self._light_ids = np.arange(self.road_map.signal_junction.size, dtype=np.int32)
        self._step = -1

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int) -> Observation:
        """Start a new run; `reset_events` then holds the spawn events of all actors."""
        cfg = self.config
        ss = np.random.SeedSequence(int(seed))
        r_light, r_spawn, r_drive = (np.random.default_rng(s) for s in ss.spawn(3))
        self._rng_spawn, self._rng_drive = r_spawn, r_drive
        self._timing = LightTiming.draw(self.road_map, cfg.lights, r_light)
        n = self._n
        self._step = 0
        self._next_id = n
        self._done = False
        z = np.zeros(n)
        self.id = np.arange(n, dtype=np.int64)
        self.kind = np.zeros(n, np.int8)
        self.x, self.y, self.yaw, self.speed = z.copy(), z.copy(), z.copy(), z.copy()
        self.accel, self.steer, self.s, self.d = z.copy(), z.copy(), z.copy(), z.copy()
        self.length, self.width, self.wheelbase = z.copy(), z.copy(), z.copy()
        self.max_accel, self.comfort_brake, self.max_brake = z.copy(), z.copy(), z.copy()
        self.max_steer, self.speed_factor = z.copy(), z.copy()
        self.collided_s = z.copy()
        self.lane = np.zeros(n, np.int32)
        self.next_conn = np.full(n, -1, np.int32)
        self.prev_lane = np.full(n, -1, np.int32)
        self.flags = np.zeros(n, np.uint32)
        self.driver = DriverState.empty(n)
        self.contact = np.zeros((n, n), bool)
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
        self._scene = Scene(self.geometry, self.x, self.y, self.yaw, self.speed, self.length,
                            self.width, self.wheelbase, self.max_accel, self.comfort_brake,
                            self.max_brake, self.max_steer, self.speed_factor, self.lane, self.s,
                            self.d, self.next_conn, self.prev_lane, self.flags,
                            self._light_state)
        self._route_cache = (-1, -1, np.zeros(0, np.int32))
        return self._observe()

    def _set_blueprint(self, row: int, bp) -> None:
        self.kind[row] = int(bp.kind)
        self.length[row], self.width[row], self.wheelbase[row] = bp.length_m, bp.width_m, \
            bp.wheelbase_m
        self.max_accel[row], self.comfort_brake[row] = bp.max_accel_mps2, bp.comfort_brake_mps2
        self.max_brake[row], self.max_steer[row] = bp.max_brake_mps2, bp.max_steer_rad
        self.speed_factor[row] = bp.speed_factor

    def _place(self, row: int, others: np.ndarray, clearance_m: float, initial: bool) -> bool:
        """Put `row` on a free road-lane spot at least `clearance_m` from `others`."""
        g, rng = self.geometry, self._rng_spawn
        lens = g.length[self._road_lanes]
        for _ in range(20):
            lanes = rng.choice(self._road_lanes, size=32, p=lens / lens.sum())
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
        g = self.geometry
        lanes = self._rng_spawn.choice(self._road_lanes, size=(rows.size, 2))
        lanes = np.where(lanes[:, 0] == self.lane[rows], lanes[:, 1], lanes[:, 0])
        frac = self._rng_spawn.uniform(0.0, 1.0, size=rows.size)
        self.driver.dest_lane[rows] = lanes
        self.driver.dest_s[rows] = 5.0 + frac * np.maximum(g.length[lanes] - 10.0, 0.0)

    # ------------------------------------------------------------------ step
    def step(self, ego_accel_mps2: float, ego_steer_rad: float) -> StepResult:
        """Advance every actor by dt_s; the ego takes the given controls."""
        if self._step < 0:
            raise RuntimeError("World.step called before World.reset")
        cfg, g = self.config, self.geometry
        dt = cfg.dt_s
        u = self._rng_drive.random((self._n, 4))
        out = drive(self._scene, self._npc_rows, self.driver, self._params, u)
        a_cmd = np.empty(self._n)
        st_cmd = np.empty(self._n)
        a_cmd[1:], st_cmd[1:] = out.accel, out.steer
        a_cmd[0], st_cmd[0] = float(ego_accel_mps2), float(ego_steer_rad)
        lights_seen = self._light_state
        bicycle_step_inplace(self.x, self.y, self.yaw, self.speed, self.accel, self.steer,
                             a_cmd, st_cmd, self.wheelbase, self.max_accel, self.max_brake,
                             self.max_steer, dt)
        self._step += 1
        ev, lc_from = self._ev, self._lc_from
        n_ev = track(g, self.x, self.y, self.length, self.lane, self.s, self.d,
                     self.driver.dest_lane, self.driver.dest_s, lights_seen, self.next_conn,
                     self.prev_lane, ev, lc_from)
        pairs = new_contacts(self.x, self.y, self.yaw, self.length, self.width, self.contact)
        events: list[Event] = []
        if n_ev:
            self._track_events(ev, lc_from, events)
        collided = np.uint32(ActorFlag.COLLIDED)
        for i, j in pairs:
            events.append(self._event(EventKind.COLLISION, int(i), other=int(j)))
            self.flags[[i, j]] |= collided
            self._n_collided = -1
            if i == EGO_ROW:
                self._done = True
        if self._n_collided:
            hit = (self.flags & collided) != 0
            self.collided_s[hit] += dt
            self._respawn(np.flatnonzero(hit & (self.collided_s > cfg.respawn_after_s)), events)
            self._n_collided = int(np.count_nonzero((self.flags & collided) != 0))
        self._light_state[:] = self._timing.states(self._step * dt)
        return StepResult(self._observe(), tuple(events), self._done)

    def _track_events(self, ev: np.ndarray, lc_from: np.ndarray, events: list[Event]) -> None:
        for r in np.flatnonzero(ev & EV_RED):
            events.append(self._event(EventKind.RED_LIGHT, r, detail=f"lane {self.lane[r]}"))
        for r in np.flatnonzero(ev & EV_LANE_CHANGE):
            events.append(self._event(EventKind.LANE_CHANGE, r,
                                      detail=f"{lc_from[r]}->{self.lane[r]}"))
        stray = np.flatnonzero(ev & EV_STRAY)
        if stray.size:
            self._relocalise(stray)
        arrived = np.flatnonzero(ev & EV_ARRIVED)
        if arrived.size:
            if arrived[0] == EGO_ROW:
                events.append(self._event(EventKind.ARRIVAL, EGO_ROW,
                                          detail=f"lane {self.lane[EGO_ROW]}"))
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
        return Event(step=self._step, t_s=self._step * self.config.dt_s, kind=kind,
                     actor=int(self.id[row]), other=int(self.id[other]) if other >= 0 else -1,
                     x=float(self.x[row]), y=float(self.y[row]), detail=detail)

    # ------------------------------------------------------------------ observe
    def ego_route(self) -> np.ndarray:
        lane, dest = int(self.lane[EGO_ROW]), int(self.driver.dest_lane[EGO_ROW])
        if self._route_cache[0] != lane or self._route_cache[1] != dest:
            self._route_cache = (lane, dest, self.geometry.route(lane, dest))
        return self._route_cache[2]

    def states(self) -> ActorStates:
        """A copy of the current states of all actors."""
        return ActorStates(self.id.copy(), self.kind.copy(), self.x.copy(), self.y.copy(),
                           self.yaw.copy(), self.speed.copy(), self.accel.copy(),
                           self.steer.copy(), self.length.copy(), self.width.copy(),
                           self.lane.copy(), self.flags.copy())

    def _observe(self) -> Observation:
        dt = self.config.dt_s
        return Observation(
            step=self._step, t_s=self._step * dt, dt_s=dt, states=self.states(),
            ego_index=EGO_ROW,
            lights=TrafficLights(self._light_ids, self._light_state.copy()),
            road_map=self.road_map, route_lanes=self.ego_route(),
            destination=(int(self.driver.dest_lane[EGO_ROW]),
                         float(self.driver.dest_s[EGO_ROW])),
            vehicle_specs=self._specs, lane_s_m=self.s.copy(), lane_offset_m=self.d.copy(),
            next_connector=self.next_conn.copy(), previous_lane=self.prev_lane.copy(),
        )
