"""Avoidability of collisions on constructed logs whose answers follow in closed form.

The responses (`sffaudit.sff.response`): the audit's safety procedure (reaction 0.5 s at the
logged acceleration, then the spec's maximum brake, 8 m/s^2) and full braking at once (no
reaction). Stopping distance from v at reaction r, brake b: v r + v^2 / (2 b).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sffaudit.audit import AuditConfig, audit_file
from sffaudit.log import Event, EventKind, LightState
from tests.audit.scenes import DT_S, SEDAN_SPEC, constant, crossroad, straight_road, write_scene

CONFIG = AuditConfig(rss=False)
BRAKE = SEDAN_SPEC["max_brake_mps2"]
REACTION_S = 0.5  # SffConfig.reaction_s, the audit's default
LENGTH, WIDTH = 4.7, 1.85


def _braked_distance_m(v: float, reaction_s: float, tau_s: float) -> float:
    """Distance [m] after tau_s at constant speed v for reaction_s, then braking at BRAKE."""
    t1 = min(tau_s, reaction_s)
    t2 = min(max(tau_s - reaction_s, 0.0), v / BRAKE)
    return v * t1 + v * t2 - 0.5 * BRAKE * t2 * t2


def test_distracted_follower_could_avoid_until_a_computed_step_the_stopped_leader_never(
    tmp_path: Path,
) -> None:
    # Leader (ego, 0) stands at x = 0; the follower (1) comes from x = -60 at 10 m/s, never brakes.
    log = write_scene(
        tmp_path / "rear.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 0.0), constant(-60.0, 0.0, 0.0, 10.0)],
        [0, 0],
        160,
    )
    (c,) = audit_file(log, CONFIG).collisions
    assert c.at_fault == (1,)
    v = 10.0
    gap = [60.0 - LENGTH - v * k * DT_S for k in range(c.step + 1)]  # bumper gap at step k
    for response, reaction in (("procedure", REACTION_S), ("brake", 0.0)):
        stop = v * reaction + v * v / (2 * BRAKE)
        expected = max(k for k, g in enumerate(gap) if g > stop + 1e-9)
        got = c.avoid(1, response)
        assert got.last_step == expected, response  # 88 and 98
        assert abs(got.margin_m - (gap[expected] - stop)) < 1e-6
        leader = c.avoid(0, response)
        assert leader.last_step is None and leader.first_step == 0
        assert leader.at_other_violation is False  # too late when the follower left its claim
    assert c.avoid(1, "procedure").last_step == 88 and c.avoid(1, "brake").last_step == 98
    assert "#1 could have avoided it" in c.verdict and "#0 could not have avoided it" in c.verdict


@pytest.mark.parametrize("log_ends_at_contact", [False, True])
def test_red_light_runner_ego_avoidable_only_before_a_computed_step(
    tmp_path: Path, log_ends_at_contact: bool
) -> None:
    # Ego (0) eastbound at 10 m/s on green; the NPC (1) northbound at 10 m/s runs its red: both
    # 40 m from the centre. The NPC occupies the ego's lane band |y| < 0.925 while its centre is
    # within 2.35 + 0.925 m of y = 0, t in (3.6725, 4.3275) s; a braking ego (slower than the
    # logged one, which meets it at once) avoids it iff its front is still short of the NPC's
    # band x = -0.925 at the last sampled step of that interval, t = 4.30 s. When the log ends
    # at the contact (as a run does at the ego's collision), the runner's constant-velocity
    # continuation must give the same answer.
    def events(k: int, st) -> list[Event]:
        out = []
        if k == int(round(3.0 / DT_S)):
            out.append(Event(k, k * DT_S, EventKind.RED_LIGHT, 1, x=0.0, y=-10.0, detail="l1"))
        if log_ends_at_contact and st.x[0] + 2.35 > -0.925 and st.y[1] + 2.35 > -0.925:
            out.append(Event(k, k * DT_S, EventKind.COLLISION, 0, other=1))
        return out

    log = write_scene(
        tmp_path / "runner.mcap",
        crossroad(),
        [constant(-40.0, 0.0, 0.0, 10.0), constant(0.0, -40.0, np.pi / 2, 10.0)],
        [0, 1],
        140,
        lights=lambda k: [int(LightState.GREEN), int(LightState.RED)],
        events=events,
        stop_on_contact=log_ends_at_contact,  # else the runner drives on (SUMO's "warn")
    )
    (c,) = audit_file(log, CONFIG).collisions
    assert c.at_fault == (1,) and c.basis == "red_light"
    t_last = 4.30
    for response, reaction in (("procedure", REACTION_S), ("brake", 0.0)):
        def front_at_pass(k: int, reaction: float = reaction) -> float:
            t_k = k * DT_S
            return -40.0 + 10.0 * t_k + LENGTH / 2 + _braked_distance_m(10.0, reaction,
                                                                        t_last - t_k)

        expected = max(k for k in range(c.step + 1) if front_at_pass(k) <= -WIDTH / 2)
        got = c.avoid(0, response)
        assert got.last_step is not None
        # the in-lane steering of "brake" turns the box a little: one step either way
        assert abs(got.last_step - expected) <= (1 if response == "brake" else 0), response
        assert got.margin_m >= 0.0
    # Started well before the computed step, full braking stops the ego before the crossing.
    assert c.avoid(0, "procedure").last_step < c.avoid(0, "brake").last_step < c.step


def test_steady_following_has_no_collision_to_avoid(tmp_path: Path) -> None:
    log = write_scene(
        tmp_path / "follow.mcap",
        straight_road(),
        [constant(0.0, 0.0, 0.0, 10.0), constant(40.0, 0.0, 0.0, 10.0)],
        [0, 0],
        200,
    )
    result = audit_file(log, CONFIG)
    assert result.collisions == []
    assert result.summary["collisions"] == []
