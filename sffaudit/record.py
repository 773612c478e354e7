"""Run the town simulator with an ego policy and record every step to MCAP.

The only module that joins the simulator and the log: `simulator` knows nothing of policies or
logs, and the log knows nothing of the simulator.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sffaudit.errors import ConfigError, OutputError, OutputExistsError
from sffaudit.interrupt import Interrupted, deferred_sigint
from sffaudit.log import SCHEMA_VERSION, EventKind, RunMeta
from sffaudit.log.writer import RunWriter
from sffaudit.policies import make_policy
from sffaudit.progress import COMPILE_NOTICE, compile_seconds
from sffaudit.provenance import git_commit, package_versions

ProgressFn = Callable[[int, int], None]


@dataclass(frozen=True)
class RecordSummary:
    """What a recording did. `collision_step` is the step of the ego's collision (None if none);
    `wall_s` is the whole loop's wall-clock time; `timed_steps` steps took `timed_s` [s]: every
    step after the first (whose calls load the numba kernels from the cache, or compile them),
    less the time numba spent preparing kernels during them (one first called later), so
    `steps_per_s` is the throughput of simulate + decide + write without compile time."""

    path: Path
    policy: str
    aggression: str
    seed: int
    steps: int
    arrivals: int
    collision_step: int | None
    interrupted: bool
    wall_s: float
    extra: Mapping[str, Any] = field(default_factory=dict)
    timed_steps: int | None = None
    timed_s: float | None = None

    @property
    def steps_per_s(self) -> float:
        """Steps per second after the first step (the whole run when it is a single step)."""
        steps, wall = self.steps, self.wall_s
        if self.timed_steps and self.timed_s is not None:
            steps, wall = self.timed_steps, self.timed_s
        return steps / wall if wall > 0 else float("inf")

    def one_line(self) -> str:
        coll = (
            f"ego collision at step {self.collision_step}"
            if self.collision_step is not None
            else "no ego collision"
        )
        state = " (INTERRUPTED)" if self.interrupted else ""
        return (
            f"{self.path}: {self.steps} steps, {self.arrivals} arrivals, {coll}, "
            f"{self.steps_per_s:,.0f} steps/s{state}"
        )


def scenario_config(
    aggression: str = "no", n_npcs: int = 50, dt_s: float = 0.05, town: str | None = None
) -> Any:
    """The simulator's ScenarioConfig for an aggression level name in the town preset `town`
    (`simulator.presets`; None: the default preset). `ConfigError` for an unknown name."""
    from simulator.presets import DEFAULT_PRESET, scenario

    return scenario(town or DEFAULT_PRESET, aggression, n_npcs=n_npcs, dt_s=dt_s)


def record_run(
    out_path: str | Path,
    *,
    policy: str = "autopilot",
    aggression: str = "no",
    seed: int = 0,
    steps: int = 5000,
    n_npcs: int = 50,
    town: str | None = None,
    viz: bool = False,
    force: bool = False,
    policy_params: Mapping[str, Any] | None = None,
    progress: ProgressFn | None = None,
    notice: Callable[[str], None] | None = None,
    start_time_ns: int | None = None,
) -> RecordSummary:
    """Simulate `steps` steps (or until the ego collides) and write the MCAP log to `out_path`.

    Step k's row holds the state at t = k * dt and the ego decision taken on it; events of the
    transition k -> k+1 are logged at step k+1. Raises `OutputExistsError` if the file exists and
    not `force`, `ConfigError` for an unknown policy, aggression level or town preset (`town`:
    a name of `simulator.presets.PRESETS`, None for the default). `notice`, when given, is
    called with `COMPILE_NOTICE` once the arguments are checked, before the world is built: the
    caller passes it on a first run (numba's cache empty, `sffaudit.progress.kernels_cold`).
    `start_time_ns` [ns since the epoch] is the MCAP log time of t = 0 (`recording_origin_ns`:
    default the environment's SOURCE_DATE_EPOCH, else with `viz` the wall clock at the start,
    so Foxglove shows when it was recorded, else 0); the same seed and start time give a
    byte-identical file, so a plain recording is reproducible as it is. `viz` adds the
    Foxglove channels (`sffaudit.viz.foxglove_scene`: boxes, labels, claimed sets, the ego's
    potential).
    """
    from simulator.world import World

    out_path = Path(out_path)
    if str(out_path) in ("", "."):
        raise OutputError("the output path is empty; give a file name with -o.")
    if steps <= 0:
        raise ConfigError(f"--steps must be positive, got {steps}.")
    if out_path.exists() and not force:
        raise OutputExistsError(f"{out_path} exists; pass --force to overwrite it.")
    params = dict(policy_params or {})
    ego_policy = make_policy(policy, **params)
    config = scenario_config(aggression, n_npcs=n_npcs, town=town)
    if notice is not None:
        notice(COMPILE_NOTICE)
    world = World(config)
    obs = world.reset(seed)
    ego_policy.reset(obs)
    meta = RunMeta(
        schema_version=SCHEMA_VERSION,
        source="sffaudit-sim",
        seed=int(seed),
        dt_s=float(config.dt_s),
        steps_planned=int(steps),
        policy=policy,
        policy_params=_jsonable(getattr(ego_policy, "params", params)),
        scenario=config.to_dict(),
        ego_id=int(obs.states.id[obs.ego_index]),
        vehicle_specs=config.vehicle_specs(),
        package_versions=package_versions(),
        git_commit=git_commit(),
    )
    out_path.parent.mkdir(parents=True, exist_ok=True)
    arrivals = 0
    collision_step: int | None = None
    events: list = []
    compiled_s = compile_seconds()
    start = time.perf_counter()
    timed_from: float | None = None  # after step 0, whose calls load or compile the kernels
    k = 0
    with (
        _say_what_was_kept(out_path) as written,
        deferred_sigint() as stop,
        RunWriter(
            out_path, meta, world.road_map, force=force, viz=viz,
            log_time_origin_ns=recording_origin_ns(start_time_ns, wall_clock=viz),
        ) as writer,
    ):
        written.append(writer)
        scene = _scene_writer(writer, world.road_map, meta) if viz else None
        for k in range(steps):
            if stop.requested:
                # Ctrl-C: raised here, between steps, so the writer closes the file as
                # interrupted and the caller sees the KeyboardInterrupt.
                raise KeyboardInterrupt
            if k == 1:
                timed_from, compiled_s = time.perf_counter(), compile_seconds()
            decision = ego_policy.decide(obs)
            writer.write_step(k, obs.t_s, obs.states, obs.lights, decision, events)
            if scene is not None:
                scene(k, obs.t_s, obs.states)
            if progress is not None and (k % 100 == 0 or k == steps - 1):
                progress(k + 1, steps)
            result = world.step(decision.accel_mps2, decision.steer_rad)
            events = list(result.events)
            obs = result.observation
            arrivals += sum(
                1 for e in events if e.kind == EventKind.ARRIVAL and e.actor == meta.ego_id
            )
            if result.done:
                collision_step = k + 1
                # The state at contact and the collision event are the log's last row.
                final = ego_policy.decide(obs)
                writer.write_step(k + 1, obs.t_s, obs.states, obs.lights, final, events)
                k += 1
                break
        steps_done = k + 1
    end = time.perf_counter()
    wall_s = end - start
    compiling_s = compile_seconds() - compiled_s
    return RecordSummary(
        path=out_path,
        policy=policy,
        aggression=aggression,
        seed=int(seed),
        steps=steps_done,
        arrivals=arrivals,
        collision_step=collision_step,
        interrupted=False,
        wall_s=wall_s,
        timed_steps=steps_done - 1 if timed_from is not None else None,
        timed_s=end - timed_from - compiling_s if timed_from is not None else None,
    )


@contextlib.contextmanager
def _say_what_was_kept(out_path: Path) -> Iterator[list[RunWriter]]:
    """Turn a Ctrl-C that closed the log (the writer the block appends) into `Interrupted`
    saying how many steps the file holds; the count is the one its `run_end` records."""
    written: list[RunWriter] = []
    try:
        yield written
    except KeyboardInterrupt as exc:
        if not written or isinstance(exc, Interrupted):
            raise
        writer = written[0]
        n = writer.steps_written
        if writer.closed_as == "complete":  # Ctrl-C during the close: held back until it ended
            raise Interrupted(f"{out_path} was complete ({n} steps) and is readable") from None
        raise Interrupted(
            f"{out_path} is closed, marked interrupted after {n} steps, and readable"
        ) from None


def recording_origin_ns(start_time_ns: int | None = None, *, wall_clock: bool = False) -> int:
    """MCAP log time of t = 0 [ns since the Unix epoch]: `start_time_ns` if given, else
    SOURCE_DATE_EPOCH [s] from the environment, else (`wall_clock`, a recording for the
    viewers) the wall clock now in whole milliseconds, else 0: same seed, same code, identical
    log. `ConfigError` for a negative or non-integer value."""
    import os

    if start_time_ns is None:
        env = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
        if env:
            try:
                start_time_ns = int(env) * 1_000_000_000
            except ValueError:
                raise ConfigError(f"SOURCE_DATE_EPOCH is {env!r}; give whole seconds.") from None
        elif wall_clock:
            start_time_ns = time.time_ns() // 1_000_000 * 1_000_000
        else:
            start_time_ns = 0
    if start_time_ns < 0:
        raise ConfigError(f"the start time {start_time_ns} ns is before 1970.")
    return int(start_time_ns)


def _scene_writer(
    writer: RunWriter, road_map: Any, meta: RunMeta
) -> Callable[[int, float, Any], None]:
    """A callable writing the Foxglove channels each step (claimed sets and the ego's potential
    with the audit's SFF parameters and the run's vehicle specs)."""
    from sffaudit.viz.foxglove_scene import SceneBuilder

    builder = SceneBuilder(road_map, specs=meta.specs, origin_ns=writer.log_time_origin_ns)

    def write(step: int, t_s: float, states: Any) -> None:
        for topic, message_class, data in builder.messages(step, t_s, states):
            writer.write_encoded(topic, message_class, data, int(round(t_s * 1e9)))

    return write


def _jsonable(value: Any) -> Any:
    """Policy parameters as plain JSON types (dataclasses become dicts)."""
    import dataclasses

    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value))
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float | int | str | bool) or value is None:
        return value
    return str(value)
