"""`SffTuning`: the SFF policy's own tuning (beside the SFF parameters), one documented field
per knob; `rule_params` turns it into the `RuleParams` the rule kernels read."""

from __future__ import annotations

from dataclasses import dataclass

from sffaudit.errors import ConfigError
from sffaudit.policies.sff.tables import RuleParams
from sffaudit.sff import SffConfig


@dataclass(frozen=True)
class SffTuning:
    """The policy's own tuning; each field's docstring starts with the rule module that reads
    it."""

    decay: float = 0.9
    """[select] Per-step factor a positive potential must shrink by against holding the current
    acceleration (target = decay * rho_ref), in [0, 1]."""
    jerk_mps3: float = 6.0
    """[select] [m/s^3] Jerk limit of the command: the band around the last command the choice
    prefers (the constraint beats it)."""
    n_coarse: int = 9
    """[select] Points of the coarse candidate grid over [-max brake, max accel] (>= 2)."""
    with_force: bool = False
    """[rationale] Compute the safety force and the constraint margin of the binding pair on
    steps with rho > 0 (the smooth potential's forward-mode gradient); zeros otherwise."""
    prune_slack_m: float = 3.0
    """[near] [m] Extra reach kept when pruning actors whose claims cannot reach the ego's."""
    pursuit_gain_s: float = 0.6
    """[lateral] [s] Pure-pursuit lookahead per speed: lookahead = gain * v + pursuit_min_m."""
    pursuit_min_m: float = 4.0
    """[lateral] [m] Pure-pursuit lookahead at standstill."""
    lane_change_min_m: float = 12.0
    """[lateral] [m] Least lookahead during a lane change."""
    lane_change_timeout_s: float = 6.0
    """[lateral] [s] A lane change not completed by then is abandoned."""
    creep_after_s: float = 8.0
    """[creep] [s] A stopped ego blocked only by stopped actors for this long may creep."""
    creep_accel_mps2: float = 0.5
    """[creep] [m/s^2] The least acceleration of a creep."""
    creep_speed_mps: float = 1.0
    """[creep] [m/s] Creeping stops above this speed."""
    speed_gain_per_s: float = 0.8
    """[nominal] [1/s] Speed-tracking gain: accel = gain * (target speed - v)."""
    curve_brake_frac: float = 0.6
    """[nominal] Share of the comfort brake used to slow before a slower lane ahead."""
    stop_brake_frac: float = 0.6
    """[nominal] Share of the comfort brake at which a stop for a light starts (then at constant
    deceleration)."""
    stop_gap_m: float = 1.0
    """[nominal] [m] Front bumper to a stop line (or a hold point) when stopped."""
    lookahead_m: float = 80.0
    """[nominal] [m] How far the route's lanes are laid out ahead."""
    box_room_m: float = 2.0
    """[junction] [m] Don't block the box: hold before a junction unless its exit lane has the
    ego's length plus this free of slow actors (< 0: off)."""
    box_slow_mps: float = 2.0
    """[junction] [m/s] Actors slower than this block the box."""
    side_escape_mps: float = 0.0
    """[escape] [m/s] Below this ego speed an unavoidable overlap with a moving actor beside the
    ego is left by the least rise (accelerating away allowed), not full braking (0: off)."""
    entry_reaction_s: float = 2.5
    """[junction] [s] Entry gate: the ego's reaction time in its claim before entering a
    junction, long enough to cross it; hold while that claim overlaps a crossing or oncoming one
    (0: off)."""
    entry_heading_rad: float = 0.5
    """[junction] [rad] Entry gate: actors whose heading differs from the ego's by more are
    crossing or oncoming."""
    runner_horizon_s: float = 6.0
    """[junction] [s] Hold before a junction a light runner would reach its stop line within (0:
    off)."""
    runner_brake_mps2: float = 1.0
    """[junction] [m/s^2] An actor on red that would need more than this to stop, and does not
    brake, is a light runner."""
    gap_margin_s: float = 1.0
    """[gap] [s] The ego waits before a conflict zone another actor occupies within this time of
    it (< 0: off)."""
    gap_accel_mps2: float = 2.0
    """[gap] [m/s^2] The ego's acceleration the gap rule times the ego's own passage with."""
    gap_start_accel_mps2: float = 0.3
    """[gap] [m/s^2] Actors accelerating harder are timed with their acceleration from a
    standing start (< 0: every actor at constant speed, from 1 m/s)."""
    cut_in_cue_rad: float = 0.01
    """[cutin] [rad] Actors signalling a lane change onto the ego's path and turned toward it by
    more than this get a ghost claim in the lane they move into (< 0: off)."""
    cross_escape_sin: float = 0.3
    """[escape] The same for a moving actor whose heading crosses the ego's with |sin| above
    this while the ego's front is already in its corridor (0: off)."""
    dodge_brake_mps2: float = 1.0
    """[dodge] [m/s^2] A step whose binding pair keeps rho > 0, or makes the ego brake more
    than this below its nominal, probes the lateral safety force (< 0: the rule is off)."""
    dodge_asym: float = 0.2
    """[dodge] The ego dodges sideways only when the potentials at its two lateral poses
    differ by at least this share of the potential it keeps (a symmetric force is not dodged)."""
    dodge_min_mps: float = 3.0
    """[dodge] [m/s] The ego dodges only while at least this fast; slower, a held in-lane dodge
    is dropped (the ego returns to its centre line): a lane change under braking near
    standstill straddles the lanes, and an offset kept while stopping leaves the ego stopped
    close to the next lane's traffic."""
    dodge_hold_s: float = 1.5
    """[dodge] [s] An in-lane dodge is held this long after the last step that asked for it."""
    dodge_free_lane: bool = False
    """[dodge] With a symmetric lateral force (a leader ahead), take a neighbouring lane in
    which the ego has potential 0 with everyone instead of braking in its own (off: the change
    starts only once the ego brakes, often too late to pass a stopped car)."""
    light_caps_accel: bool = True
    """[escape] While the nominal stops for a red or yellow light no candidate exceeds it: no
    escape across the stop line from a car closing behind."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.decay <= 1.0:
            raise ConfigError(f"sff policy: decay is {self.decay}; give a value in [0, 1].")
        if not (self.dodge_asym >= 0.0 and self.dodge_hold_s >= 0.0):
            raise ConfigError("sff policy: dodge_asym and dodge_hold_s must be >= 0.")
        if self.jerk_mps3 <= 0 or self.n_coarse < 2:
            raise ConfigError("sff policy: jerk_mps3 must be > 0 and n_coarse >= 2.")

    def rule_params(
        self, config: SffConfig, ego_reaction_s: float, other_reaction_s: float
    ) -> RuleParams:
        """The kernels' view of this tuning and of the policy's other parameters."""
        fields = {name: getattr(self, name) for name in RuleParams._fields if hasattr(self, name)}
        return RuleParams(
            **{k: float(v) for k, v in fields.items()},
            tol=float(config.tol),
            margin_m=float(config.margin_m),
            prune_radius_m=float(config.prune_radius_m),
            path_lanes=int(config.path_lanes),
            ego_reaction_s=float(ego_reaction_s),
            other_reaction_s=float(other_reaction_s),
        )
