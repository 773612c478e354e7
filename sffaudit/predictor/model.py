"""The claimed-set predictor network and its loss.

A small CNN reads the BEV crop, an MLP the state vector; the fused code feeds two heads: M modes
of acceleration sequences (H, 2) in the vehicle's frame at the prediction instant (x forward,
y left, [m/s^2], piecewise constant over intervals of `label_dt_s`) and M mode logits. The
acceleration head starts at zero, so an untrained model predicts constant velocity.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn
from torch.nn import functional

from sffaudit.errors import ConfigError

_SIZE_RANGES = {
    "in_channels": (1, 64),
    "raster_px": (8, 256),
    "n_features": (1, 256),
    "horizon": (1, 200),
    "n_modes": (1, 32),
    "conv_width": (1, 256),
    "hidden": (1, 4096),
}


@dataclass(frozen=True)
class ModelConfig:
    """in_channels, raster_px: crop shape; n_features: state vector length; horizon: H label
    intervals of label_dt_s [s]; n_modes: M; conv_width: channels of the first conv layer
    (doubling twice); hidden: fused code size; accel_scale_mps2: head output unit."""

    in_channels: int = 7
    raster_px: int = 48
    n_features: int = 15
    horizon: int = 15
    label_dt_s: float = 0.2
    n_modes: int = 4
    conv_width: int = 16
    hidden: int = 192
    accel_scale_mps2: float = 3.0

    def __post_init__(self) -> None:
        """Sizes are integers in ranges that bound the model's memory (`_SIZE_RANGES`)."""
        for name, (lo, hi) in _SIZE_RANGES.items():
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi):
                raise ConfigError(f"ModelConfig {name} is {v!r}, expected an integer {lo}..{hi}.")
        for name, (lo, hi) in (("label_dt_s", (0.01, 10.0)), ("accel_scale_mps2", (0.01, 100.0))):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and not isinstance(v, bool) and lo <= v <= hi):
                raise ConfigError(f"ModelConfig {name} is {v!r}, expected a number {lo}..{hi}.")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        known = {k: d[k] for k in cls.__dataclass_fields__ if k in d}
        return cls(**known)


class ClaimPredictor(nn.Module):
    """forward(raster (B, C, P, P), state (B, F)) -> accel (B, M, H, 2) [m/s^2], logits (B, M)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        w = config.conv_width
        chans = [config.in_channels, w, 2 * w, 4 * w, 4 * w, 4 * w]
        strides = [2, 2, 2, 2, 1]
        layers: list[nn.Module] = []
        for cin, cout, st in zip(chans[:-1], chans[1:], strides, strict=True):
            layers += [nn.Conv2d(cin, cout, 3, stride=st, padding=1), nn.ReLU(inplace=True)]
        self.cnn = nn.Sequential(*layers)
        side = config.raster_px
        for st in strides:
            side = (side + 2 - 3) // st + 1
        self.cnn_out = chans[-1] * side * side
        self.state_mlp = nn.Sequential(
            nn.Linear(config.n_features, 64), nn.ReLU(inplace=True), nn.Linear(64, 64),
            nn.ReLU(inplace=True),
        )
        self.fuse = nn.Sequential(
            nn.Linear(self.cnn_out + 64, config.hidden), nn.ReLU(inplace=True),
            nn.Linear(config.hidden, config.hidden), nn.ReLU(inplace=True),
        )
        self.accel_head = nn.Linear(config.hidden, config.n_modes * config.horizon * 2)
        self.logit_head = nn.Linear(config.hidden, config.n_modes)
        nn.init.zeros_(self.accel_head.weight)
        nn.init.zeros_(self.accel_head.bias)

    def forward(self, raster: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, ...]:
        c = self.config
        img = self.cnn(raster).flatten(1)
        code = self.fuse(torch.cat([img, self.state_mlp(state)], dim=1))
        accel = self.accel_head(code).view(-1, c.n_modes, c.horizon, 2) * c.accel_scale_mps2
        return accel, self.logit_head(code)


def rollout(accel: torch.Tensor, speed0: torch.Tensor, dt_s: float) -> torch.Tensor:
    """Positions from piecewise-constant accelerations, in the frame at t = 0.

    accel: (..., H, 2) [m/s^2]; speed0: (...) [m/s] along +x. Returns (..., H, 2) [m] at
    t = (i + 1) * dt_s (exact for constant acceleration within each interval).
    """
    v0 = torch.stack([speed0, torch.zeros_like(speed0)], dim=-1).unsqueeze(-2)  # (..., 1, 2)
    v = v0 + dt_s * torch.cumsum(accel, dim=-2)  # (..., H, 2) at interval ends
    v_prev = torch.cat([v0, v[..., :-1, :]], dim=-2)
    return torch.cumsum(0.5 * dt_s * (v_prev + v), dim=-2)


def headings(xy: torch.Tensor, min_step_m: float = 0.05) -> torch.Tensor:
    """Headings [rad] (..., H) along a rolled-out path (..., H, 2) from the origin facing +x;
    where the path moves less than `min_step_m` in a step the previous heading is held."""
    prev = torch.cat([torch.zeros_like(xy[..., :1, :]), xy[..., :-1, :]], dim=-2)
    d = xy - prev
    moving = d.norm(dim=-1) > min_step_m
    raw = torch.atan2(d[..., 1], d[..., 0])
    # hold the last moving heading: index of the last moving step so far (0 = initial heading)
    h = raw.shape[-1]
    steps = torch.arange(1, h + 1, device=xy.device).expand_as(raw)
    last = torch.cummax(torch.where(moving, steps, torch.zeros_like(steps)), dim=-1).values
    padded = torch.cat([torch.zeros_like(raw[..., :1]), raw], dim=-1)
    return torch.gather(padded, -1, last)


def predictor_loss(
    accel: torch.Tensor,
    logits: torch.Tensor,
    speed0: torch.Tensor,
    future_xy: torch.Tensor,
    dt_s: float,
    class_weight: float = 0.5,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Min-over-modes displacement loss plus mode cross-entropy (target = best mode).

    accel (B, M, H, 2), logits (B, M), speed0 (B,), future_xy (B, H, 2) [m]. The regression term
    is the best mode's mean Euclidean displacement over the horizon [m].
    """
    xy = rollout(accel, speed0[:, None].expand(-1, accel.shape[1]), dt_s)  # (B, M, H, 2)
    err = torch.sqrt(((xy - future_xy[:, None]) ** 2).sum(-1) + 1e-6).mean(-1)  # (B, M)
    best = err.argmin(dim=1)
    reg = err.gather(1, best[:, None]).mean()
    ce = functional.cross_entropy(logits, best)
    loss = reg + class_weight * ce
    return loss, {"loss": float(loss.detach()), "min_ade_m": float(reg.detach()),
                  "ce": float(ce.detach())}
