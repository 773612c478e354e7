"""The moments that matter for the decision trace: every collision, every constraint-violation
episode, the top-k highest-potential moments, every hard brake."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.log.findings import Collision
from sffaudit.log.names import HARD_BRAKE_MPS2

_NUMBERS = (
    "ego_speed_mps",
    "ego_accel_mps2",
    "ego_max_rho",
    "ego_rho_actor",
    "ego_min_margin",
    "min_ttc_s",
    "ttc_actor",
    "rss_dangerous",
    "rss_actor",
    "rss_lon_safe_m",
    "rss_lon_current_m",
)


def _onsets(mask: np.ndarray) -> np.ndarray:
    """Indices where a boolean series turns True."""
    m = mask.astype(bool)
    start = m.copy()
    start[1:] &= ~m[:-1]
    return np.flatnonzero(start)


def _moment(steps: pd.DataFrame, i: int, why: str, detail: str = "") -> dict[str, Any]:
    row = steps.iloc[i]
    numbers = {
        k: (row[k].item() if hasattr(row[k], "item") else row[k]) for k in _NUMBERS if k in steps
    }
    return {
        "step": int(row["step"]),
        "t_s": float(row["t_s"]),
        "why": why,
        "detail": detail,
        "decision": {
            "nominal_accel_mps2": float(row.get("decision_nominal_mps2", np.nan)),
            "accel_mps2": float(row.get("decision_accel_mps2", np.nan)),
            "steer_rad": float(row.get("decision_steer_rad", np.nan)),
        },
        "rationale": str(row.get("decision_rationale", "") or ""),
        "numbers": numbers,
    }


def select_moments(
    steps: pd.DataFrame,
    collisions: Sequence[Collision],
    *,
    top_k: int = 5,
    hard_brake_mps2: float = HARD_BRAKE_MPS2,
    min_separation_steps: int = 40,
) -> list[dict[str, Any]]:
    """Moments sorted by step; each a dict (step, t_s, why, detail, decision, rationale,
    numbers)."""
    if steps.empty:
        return []
    out: list[dict[str, Any]] = []
    index_of_step = pd.Series(np.arange(len(steps)), index=steps["step"].to_numpy())
    for c in collisions:
        i = int(index_of_step.get(c.step, len(steps) - 1))
        out.append(_moment(steps, i, "collision", c.verdict))
    for i in _onsets(steps["ego_violation"].to_numpy()):
        out.append(
            _moment(
                steps,
                int(i),
                "constraint_violation",
                f"ego margin {steps['ego_min_margin'].iloc[i]:.3g} "
                f"against #{steps['ego_rho_actor'].iloc[i]}",
            )
        )
    for i in _onsets(steps["ego_accel_mps2"].to_numpy() < -hard_brake_mps2):
        out.append(
            _moment(
                steps,
                int(i),
                "hard_brake",
                f"ego braked at {steps['ego_accel_mps2'].iloc[i]:.2f} m/s2",
            )
        )
    rho = steps["ego_max_rho"].to_numpy()
    taken: list[int] = []
    for i in np.argsort(-rho, kind="stable"):
        if len(taken) >= top_k or rho[i] <= 0:
            break
        if all(abs(int(i) - j) >= min_separation_steps for j in taken):
            taken.append(int(i))
            out.append(
                _moment(
                    steps,
                    int(i),
                    "high_potential",
                    f"rho = {rho[i]:.3g} with #{steps['ego_rho_actor'].iloc[i]}",
                )
            )
    return sorted(out, key=lambda m: (m["step"], m["why"]))
