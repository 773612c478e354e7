"""`audit(run_log, config) -> AuditResult`: the whole offline review of one log.

Works from the log alone (states, road map, lights, recorded decisions and events); it never
imports the simulator, so it audits logs the simulator did not make (SUMO imports).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from sffaudit.audit.blame import blame
from sffaudit.audit.collisions import find_collisions
from sffaudit.audit.consistency import check_consistency
from sffaudit.audit.geometry import ego_ttc
from sffaudit.audit.moments import select_moments
from sffaudit.audit.result import AuditConfig, AuditResult
from sffaudit.audit.right_of_way import RightOfWay
from sffaudit.audit.triggers import detect_triggers
from sffaudit.errors import LogFormatError
from sffaudit.log import read
from sffaudit.log.findings import AuditEvent, Collision
from sffaudit.log.reader import RunLog
from sffaudit.metrics import MetricContext, compute_metrics
from sffaudit.metrics.comfort_signals import COLUMNS as COMFORT_COLUMNS
from sffaudit.metrics.comfort_signals import ego_comfort_signals

if TYPE_CHECKING:
    from sffaudit.sff import SffConfig


def audit_file(path: str | Path, config: AuditConfig | None = None) -> AuditResult:
    """Read a log (recovering a truncated one) and audit it."""
    return audit(read(path), config or AuditConfig())


def _ego_kinematics(log: RunLog, ego_col: int) -> pd.DataFrame:
    """The ego's recorded kinematics plus its Savitzky-Golay filtered comfort signals
    (`sffaudit.metrics.comfort_signals.COLUMNS`, jerk among them)."""
    s = log.states
    T = s.n_steps
    cols = ("ego_x", "ego_y", "ego_yaw", "ego_speed_mps", "ego_accel_mps2", "ego_steer_rad")
    if ego_col < 0:
        nan = np.full(T, np.nan)
        return pd.DataFrame({c: nan for c in (*cols, *COMFORT_COLUMNS)})
    raw = dict(zip(cols, (s.x, s.y, s.yaw, s.speed, s.accel, s.steer), strict=True))
    frame = {name: v[:, ego_col] for name, v in raw.items()}
    filtered = {c: np.full(T, np.nan) for c in COMFORT_COLUMNS}
    alive = np.flatnonzero(s.valid[:, ego_col])
    if alive.size:  # the ego's own steps (it may spawn late or leave early)
        span = slice(alive[0], alive[-1] + 1)
        got = ego_comfort_signals(
            s.t_s[span],
            frame["ego_speed_mps"][span],
            frame["ego_accel_mps2"][span],
            frame["ego_yaw"][span],
        )
        for c in COMFORT_COLUMNS:
            filtered[c][span] = got[c]
    return pd.DataFrame(frame | filtered)


def _decision_columns(log: RunLog) -> pd.DataFrame:
    """The recorded decision of each step (NaN / "" where a step has none)."""
    steps = pd.DataFrame({"step": log.states.steps})
    d = log.decisions
    if d.empty:
        return steps.assign(
            decision_accel_mps2=np.nan,
            decision_nominal_mps2=np.nan,
            decision_steer_rad=np.nan,
            decision_rationale="",
        ).drop(columns="step")
    d = d.drop_duplicates("step", keep="last").rename(
        columns={
            "accel_mps2": "decision_accel_mps2",
            "nominal_accel_mps2": "decision_nominal_mps2",
            "steer_rad": "decision_steer_rad",
            "rationale": "decision_rationale",
        }
    )
    keep = [
        "step",
        "decision_accel_mps2",
        "decision_nominal_mps2",
        "decision_steer_rad",
        "decision_rationale",
    ]
    merged = steps.merge(d[keep], on="step", how="left")
    merged["decision_rationale"] = merged["decision_rationale"].fillna("")
    return merged.drop(columns="step")


def _log_events(log: RunLog) -> list[AuditEvent]:
    """The logged events as records (no tags: triggers are derived separately)."""
    if log.events.empty:
        return []
    return [
        AuditEvent(
            step=int(e["step"]),
            t_s=e["t_s"],
            kind=str(e["kind"]),
            actor=int(e["actor"]),
            other=int(e["other"]),
            x=e["x"],
            y=e["y"],
            detail=e["detail"],
        )
        for e in log.events.to_dict("records")
    ]


def _release_freed_memory() -> None:
    """Hand the SFF stage's freed intermediates back to the OS before the caller's next stage
    (the report: parquet, matplotlib, rerun). glibc keeps freed heap pages mapped; on a
    stacked-actors log that is about 75 MB the report would otherwise add on top. The arrays
    are freed by reference counting; a young-generation collection catches the rest (a full
    one costs about 0.2 s with torch and numba loaded, on every audit of a benchmark). A no-op
    where the C library has no `malloc_trim`."""
    import gc

    gc.collect(1)
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@functools.cache
def _malloc_trim() -> Any:
    """glibc's `malloc_trim`, or None (looked up once: `find_library` runs ldconfig)."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    return getattr(ctypes.CDLL(name), "malloc_trim", None) if name else None


def sff_config_for(config: AuditConfig) -> SffConfig:
    """The SFF parameters the audit recomputes with."""
    from sffaudit.sff import SffConfig

    return SffConfig(
        procedure=config.sff_procedure,  # type: ignore[arg-type]
        integration=config.sff_integration,  # type: ignore[arg-type]
    )


def audit(log: RunLog, config: AuditConfig | None = None) -> AuditResult:
    """Recompute SFF and RSS for every step of `log`, find and blame collisions, tag triggering
    conditions, check the recorded decisions, compute the metrics. A log without a single step
    (a recording stopped before its first chunk) is refused (`LogFormatError`, exit 2): zero
    steps have no collision count or violation rate to report, not a valid 0."""
    if log.states.n_steps == 0:
        raise LogFormatError(
            f"{log.path} holds no recorded step (stopped before its first chunk); nothing to audit."
        )
    config = config or AuditConfig()
    timings: dict[str, float] = {}
    t = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t
        now = time.perf_counter()
        timings[name] = now - t
        t = now

    series = log.states
    ego_id = int(log.meta.ego_id)
    ego_col = series.column(ego_id) if ego_id >= 0 else -1
    if ego_col < 0:
        ego_id = -1
    # Collisions first: a pile-up the audit cannot judge one by one is refused before the
    # SFF stage (its time is counted with blame's, under "collisions_blame").
    t_found = time.perf_counter()
    try:
        collisions = find_collisions(series, log.events)
    except LogFormatError as exc:
        raise LogFormatError(f"{log.path}: {exc}") from None
    t = time.perf_counter()
    t_found = t - t_found
    # The SFF stage's modules (torch among them) load only now: a refused log never loads them.
    from sffaudit.audit.avoid import AvoidConfig, avoidability
    from sffaudit.audit.sff_replay import ego_view, mark_violations, recompute_pairs
    from sffaudit.audit.summary import build_summary

    sff_config = sff_config_for(config)
    if config.claimed_sets == "predictor":
        from sffaudit.audit.predictor_claims import recompute_pairs_predictor

        pairs, any_max = recompute_pairs_predictor(log, sff_config, config.predictor_path)
        rise_tol = None  # learned claims: no exact potential to test a rise on
        pruning: dict[str, int] = {}
    else:
        pairs, any_max, pruning = recompute_pairs(series, log.road_map, log.meta.specs, sff_config)
        rise_tol = config.rise_tol_m2s
    pairs = mark_violations(pairs, series, config.violation_tol, rise_tol)
    lap("sff")
    steps = pd.DataFrame({"step": series.steps, "t_s": series.t_s})
    steps = pd.concat([steps, _ego_kinematics(log, ego_col)], axis=1)
    steps = pd.concat([steps, ego_view(pairs, series, ego_id)], axis=1)
    steps["any_max_rho"] = any_max
    if ego_col >= 0:
        steps = steps.assign(**ego_ttc(series, ego_col, config.ttc_horizon_s))
    else:
        for name in ("ttc", "ttc_ca", "thw"):
            steps[f"min_{name}_s"], steps[f"{name}_actor"] = np.inf, -1
        steps["drac_mps2"] = np.nan
    lap("ttc")
    rss_cols = None
    if config.rss and ego_col >= 0:
        from sffaudit.audit.rss_replay import replay_rss

        rss_cols = replay_rss(log, ego_col)
    if rss_cols is None:  # same schema with or without the replay
        steps["rss_valid"] = False
        steps["rss_dangerous"] = False
        steps["rss_actor"] = -1
        for name in (
            "rss_lon_safe_m",
            "rss_lon_current_m",
            "rss_lat_safe_m",
            "rss_lat_current_m",
            "rss_accel_max_mps2",
            "rss_accel_min_mps2",
        ):
            steps[name] = np.nan
        steps["rss_rule"] = "not computed"
        steps["rss_dangerous_ids"] = ""
    else:
        steps = pd.concat([steps, rss_cols], axis=1)
    lap("rss")
    steps = pd.concat([steps, _decision_columns(log)], axis=1)
    events = _log_events(log)
    collisions = blame(
        series,
        collisions,
        pairs,
        events,
        dt_s=log.dt_s,
        window_s=config.blame_window_s,
        tol=config.violation_tol,
        right_of_way=RightOfWay.from_log(log.road_map, log.light_ids, log.lights),
    )
    lap("collisions_blame")
    timings["collisions_blame"] += t_found
    collisions = avoidability(
        series, log.road_map, log.meta.specs, collisions, sff_config, log.dt_s,
        AvoidConfig(window_s=config.avoid_window_s, max_collisions=config.avoid_max_collisions),
        ego_id=ego_id,
    )
    lap("avoidability")
    triggers = detect_triggers(
        series, events, pairs, log.road_map, ego_id, hard_brake_mps2=config.hard_brake_mps2
    )
    window = int(round(config.blame_window_s / log.dt_s))

    def tags_before(c: Collision) -> tuple[str, ...]:
        return tuple(
            sorted({t for tr in triggers if c.step - window <= tr.step <= c.step for t in tr.tags})
        )

    collisions = [dataclasses.replace(c, triggers=tags_before(c)) for c in collisions]
    events = sorted(events + triggers, key=lambda e: (e.step, e.kind))
    lap("triggers")
    consistency = check_consistency(log, steps, ego_col, tol=config.consistency_tol)
    steps["consistent"] = consistency.pop("per_step")
    lap("consistency")
    ctx = MetricContext(
        steps=steps,
        pairs=pairs,
        events=events,
        collisions=collisions,
        dt_s=log.dt_s,
        ego_id=ego_id,
        hard_brake_mps2=config.hard_brake_mps2,
    )
    metrics = compute_metrics(ctx)
    moments = select_moments(
        steps,
        [c for c in collisions if ego_id < 0 or c.involves(ego_id)],
        top_k=config.top_k,
        hard_brake_mps2=config.hard_brake_mps2,
    )
    lap("metrics_moments")
    summary = build_summary(
        log, config, sff_config, metrics, collisions, consistency, timings, pruning
    )
    _release_freed_memory()
    return AuditResult(
        log=log,
        config=config,
        steps=steps,
        pairs=pairs,
        events=events,
        collisions=collisions,
        consistency=consistency,
        metrics=metrics,
        moments=moments,
        summary=summary,
        timings_s=timings,
    )
