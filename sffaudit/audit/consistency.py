"""Do the log's decisions follow from its states? Online-recorded terms against recomputation.

Checks, per step with a recorded decision:
- control: the ego's logged acceleration and steer at the next step equal the decided control,
  clipped to the ego's vehicle limits (where the ego does not reach standstill in between);
- sff runs: the recorded rho with the binding actor equals rho recomputed from the states with
  the policy's own SFF parameters (from the run metadata);
- rss runs: the recorded safe longitudinal distance to the binding actor equals the replayed
  RSS check's;
- sff runs: the rationale cites exactly the decision's binding actor and potential ("rho = X
  m2s with <kind> #id", X to its three printed digits) and cites no actor when none binds; with
  the recomputation check above, a rationale the recomputation contradicts is flagged.
A disagreement beyond `tol` (absolute + relative) flags the step: a log whose decisions do not
follow from its states cannot be trusted.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pandas as pd

from sffaudit.log.reader import RunLog


def _close(a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    return np.abs(a - b) <= tol * (1.0 + np.abs(b))


def _control_check(log: RunLog, ego_col: int, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(applicable (T,), ok (T,)) of the applied-control check."""
    s = log.states
    T = s.n_steps
    applicable = np.zeros(T, dtype=bool)
    ok = np.ones(T, dtype=bool)
    d = log.decisions
    if d.empty or T < 2:
        return applicable, ok
    spec = log.meta.spec(int(s.kind[0, ego_col]))
    if spec is None:
        return applicable, ok
    dec = pd.DataFrame({"step": s.steps}).merge(
        d.drop_duplicates("step", keep="last")[["step", "accel_mps2", "steer_rad"]],
        on="step",
        how="left",
    )
    a_dec = np.clip(dec["accel_mps2"].to_numpy(), -spec.max_brake_mps2, spec.max_accel_mps2)
    st_dec = np.clip(dec["steer_rad"].to_numpy(), -spec.max_steer_rad, spec.max_steer_rad)
    nxt_valid = s.valid[1:, ego_col] & s.valid[:-1, ego_col]
    moving = s.speed[1:, ego_col] > 1e-6
    consecutive = np.diff(s.steps) == 1
    app = nxt_valid & moving & consecutive & np.isfinite(a_dec[:-1])
    good = _close(s.accel[1:, ego_col], a_dec[:-1], tol) & _close(
        s.steer[1:, ego_col], st_dec[:-1], tol
    )
    applicable[:-1] = app
    ok[:-1] = ~app | good
    return applicable, ok


def _rss_check(log: RunLog, steps: pd.DataFrame, tol: float) -> tuple[np.ndarray, np.ndarray]:
    T = len(steps)
    applicable, ok = np.zeros(T, dtype=bool), np.ones(T, dtype=bool)
    d = log.decisions
    if d.empty or "term.lon_safe_m" not in d or not steps["rss_valid"].any():
        return applicable, ok
    dec = steps[["step", "rss_actor", "rss_lon_safe_m"]].merge(
        d.drop_duplicates("step", keep="last")[["step", "binding_actor", "term.lon_safe_m"]],
        on="step",
        how="left",
    )
    rec = dec["term.lon_safe_m"].to_numpy()
    same = (dec["binding_actor"].to_numpy() == dec["rss_actor"].to_numpy()) & (
        dec["binding_actor"].to_numpy() >= 0
    )
    app = same & np.isfinite(rec)
    applicable[:] = app
    ok[:] = ~app | _close(dec["rss_lon_safe_m"].to_numpy(), rec, tol)
    return applicable, ok


# "rho = 0.0123 m2s with car #12" as `policies.sff.rationale` writes it (rho_text: 3 digits)
_CITED = re.compile(r"rho = ([-+0-9.eE]+|nan|inf) m2s with [a-z_]+ #(-?\d+)")


def _rationale_check(log: RunLog, steps: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(applicable, ok) per step: the rationale's cited actor and potential are the decision's
    binding actor and rho (relative 5e-3 + 1e-9 m^2 s: three significant digits)."""
    T = len(steps)
    applicable, ok = np.zeros(T, dtype=bool), np.ones(T, dtype=bool)
    d = log.decisions
    if d.empty or "rationale" not in d:
        return applicable, ok
    d = d.drop_duplicates("step", keep="last")
    rows = np.searchsorted(steps["step"].to_numpy(), d["step"].to_numpy())
    inside = rows < T
    for r, text, actor, rho in zip(
        rows[inside],
        d["rationale"].to_numpy()[inside],
        d["binding_actor"].to_numpy()[inside],
        d["rho"].to_numpy(dtype=np.float64)[inside],
        strict=True,
    ):
        if not isinstance(text, str) or not text:
            continue
        cited = _CITED.search(text)
        applicable[r] = True
        if int(actor) < 0:
            ok[r] = cited is None
        elif cited is None:
            ok[r] = False
        else:
            value = float(cited.group(1))
            ok[r] = int(cited.group(2)) == int(actor) and bool(
                abs(value - rho) <= 5e-3 * abs(rho) + 1e-9
            )
    return applicable, ok


def _sff_check(
    log: RunLog, ego_col: int, tol: float, max_checked: int = 300
) -> tuple[np.ndarray, np.ndarray]:
    """Recompute the recorded (ego, binding actor) rho with the policy's SFF parameters, on at
    most `max_checked` of the steps that have a binding actor."""
    from sffaudit.audit.sff_replay import policy_rho_at

    s = log.states
    T = s.n_steps
    applicable, ok = np.zeros(T, dtype=bool), np.ones(T, dtype=bool)
    d = log.decisions
    params = dict(log.meta.policy_params)
    # Predictor claims are recomputed by the audit's own predictor pass, not step by step here.
    if d.empty or "sff" not in params or params.get("claimed_sets") == "predictor":
        return applicable, ok
    d = d.drop_duplicates("step", keep="last")
    d = d[(d["binding_actor"] >= 0) & np.isfinite(d["rho"])]
    if d.empty:
        return applicable, ok
    if len(d) > max_checked:  # an evenly spaced, deterministic sample keeps the audit fast
        d = d.iloc[np.unique(np.linspace(0, len(d) - 1, max_checked).round().astype(int))]
    rows = np.searchsorted(s.steps, d["step"].to_numpy())
    recomputed = policy_rho_at(log, ego_col, rows, d["binding_actor"].to_numpy(), params)
    good = _close(recomputed, d["rho"].to_numpy(), tol)
    applicable[rows] = True
    ok[rows] = good
    return applicable, ok


def check_consistency(
    log: RunLog, steps: pd.DataFrame, ego_col: int, tol: float = 0.05
) -> dict[str, Any]:
    """Summary dict (n_compared, n_flagged per check, worst flagged steps) plus `per_step` (T,)
    bool: True where every applicable check passed."""
    T = len(steps)
    per_step = np.ones(T, dtype=bool)
    out: dict[str, Any] = {"checks": {}}
    if ego_col < 0:
        out["per_step"] = per_step
        return out
    checks = {"control": _control_check(log, ego_col, 1e-6)}
    if log.meta.policy == "rss":
        checks["rss_lon_safe_m"] = _rss_check(log, steps, tol)
    if log.meta.policy == "sff":
        checks["sff_rho"] = _sff_check(log, ego_col, tol)
        checks["sff_rationale"] = _rationale_check(log, steps)
    for name, (app, ok) in checks.items():
        bad = app & ~ok
        per_step &= ~bad
        out["checks"][name] = {
            "n_compared": int(app.sum()),
            "n_flagged": int(bad.sum()),
            "flagged_steps": [int(x) for x in steps["step"].to_numpy()[bad][:20]],
        }
    out["n_compared"] = sum(c["n_compared"] for c in out["checks"].values())
    out["n_flagged"] = sum(c["n_flagged"] for c in out["checks"].values())
    out["trusted"] = out["n_flagged"] == 0
    out["per_step"] = per_step
    return out
