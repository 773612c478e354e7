"""Peers measured in the same run as our simulator: SUMO (package `eclipse-sumo`) on a comparable
3x3 signalised grid with about 50 vehicles at 0.05 s, and highway-env's `highway-v0`.

Each returns steps per second or None when the peer is not installed (`pip install -e .[peers]`).
SUMO's start-up (network loading) is removed by timing two run lengths and taking the difference.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GRID_JUNCTIONS = ("A0", "A1", "A2", "B0", "B1", "B2", "C0", "C1", "C2")


def sumo_home() -> Path | None:
    try:
        import sumo  # type: ignore[import-not-found]
    except ImportError:
        return None
    return Path(sumo.SUMO_HOME)


def _build_sumo_scenario(work: Path, home: Path, n_vehicles: int, seed: int) -> Path:
    """netgenerate the grid, one route per vehicle (randomTrips, all inserted at t=0 and
    rerouted in a loop would change the load; instead insert `n_vehicles` with long routes),
    returns the .sumocfg path."""
    bin_dir = home / "bin"
    net = work / "grid.net.xml"
    subprocess.run(
        [
            str(bin_dir / "netgenerate"),
            "--grid",
            "--grid.number",
            "3",
            "--grid.length",
            "120",
            "--grid.attach-length",
            "100",
            "--default.lanenumber",
            "2",
            "--tls.set",
            ",".join(GRID_JUNCTIONS),
            "-o",
            str(net),
            "--seed",
            str(seed),
        ],
        check=True,
        capture_output=True,
    )
    trips = work / "trips.xml"
    # Spread the insertions so ~n_vehicles are on the network at once: a vehicle crosses the
    # grid in ~70 s, so insert n_vehicles per 70 s (about 50 running at once).
    period = 70.0 / n_vehicles
    subprocess.run(
        [
            sys.executable,
            str(home / "tools" / "randomTrips.py"),
            "-n",
            str(net),
            "-o",
            str(trips),
            "-r",
            str(work / "routes.rou.xml"),
            "-e",
            "4000",
            "-p",
            f"{period:.3f}",
            "--seed",
            str(seed),
            "--validate",
            "--fringe-factor",
            "5",
            "--min-distance",
            "200",
        ],
        check=True,
        capture_output=True,
    )
    cfg = work / "grid.sumocfg"
    cfg.write_text(
        f"""<configuration>
  <input><net-file value="{net.name}"/><route-files value="routes.rou.xml"/></input>
  <time><step-length value="0.05"/></time>
  <processing><collision.check-junctions value="true"/><collision.action value="warn"/>
    <collision.mingap-factor value="0"/><time-to-teleport value="-1"/></processing>
  <report><no-step-log value="true"/><no-warnings value="true"/></report>
</configuration>
"""
    )
    return cfg


def sumo_steps_per_second(
    steps: int = 4000,
    *,
    fcd: bool = False,
    warmup_s: float = 60.0,
    n_vehicles: int = 50,
    seed: int = 1,
) -> dict[str, float] | None:
    """SUMO steps/s over `steps` steps of 0.05 s after a warm-up that fills the grid.

    Timing difference of (warm-up + steps) and (warm-up) runs, so start-up and warm-up cancel.
    Returns {"steps_per_s", "vehicles_mean"} or None without eclipse-sumo.
    """
    home = sumo_home()
    if home is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cfg = _build_sumo_scenario(work, home, n_vehicles, seed)
        sumo = str(home / "bin" / "sumo")

        def run(end_s: float) -> float:
            args = [sumo, "-c", str(cfg), "--end", f"{end_s:.2f}", "--seed", str(seed)]
            if fcd:
                args += ["--fcd-output", str(work / "fcd.xml"), "--fcd-output.acceleration"]
            t0 = time.perf_counter()
            subprocess.run(args, check=True, capture_output=True, cwd=work, env={**os.environ})
            return time.perf_counter() - t0

        base = min(run(warmup_s) for _ in range(2))
        full = min(run(warmup_s + steps * 0.05) for _ in range(2))
        summary = work / "summary.xml"
        subprocess.run(
            [
                sumo,
                "-c",
                str(cfg),
                "--end",
                f"{warmup_s + steps * 0.05:.2f}",
                "--seed",
                str(seed),
                "--summary-output",
                str(summary),
            ],
            check=True,
            capture_output=True,
            cwd=work,
        )
        running = _mean_running(summary, warmup_s)
        return {"steps_per_s": steps / max(full - base, 1e-9), "vehicles_mean": running}


def _mean_running(summary: Path, after_s: float) -> float:
    """Mean number of running vehicles in a SUMO summary output after `after_s`."""
    import xml.etree.ElementTree as ET

    values = [
        float(el.get("running", 0))
        for _, el in ET.iterparse(summary)
        if el.tag == "step" and float(el.get("time", 0)) >= after_s
    ]
    return sum(values) / len(values) if values else float("nan")


def highway_env_steps_per_second(steps: int = 100, n_vehicles: int = 50) -> float | None:
    """highway-v0 with `n_vehicles` vehicles at 20 Hz simulation, env steps per second."""
    try:
        import gymnasium as gym
        import highway_env  # noqa: F401
    except ImportError:
        return None
    env = gym.make(
        "highway-v0",
        config={
            "vehicles_count": n_vehicles,
            "simulation_frequency": 20,
            "policy_frequency": 20,
            "duration": 10_000,
            "offscreen_rendering": True,
        },
    )
    env.reset(seed=0)
    t0 = time.perf_counter()
    done = 0
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done += 1
        if terminated or truncated:
            env.reset(seed=done)
    env.close()
    return done / (time.perf_counter() - t0)
