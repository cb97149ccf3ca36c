"""Structured configs (type-checked by Hydra/OmegaConf) for the entry points, registered in a ConfigStore.

Each primary config in ``conf/`` starts its defaults list with one of these schemas, so an unknown key or
a value of the wrong type fails at composition, and ``validate`` builds the dataclasses, whose
``__post_init__`` checks rule out invalid values (a negative speed, an unknown spawn mode) before any work.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from ..envs.config import EnvParams
from ..envs.reward import RewardParams
from ..sim.lidar import LidarParams
from ..sim.rival import RivalParams


@dataclass
class TaskConfig:
    """The env sections shared by every entry point."""

    seed: int = 0
    env: EnvParams = field(default_factory=EnvParams)
    track: Any = None
    lidar: LidarParams = field(default_factory=LidarParams)
    rival: RivalParams = field(default_factory=RivalParams)
    reward: RewardParams = field(default_factory=RewardParams)


@dataclass
class EvalConfig(TaskConfig):
    checkpoint: str = "baseline"  # a checkpoint path, or "baseline" for the spline planner
    episodes: int = 10
    record: bool = False  # MCAP episodes in <run>/episodes/ (episode-logging issue)
    plot: bool = True


@dataclass
class BenchConfig(TaskConfig):
    steps: int = 3000  # env steps per timed measurement
    resets: int = 200
    repeats: int = 3  # the median of this many measurements is reported
    parts: list = field(default_factory=lambda: ["env"])


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="eval_schema", node=EvalConfig)
    cs.store(name="bench_schema", node=BenchConfig)


def validate(cfg: DictConfig, schema: type) -> Any:
    """Instantiate the schema dataclasses (running their checks); raises ``ValueError`` on a bad value."""
    obj = OmegaConf.to_object(cfg)
    if not isinstance(obj, schema):
        raise TypeError(f"config is not a {schema.__name__}")
    for name in ("episodes", "steps", "resets", "repeats"):
        value = getattr(obj, name, 1)
        if isinstance(value, int) and value < 1:
            raise ValueError(f"{name} must be >= 1, got {value}")
    return obj
