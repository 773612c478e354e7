"""The sff policy's learned claim source: `PredictorClaims`, a checkpoint bound to one road map
with its per-actor prediction cache (`PredictionCache`), answering the policy's potential calls
on the calibrated claims (`claims.learned_rows_rho`, `kernel.learned_rho_rows`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from sffaudit.log.roadmap import RoadMap
from sffaudit.log.types import ActorStates
from sffaudit.predictor.checkpoint import load_checkpoint
from sffaudit.predictor.claims import (
    envelope_inputs,
    learned_rows_rho,
    nearby,
    predict_progress,
    predictor_rho_for_accels,
    stop_light_states,
)
from sffaudit.predictor.envelope import DEFAULT_Q_MPS, shift_progress
from sffaudit.predictor.features import KindTable
from sffaudit.predictor.kernel import EnvelopeInputs
from sffaudit.predictor.raster import build_static_layers
from sffaudit.sff.config import SffConfig
from sffaudit.sff.lanes import LaneTable

APPROACH_SLACK_M = 2.0  # [m] `refresh`'s margin beyond the closing at current speeds (it covers
# 8 m/s^2 of combined acceleration over 0.5 s)


class PredictionCache(NamedTuple):
    """The latest prediction of each actor: ids (A,) sorted, t_s (A,) [s] when it was
    inferred, progress (A, M, H) [m] and prob (A, M) as inferred then."""

    ids: np.ndarray
    t_s: np.ndarray
    progress: np.ndarray
    prob: np.ndarray


def _merge(cache: PredictionCache | None, ids: np.ndarray, t_s: float, progress: np.ndarray,
           prob: np.ndarray) -> PredictionCache:
    """`cache` with the fresh predictions of `ids` (B,) at t_s [s] replacing their old ones."""
    t = np.full(ids.shape[0], t_s)
    if cache is not None:
        keep = ~np.isin(cache.ids, ids)
        ids = np.concatenate([cache.ids[keep], ids])
        t = np.concatenate([cache.t_s[keep], t])
        progress = np.concatenate([cache.progress[keep], progress])
        prob = np.concatenate([cache.prob[keep], prob])
    order = np.argsort(ids, kind="stable")
    return PredictionCache(ids[order], t[order], progress[order], prob[order])


class PredictorClaims:
    """A loaded checkpoint bound to one road map, for the SFF policy's per-step calls.

    `PredictorClaims(checkpoint_path, road_map, vehicle_specs=None, infer_every_s=0.5)` loads
    the checkpoint (weights only), its calibrated widening `q_mps` (info `claims.q_mps` of the
    .json, written by `sffaudit.predictor.calibrate`; DEFAULT_Q_MPS if absent) and draws the
    map's raster layers once; `rho_for_accels` has the signature of
    `sffaudit.sff.ego_rho_for_accels` (plus optional lights) and returns (C, N) rho;
    `rho_for_rows` is the policy's form (rows of the full states, no sub-states).
    Inference: `refresh`, once per policy step on the whole observation, runs one batched
    raster + CNN pass over every actor that can enter the perception radius before the next
    batch, whenever an actor inside it has no prediction younger than infer_every_s (so the
    batches come every infer_every_s, and an actor entering the radius already has one); the
    predictions are kept per actor id (`PredictionCache`), and in between each actor's
    predicted progress is re-based to its own elapsed time (`shift_progress`), while
    envelope, caps, stop and lane poses are rebuilt from the current states every call (the
    policy's candidates, its junction gate, creep and lane-change checks all read the same
    cache). A row met without a fresh prediction (a cut-in ghost, a spawn, a caller that
    never refreshes) is inferred there, in
    one batch with every other such row. infer_every_s = 0 infers at every call."""

    __slots__ = ("_cache", "_lights", "_stops", "infer_every_s", "kinds", "model", "q_mps",
                 "road_map", "static")

    def __init__(self, checkpoint_path: str, road_map: RoadMap,
                 vehicle_specs: Mapping[str, Mapping[str, Any]] | None = None,
                 infer_every_s: float = 0.5) -> None:
        self.model, raster, info = load_checkpoint(checkpoint_path)
        self.q_mps = float(info.get("claims", {}).get("q_mps", DEFAULT_Q_MPS))
        self.road_map = road_map
        self.static = build_static_layers(road_map, raster)
        self.kinds = KindTable.from_specs(vehicle_specs)
        self.infer_every_s = float(infer_every_s)
        self._cache: PredictionCache | None = None
        self._stops = (road_map.stop_lane.astype(np.int64), road_map.stop_s.astype(np.float64))
        self._lights: tuple[Any, np.ndarray] = (None, np.zeros(0, np.int64))

    def _infer(self, states: ActorStates, rows: np.ndarray, t0_s: float,
               lights: np.ndarray | None, light_ids: np.ndarray | None) -> None:
        """One raster + CNN pass over the rows (B,) of `states` (a call costs about the same
        for 1 or 20), merged into the cache: actors out of this call keep their predictions."""
        progress, prob = predict_progress(self.model, self.static, self.road_map, self.kinds,
                                          states, rows, lights, light_ids)
        self._cache = _merge(self._cache, states.id[rows], float(t0_s), progress, prob)

    def _ages(self, ids: np.ndarray, t0_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(row in the cache (B,), age [s] (B,), inf where unknown) of actor ids (B,) at t0_s;
        a time before the newest prediction (a new run) empties the cache."""
        c = self._cache
        if c is not None and t0_s < c.t_s.max(initial=-np.inf) - 1e-9:
            self._cache = c = None
        if c is None:
            return np.zeros(ids.shape[0], np.int64), np.full(ids.shape[0], np.inf)
        at = np.minimum(np.searchsorted(c.ids, ids), c.ids.shape[0] - 1)
        return at, np.where(c.ids[at] == ids, t0_s - c.t_s[at], np.inf)

    def refresh(self, states: ActorStates, ego_row: int, t0_s: float, radius_m: float,
                lights: np.ndarray | None = None, light_ids: np.ndarray | None = None) -> None:
        """Once per policy step, on the whole observation `states`: infer, in one batch, every
        actor that can be within radius_m [m] (the perception radius) of the ego row before
        the next batch (distance <= radius_m + (ego speed + its speed) * infer_every_s +
        APPROACH_SLACK_M) when one within radius_m has no prediction younger than
        infer_every_s."""
        d2 = (states.x - states.x[ego_row]) ** 2 + (states.y - states.y[ego_row]) ** 2
        d2[ego_row] = np.inf
        speed = np.maximum(states.speed, 0.0)
        outer = (radius_m + (speed + speed[ego_row]) * self.infer_every_s
                 + APPROACH_SLACK_M)
        inner = np.flatnonzero(d2 <= radius_m**2)
        if inner.shape[0] == 0:
            return
        _, age = self._ages(states.id[inner], float(t0_s))
        if np.any(age >= self.infer_every_s - 1e-9):
            self._infer(states, np.flatnonzero(d2 <= outer**2), t0_s, lights, light_ids)

    def _predicted(self, states: ActorStates, near: np.ndarray, t0_s: float,
                   lights: np.ndarray | None, light_ids: np.ndarray | None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(progress (K, M, H) [m], prob (K, M)) of the rows `near` (K,) of `states`: the
        cached predictions re-based to t0_s; rows without a fresh one inferred first."""
        ids = states.id[near]
        at, age = self._ages(ids, t0_s)
        stale = age >= self.infer_every_s - 1e-9
        if np.any(stale):
            self._infer(states, near[stale], t0_s, lights, light_ids)
            at, age = self._ages(ids, t0_s)
        c = self._cache
        return shift_progress(c.progress[at], age, self.model.config.label_dt_s), c.prob[at]

    def _stop_lights(self, t0_s: float, lights: np.ndarray | None,
                     light_ids: np.ndarray | None) -> np.ndarray:
        """`stop_light_states` of these lights, computed once per instant (the calls of one
        step share them); keyed by the time and the light states themselves."""
        key = (float(t0_s), None if lights is None else np.asarray(lights).tobytes(),
               None if light_ids is None else np.asarray(light_ids).tobytes())
        if self._lights[0] != key:
            self._lights = (key, stop_light_states(self.road_map, lights, light_ids))
        return self._lights[1]

    def rho_for_rows(
        self, states: ActorStates, rows: np.ndarray, lanes: LaneTable | None,
        config: SffConfig, *, accels_mps2: np.ndarray, brake_by_kind: np.ndarray, t0_s: float,
        ego_reaction_s: float, ego_path: np.ndarray | None = None,
        lights: np.ndarray | None = None, light_ids: np.ndarray | None = None,
    ) -> np.ndarray:
        """rho (C, R) [m^2 s] of the ego (row rows[0] of `states`) against the learned claims
        of the rows `rows` (R,) within prune_radius_m (0 elsewhere and in the ego's column),
        every row braking at brake_by_kind[kind] [m/s^2], the ego reacting in ego_reaction_s
        [s]: `rho_for_accels(states.take(rows), ...)` with ego_row 0, without building the
        sub-states (the policy's hot path)."""
        acc = np.ascontiguousarray(accels_mps2, dtype=np.float64).reshape(-1)
        rows = np.asarray(rows, dtype=np.int64)
        out = np.zeros((acc.shape[0], rows.shape[0]))
        ego = int(rows[0])
        keep = nearby(states, ego, rows, config.prune_radius_m)
        if keep.shape[0] == 0 or acc.shape[0] == 0:
            return out
        near = rows[keep]
        progress, prob = self._predicted(states, near, float(t0_s), lights, light_ids)
        kind = states.kind.astype(np.int64)
        brake = brake_by_kind[np.clip(kind, 0, brake_by_kind.shape[0] - 1)]
        out[:, keep] = learned_rows_rho(
            states, near, ego, lanes, config, brake, ego_reaction_s, ego_path,
            self._envelope(states, near, progress, prob, t0_s, lights, light_ids), acc,
            float(t0_s),
        )
        return out

    def _envelope(self, states: ActorStates, near: np.ndarray, progress: np.ndarray,
                  prob: np.ndarray, t0_s: float, lights: np.ndarray | None,
                  light_ids: np.ndarray | None) -> EnvelopeInputs:
        """The `EnvelopeInputs` of the rows `near` (K,) of `states` from their predictions."""
        stop_light = self._stop_lights(float(t0_s), lights, light_ids)
        return envelope_inputs(states, near, progress, prob, self.kinds, self.q_mps,
                               self.model.config.label_dt_s, (*self._stops, stop_light))

    def rho_for_accels(
        self, states: ActorStates, lanes: LaneTable | None, config: SffConfig, *,
        ego_row: int, accels_mps2: np.ndarray, brake_mps2: np.ndarray, t0_s: float,
        reaction_s: np.ndarray | float | None = None, ego_path: np.ndarray | None = None,
        lights: np.ndarray | None = None, light_ids: np.ndarray | None = None,
    ) -> np.ndarray:
        """(C, N) rho [m^2 s]; see `predictor_rho_for_accels`."""
        n = states.n
        near = nearby(states, ego_row, np.arange(n), config.prune_radius_m)
        progress = np.zeros((n, self.model.config.n_modes, self.model.config.horizon))
        prob = np.zeros((n, self.model.config.n_modes))
        if near.shape[0]:
            progress[near], prob[near] = self._predicted(states, near, float(t0_s), lights,
                                                         light_ids)
        return predictor_rho_for_accels(
            states, lanes, config, ego_row=ego_row, accels_mps2=accels_mps2,
            brake_mps2=brake_mps2, t0_s=t0_s, reaction_s=reaction_s, ego_path=ego_path,
            model=self.model, static=self.static, road_map=self.road_map, kinds=self.kinds,
            lights=lights, light_ids=light_ids, q_mps=self.q_mps, predicted=(progress, prob),
        )
