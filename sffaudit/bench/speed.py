"""`sffaudit bench speed`: how fast each stage runs, with peers measured in the same run.

Measured on one process (one core): world steps/s without and with recording, each ego policy's
cost per step, reading a log, auditing it (forces included) and writing its report; SUMO with
collision checks (and with FCD output) and highway-env as peers, with ratios. Audits are timed
warm (a second audit of the same log); the first audit in the process, which also loads the
kernels from numba's cache, is given beside it.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sffaudit import atomic
from sffaudit.bench.peers import highway_env_steps_per_second, sumo_steps_per_second
from sffaudit.log.names import POLICIES

if TYPE_CHECKING:
    from sffaudit.audit import AuditConfig, AuditResult
    from sffaudit.log import RunLog


def machine_description() -> str:
    """CPU model, core count, memory, Python and numpy versions."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    return (
        f"{model}, {os.cpu_count()} cores{mem}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, {platform.system()} {platform.machine()}"
    )


POLICY_SEEDS = (0, 1, 2)
"""World seeds of the policy rows of `bench speed` (tuning range)."""


def policy_cost_us(
    policy: str, steps: int, seed: int = 0, aggression: str = "intermediate", **params: object
) -> float:
    """Mean wall time of `decide()` per step [us] for an ego policy in the running town,
    without numba's compile and cache-load time (`progress.compile_seconds`: a rule's kernel
    loads on its first use, which may fall on any step) and after 20 warm-up steps; `params`
    go to `make_policy` (e.g. claimed_sets="predictor")."""
    from sffaudit.policies import make_policy
    from sffaudit.progress import compile_seconds
    from sffaudit.record import scenario_config
    from simulator.world import World

    world = World(scenario_config(aggression))
    obs = world.reset(seed)
    pol = make_policy(policy, **params)
    pol.reset(obs)
    spent = 0.0
    warmup = 20
    for k in range(warmup + steps):
        c0 = compile_seconds()
        t0 = time.perf_counter()
        d = pol.decide(obs)
        if k >= warmup:
            spent += time.perf_counter() - t0 - (compile_seconds() - c0)
        res = world.step(d.accel_mps2, d.steer_rad)
        obs = res.observation
        if res.done:
            obs = world.reset(seed + 1000)
            pol.reset(obs)
    return spent / steps * 1e6


def recording_steps_per_second(path: Path, steps: int = 5000, seed: int = 0) -> float:
    """World steps/s with every step written to MCAP (states, lights, events), timing only the
    loop after 50 warm-up steps: the ego holds still (no policy cost) and the world keeps
    stepping after a collision."""
    from sffaudit.log import SCHEMA_VERSION, Decision, RunMeta
    from sffaudit.log.writer import RunWriter
    from sffaudit.record import scenario_config
    from simulator.world import World

    config = scenario_config("intermediate")
    world = World(config)
    obs = world.reset(seed)
    meta = RunMeta(
        SCHEMA_VERSION,
        "bench",
        seed,
        config.dt_s,
        steps,
        "hold",
        {},
        config.to_dict(),
        0,
        config.vehicle_specs(),
        {},
        "bench",
    )
    warmup = 50  # load the numba kernels first, as world_steps_per_second does
    with RunWriter(path, meta, world.road_map, force=True) as writer:
        events: list = []
        t0 = time.perf_counter()
        for k in range(warmup + steps):
            if k == warmup:
                t0 = time.perf_counter()
            writer.write_step(
                k, obs.t_s, obs.states, obs.lights, Decision(k, "hold", 0.0, 0.0, 0.0, 0.0), events
            )
            res = world.step(0.0, 0.0)
            obs, events = res.observation, list(res.events)
        wall = time.perf_counter() - t0
    return steps / wall


def _timed_audit(run_log: RunLog, config: AuditConfig) -> tuple[float, AuditResult]:
    """Wall time [s] of one audit of `run_log`, and its result."""
    from sffaudit.audit import audit

    t0 = time.perf_counter()
    result = audit(run_log, config)
    return time.perf_counter() - t0, result


def run_speed_bench(
    steps: int = 2000, out_path: Path | None = None, echo: Callable[[str], None] = print
) -> str:
    """Run every measurement, return (and write to `out_path`) a Markdown table. An output
    folder the OS refuses is one `OutputError` line before any measurement; a full disk at the
    end, one line with nothing half-written (`atomic.write_text`)."""
    if out_path is not None:
        atomic.make_parent(out_path)
    from sffaudit.audit import AuditConfig
    from sffaudit.bench.world_cost import world_steps_per_second
    from sffaudit.log import read
    from sffaudit.record import record_run
    from sffaudit.report import write_report

    rows: list[tuple[str, str, str]] = []

    def add(name: str, value: str, note: str = "") -> None:
        rows.append((name, value, note))
        echo(f"  {name}: {value} {note}")

    echo("measuring our world ...")
    world_sps = world_steps_per_second(n_steps=steps, seed=0)
    add("world step, 51 vehicles", f"{world_sps:,.0f} steps/s", "no recording")
    with tempfile.TemporaryDirectory() as tmp:
        log_path = Path(tmp) / "bench.mcap"
        rec_sps = recording_steps_per_second(log_path, 5000)
        add(
            "world + recording (MCAP, zstd)",
            f"{rec_sps:,.0f} steps/s",
            f"5000 steps, {log_path.stat().st_size / 1e6:.1f} MB, ego holding still",
        )
        auto = record_run(
            Path(tmp) / "auto.mcap",
            policy="autopilot",
            aggression="intermediate",
            seed=0,
            steps=5000,
            force=True,
        )
        add(
            "world + autopilot ego + recording",
            f"{auto.steps_per_s:,.0f} steps/s",
            f"{auto.steps} steps",
        )
        t0 = time.perf_counter()
        run_log = read(auto.path)
        read_s = time.perf_counter() - t0
        add(
            "read a log",
            f"{read_s:.3f} s",
            f"{run_log.states.n_steps} steps x {run_log.states.n_actors} actors",
        )
        # the first audit in a process also loads (or compiles) the kernels: time it apart
        first_s, result = _timed_audit(run_log, AuditConfig())
        audit_s, result = _timed_audit(run_log, AuditConfig())
        add(
            "audit a log (exact SFF potentials with forces, RSS, blame)",
            f"{audit_s:.3f} s",
            f"{run_log.states.n_steps / audit_s:,.0f} steps/s "
            f"vs recording {auto.steps_per_s:,.0f} steps/s; first audit in the process "
            f"(kernels loaded) {first_s:.3f} s",
        )
        for stage, secs in result.timings_s.items():
            add(f"  audit stage: {stage}", f"{secs:.3f} s")
        n_coll = len(result.collisions)
        add(
            "  avoidability per collision",
            f"{result.timings_s['avoidability'] / n_coll:.3f} s" if n_coll else "n/a",
            f"{n_coll} collisions in this log (python -m sffaudit.bench.avoid_speed LOG times "
            "any log)",
        )
        _timed_audit(run_log, AuditConfig(sff_integration="grid"))
        grid_s, grid = _timed_audit(run_log, AuditConfig(sff_integration="grid"))
        add(
            "audit a log, grid potentials (approximation)",
            f"{grid_s:.3f} s",
            f"SFF stage {grid.timings_s['sff']:.3f} s vs exact {result.timings_s['sff']:.3f} s "
            f"(default)",
        )
        t0 = time.perf_counter()
        write_report(result, Path(tmp) / "report", rrd=True)
        add("write report (html, parquet, rrd)", f"{time.perf_counter() - t0:.3f} s")
    echo("measuring policies ...")
    policy_rows: list[tuple[str, str, dict[str, str]]] = [(p, p, {}) for p in POLICIES]
    policy_rows.append(("sff-predictor", "sff", {"claimed_sets": "predictor"}))  # shipped
    for label, policy, params in policy_rows:
        try:  # the mean over POLICY_SEEDS: one seed's traffic can be light or dense
            per_seed = [policy_cost_us(policy, min(steps, 1000), seed=s, **params)
                        for s in POLICY_SEEDS]
            add(
                f"policy {label}: decide()",
                f"{sum(per_seed) / len(per_seed):,.0f} us/step",
                f"mean over world seeds {', '.join(map(str, POLICY_SEEDS))} (intermediate): "
                + ", ".join(f"{u:,.0f}" for u in per_seed),
            )
        except Exception as exc:  # a policy that is not available must not hide the others
            add(f"policy {label}: decide()", "n/a", f"{type(exc).__name__}: {exc}")
    echo("measuring SUMO ...")
    sumo = sumo_steps_per_second(steps)
    sumo_fcd = sumo_steps_per_second(steps, fcd=True)
    if sumo is None:
        add("SUMO", "not installed", "pip install 'sffaudit[peers]'")
    else:
        add(
            "SUMO 3x3 grid, collision checks",
            f"{sumo['steps_per_s']:,.0f} steps/s",
            f"{sumo['vehicles_mean']:.0f} vehicles on average",
        )
        add("SUMO with FCD output", f"{sumo_fcd['steps_per_s']:,.0f} steps/s")
        add(
            "ratio ours (with recording) / SUMO (collision checks)",
            f"{rec_sps / sumo['steps_per_s']:.2f}x",
        )
        add(
            "ratio ours (with recording) / SUMO (FCD output)",
            f"{rec_sps / sumo_fcd['steps_per_s']:.2f}x",
        )
    echo("measuring highway-env ...")
    hw = highway_env_steps_per_second(60)
    if hw is None:
        add("highway-env", "not installed", "pip install 'sffaudit[peers]'")
    else:
        add("highway-env highway-v0, 50 vehicles", f"{hw:,.1f} steps/s")
        add("ratio ours (with recording) / highway-env", f"{rec_sps / hw:,.0f}x")
    lines = [
        "# sffaudit bench speed",
        "",
        f"Machine: {machine_description()}. One process, one core; peers measured in the same run.",
        "",
        "| measurement | value | note |",
        "|---|---|---|",
        *[f"| {a} | {b} | {c} |" for a, b, c in rows],
        "",
    ]
    text = "\n".join(lines)
    if out_path is not None:  # whole or not at all: a full disk is one line, exit 2
        atomic.write_text(atomic.make_parent(out_path), text)
    return text
