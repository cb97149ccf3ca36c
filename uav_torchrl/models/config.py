"""The policy's settings (``model.*``): the heads, the action std schedule and the PointNet encoder.

Plain dataclasses that import no torch: the config schemas check them before a run imports its models
(``models/policy.py`` builds the actor and critic, ``models/encoder.py`` the encoder, from them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

__all__ = ["FEATURES_KEY", "SECTORS_KEY", "SHIPPED", "DISTRIBUTIONS", "EncoderParams", "StdSchedule", "ModelParams"]

FEATURES_KEY = ("lidar", "features")  # the PointNet features the heads read
SECTORS_KEY = ("lidar", "sectors")  # the obstacle sectors (transforms.ObstacleSectors)
SHIPPED = "shipped"  # model.encoder.pretrained: the encoder of transforms/weights
DISTRIBUTIONS = ("tanh_normal", "normal")


@dataclass
class EncoderParams:
    """The policy's PointNet encoder (``model.encoder.*``; used when ``model.use_features``)."""

    pretrained: Optional[str] = SHIPPED  # "shipped" (transforms/weights), a weights file, or null (random init)
    freeze: bool = True  # true: run in the env once per frame; false: fine-tuned end to end inside the policy
    shared: bool = False  # freeze=false: one encoder for actor and critic (false: a copy each)
    widths: list = field(default_factory=lambda: [64, 128, 256])  # pretrained=null only
    points_key: list = field(default_factory=lambda: ["lidar", "points_dn"])
    mask_key: list = field(default_factory=lambda: ["lidar", "keep"])

    def __post_init__(self) -> None:
        if self.freeze and self.pretrained is None:
            raise ValueError("model.encoder.freeze=true needs model.encoder.pretrained (a frozen random encoder "
                             "would differ in every collector worker); set pretrained=shipped or a file, or freeze=false")
        if not self.widths or not all(isinstance(w, int) and w > 0 for w in self.widths):
            raise ValueError(f"model.encoder.widths must be a non-empty list of positive layer sizes, got {self.widths!r}")
        for name in ("points_key", "mask_key"):
            key = getattr(self, name)
            if isinstance(key, str):
                setattr(self, name, [key])
            elif not key or not all(isinstance(k, str) for k in key):
                raise ValueError(f"model.encoder.{name} must be a tensordict key (a list of strings), got {key!r}")

    @property
    def keys(self) -> list[tuple[str, ...]]:
        return [tuple(self.points_key), tuple(self.mask_key)]


@dataclass
class StdSchedule:
    """Action std: ``init`` lowered by ``step`` every ``every_frames`` frames down to ``floor`` (the paper:
    0.6, 0.05, 250k, 0.1); ``learned=true`` makes log-std a parameter starting at ``init`` instead."""

    init: float = 0.6
    step: float = 0.05
    every_frames: int = 250_000
    floor: float = 0.1
    learned: bool = False

    def __post_init__(self) -> None:
        if not 0 < self.floor <= self.init:
            raise ValueError(f"model.std needs 0 < floor <= init, got floor={self.floor}, init={self.init}")
        if self.step < 0 or self.every_frames < 1:
            raise ValueError(f"model.std.step must be >= 0 and every_frames >= 1, got {self.step}, {self.every_frames}")

    def value(self, frames: int) -> float:
        return max(self.floor, self.init - self.step * (frames // self.every_frames))


@dataclass
class ModelParams:
    """Sizes and options of the actor and critic heads."""

    hidden: list = field(default_factory=lambda: [256, 256])
    distribution: str = "tanh_normal"  # tanh_normal (bounded) | normal (the paper; the env clips)
    use_features: bool = True  # read ("lidar", "features"); false = state-only MLP
    feature_dim: int = 256
    # the features are multiplied by this before the heads: with Adam each zero-initialised feature weight
    # moves ~lr per step whatever its gradient, so the first updates shift the policy in proportion to the
    # features' size; < 1 damps that (the raw-cloud ablation collapsed at its first actor update)
    feature_scale: float = 1.0
    sectors: int = 0  # > 0: also read ("lidar", "sectors") of this size (the chain's ObstacleSectors), unscaled
    # > 1: read the last this many sector vectors, oldest first (the env stacks them: TorchRL's CatFrames
    # after the chain), so that the heads can tell a moving obstacle's motion from one scan to the next
    sector_frames: int = 1
    std: StdSchedule = field(default_factory=StdSchedule)
    encoder: EncoderParams = field(default_factory=EncoderParams)

    def __post_init__(self) -> None:
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"model.distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}")
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise ValueError(f"model.hidden must be a non-empty list of positive sizes, got {self.hidden}")
        if not self.feature_scale > 0:
            raise ValueError(f"model.feature_scale must be > 0, got {self.feature_scale}")
        if isinstance(self.sectors, bool) or not isinstance(self.sectors, int) or self.sectors < 0:
            raise ValueError(f"model.sectors must be an integer >= 0 (0: no sector input), got {self.sectors!r}")
        if isinstance(self.sector_frames, bool) or not isinstance(self.sector_frames, int) or not 1 <= self.sector_frames <= 16:
            raise ValueError(f"model.sector_frames must be an integer in [1, 16], got {self.sector_frames!r}")
        if self.sector_frames > 1 and not self.sectors:
            raise ValueError(f"model.sector_frames={self.sector_frames} stacks the sector input: it needs model.sectors > 0")

    @property
    def input_keys(self) -> list:
        """The observation keys the heads read, in order: the state, then the features, then the sectors."""
        return ["state"] + ([FEATURES_KEY] if self.use_features else []) + ([SECTORS_KEY] if self.sectors else [])

    @property
    def sector_inputs(self) -> int:
        """How many sector values the heads read: ``sectors`` per scan, of ``sector_frames`` scans."""
        return self.sectors * self.sector_frames
