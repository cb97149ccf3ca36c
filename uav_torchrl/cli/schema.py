"""Structured configs (type-checked by Hydra/OmegaConf) for the entry points, registered in a ConfigStore.

Each primary config in ``conf/`` starts its defaults list with one of these schemas, so an unknown key or
a value of the wrong type fails at composition, and ``validate`` builds the dataclasses, whose
``__post_init__`` checks rule out invalid values (a negative speed, an unknown spawn mode) before any work.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from ..envs.config import EnvParams
from ..envs.reward import RewardParams
from ..envs.baseline import MOVING, TRACKING
from ..sim.lidar import LidarParams
from ..sim.obstacles import ObstacleParams
from ..sim.rival import RivalParams


def require_checkpoint(key: str, path: str) -> None:
    """Refuse ``key=path`` at validation unless it names a file: a missing checkpoint is said before torch loads
    (``algo.checkpoint.load_checkpoint`` says it again for callers that skip the config)."""
    if not Path(path).is_file():
        raise ValueError(f"{key}={path!r} does not exist (a uav-torchrl checkpoint file)")


@dataclass
class TaskConfig:
    """The env sections shared by every entry point."""

    seed: int = 0
    env: EnvParams = field(default_factory=EnvParams)
    track: Any = None
    lidar: LidarParams = field(default_factory=LidarParams)
    rival: RivalParams = field(default_factory=RivalParams)
    reward: RewardParams = field(default_factory=RewardParams)
    obstacles: ObstacleParams = field(default_factory=ObstacleParams)


@dataclass
class BaselineEvalParams:
    """``checkpoint=baseline``: the planner's limits (null = the rival's), its tracking, and whether the
    rival flies too (off by default: at the same limits both fly the same line into each other)."""

    max_speed: Optional[float] = None  # m/s
    max_accel: Optional[float] = None  # m/s^2
    tracking: str = "time"  # "time": the rival's schedule; "path": the imitation teacher's (envs/baseline.py)
    moving: str = "timed"  # moving obstacles: "timed" crossings (the rival's) | "reactive" (sim/avoid.py)
    with_rival: bool = False

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"baseline.{name} must be > 0 or null, got {value}")
        if self.tracking not in TRACKING:
            raise ValueError(f"baseline.tracking must be one of {', '.join(TRACKING)}; got {self.tracking!r}")
        if self.moving not in MOVING:
            raise ValueError(f"baseline.moving must be one of {', '.join(MOVING)}; got {self.moving!r}")

    def planner(self, rival: RivalParams) -> RivalParams:
        """The rival's planner parameters with these limits where they are set."""
        limits = {"max_speed": self.max_speed, "max_accel": self.max_accel}
        return dataclasses.replace(rival, **{k: v for k, v in limits.items() if v is not None})


@dataclass
class EvalConfig(TaskConfig):
    checkpoint: str = "baseline"  # a checkpoint path, or "baseline" for the spline planner
    baseline: BaselineEvalParams = field(default_factory=BaselineEvalParams)
    episodes: int = 10
    num_envs: int = 16  # a checkpoint's episodes fly this many at a time in one batched env (record=true: 1)
    record: bool = False  # MCAP episodes in <run>/episodes/
    plot: bool = True

    def __post_init__(self) -> None:
        if self.checkpoint != "baseline":
            require_checkpoint("checkpoint", self.checkpoint)


@dataclass
class BenchConfig(TaskConfig):
    steps: int = 3000  # env steps per timed measurement
    resets: int = 200
    repeats: int = 3  # the median of this many measurements is reported
    parts: list = field(default_factory=lambda: ["env"])
    transforms: Any = None  # the point-cloud chain timed by the train part (conf/transforms/)
    batch_sizes: list = field(default_factory=lambda: [1, 4, 16, 64])  # envs per process timed by the batch part
    collector_batch_sizes: list = field(default_factory=lambda: [16])  # ... and by its collector rows
    collector_lidar_rates_hz: list = field(default_factory=lambda: [10.0])  # ... again with a LiDAR this slow
    export_checkpoint: str = "checkpoints/ppo_pointnet_soccer_easy.pt"  # the policy the export part times
    export_formats: list = field(default_factory=lambda: ["pt2", "aoti"])  # pt2 | aoti | onnx: the exported paths timed


@dataclass
class DatasetConfig(TaskConfig):
    """``uav-dataset``: fly the perturbed baseline and record scans (``uav_torchrl/data/``)."""

    out: Optional[str] = None  # dataset directory; null = <run>/dataset
    train_scans: int = 4000
    val_scans: int = 1000
    every: int = 2  # record every k-th env step
    max_episode_steps: int = 120
    speed_range: list = field(default_factory=lambda: [4.0, 12.0])  # m/s, planner speed drawn per episode
    action_noise: float = 0.05  # std of the per-step action noise (normalised actions)
    # per-episode rival start offset [[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]] (m, start-yaw frame); null: rival.start_offset
    rival_offset_box: Optional[list] = None
    num_envs: int = 1  # races flown at once in one batched world; the shipped weights' datasets used 1
    overwrite: bool = False

    def __post_init__(self) -> None:
        for name in ("train_scans", "val_scans", "every", "max_episode_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if len(self.speed_range) != 2 or not (0 < self.speed_range[0] <= self.speed_range[1]):
            raise ValueError(f"speed_range must be [low, high] with 0 < low <= high, got {list(self.speed_range)}")
        if self.action_noise < 0:
            raise ValueError(f"action_noise must be >= 0, got {self.action_noise}")
        if self.rival_offset_box is not None:
            from ..data.collect import check_offset_box

            check_offset_box(self.rival_offset_box)


PRETRAIN_TASKS = ("denoise", "segment")


@dataclass
class PretrainConfig:
    """``uav-pretrain``: train the denoiser or the segmentation net on a scan dataset."""

    task: str = "denoise"  # denoise | segment
    data: Optional[str] = None  # dataset directory written by uav-dataset (required)
    seed: int = 0
    out: Optional[str] = None  # weights folder; null = the run folder
    params: dict = field(default_factory=dict)  # task-specific training parameters (see the trainer)

    def __post_init__(self) -> None:
        if self.task not in PRETRAIN_TASKS:
            raise ValueError(f"task must be one of {list(PRETRAIN_TASKS)}, got {self.task!r}")
        if not self.data:
            raise ValueError("data=PATH is required: a dataset directory written by uav-dataset")


EXPORT_FORMATS = ("pt2", "aoti", "onnx")


@dataclass
class ExportConfig:
    """``uav-export``: a checkpoint's policy and observation chain as one exported program (``uav_torchrl/export``)."""

    checkpoint: Optional[str] = None  # a uav-torchrl PPO checkpoint (required)
    out: Optional[str] = None  # the folder to write (created; one that already holds an export is refused)
    formats: list = field(default_factory=lambda: ["pt2", "aoti"])  # pt2 | aoti | onnx (onnx: the [export] extra)
    example_steps: int = 40  # recorded steps of the checkpoint's own env: the example inputs and the check
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.checkpoint:
            raise ValueError("checkpoint=PATH is required: a uav-torchrl PPO checkpoint (e.g. checkpoints/ppo_mlp_scratch.pt)")
        require_checkpoint("checkpoint", self.checkpoint)
        if not self.out:
            raise ValueError("out=DIR must name the folder the exported policy is written to")
        bad = [f for f in self.formats if f not in EXPORT_FORMATS]
        if bad or not self.formats:
            raise ValueError(f"formats must be a non-empty list of {list(EXPORT_FORMATS)}, got {list(self.formats)}")
        if self.example_steps < 1:
            raise ValueError(f"example_steps must be >= 1, got {self.example_steps}")


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="eval_schema", node=EvalConfig)
    cs.store(name="bench_schema", node=BenchConfig)
    cs.store(name="dataset_schema", node=DatasetConfig)
    cs.store(name="pretrain_schema", node=PretrainConfig)
    cs.store(name="export_schema", node=ExportConfig)


def validate(cfg: DictConfig, schema: type) -> Any:
    """Instantiate the schema dataclasses (running their checks); raises ``ValueError`` on a bad value."""
    obj = OmegaConf.to_object(cfg)
    if not isinstance(obj, schema):
        raise TypeError(f"config is not a {schema.__name__}")
    for name in ("episodes", "num_envs", "steps", "resets", "repeats"):
        value = getattr(obj, name, 1)
        if isinstance(value, int) and value < 1:
            raise ValueError(f"{name} must be >= 1, got {value}")
    return obj
