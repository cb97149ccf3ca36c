"""Structured config of ``uav-train`` (registered as ``train_schema``)."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore

from ..algo.config import DEVICES, CollectorParams, PPOParams, RunParams
from ..algo.stages import stage_plan
from ..envs.config import EnvParams
from ..params import build, deep_merge, to_dict
from ..models.config import ModelParams
from .schema import TaskConfig, require_checkpoint


WANDB_MODES = ("offline", "online")


@dataclass
class LoggerParams:
    """Where the training metrics go besides ``metrics.csv`` and ``curves.png`` (always written): TorchRL's
    loggers (``torchrl.record.loggers``), each writing into the run folder unless told otherwise."""

    tensorboard: bool = True  # <run>/tensorboard
    wandb: bool = False  # <run>/wandb; the [wandb] extra
    mlflow: bool = False  # a file store <run>/mlruns unless mlflow_uri; the [mlflow] extra
    project: str = "uav-torchrl"  # the wandb project and the mlflow experiment
    wandb_mode: str = "offline"  # offline (sync later with `wandb sync <run>/wandb/offline-run-*`) | online
    mlflow_uri: Optional[str] = None  # an MLflow tracking URI (e.g. http://host:5000); null: <run>/mlruns

    def __post_init__(self) -> None:
        if self.wandb_mode not in WANDB_MODES:
            raise ValueError(f"logger.wandb_mode must be one of {list(WANDB_MODES)}, got {self.wandb_mode!r}")
        for name, extra in (("wandb", "wandb"), ("mlflow", "mlflow")):
            if getattr(self, name) and importlib.util.find_spec(name) is None:
                raise ValueError(f"logger.{name}=true needs the {name} package: pip install 'uav-torchrl[{extra}]'")


@dataclass
class TrainConfig(TaskConfig):
    model: ModelParams = field(default_factory=ModelParams)
    algo: PPOParams = field(default_factory=PPOParams)
    collector: CollectorParams = field(default_factory=CollectorParams)
    train: RunParams = field(default_factory=RunParams)
    logger: LoggerParams = field(default_factory=LoggerParams)
    transforms: Any = None  # list of {name: <Transform>, ...} (conf/transforms/)
    device: str = "auto"  # auto | cpu | cuda
    resume: Optional[str] = None  # a checkpoint to continue from

    def __post_init__(self) -> None:
        if self.device not in DEVICES:
            raise ValueError(f"device must be one of {DEVICES}, got {self.device!r}")
        if self.resume:
            require_checkpoint("resume", self.resume)
        self.eval_env_params()  # a bad train.eval_env fails here, before any work
        if self.train.stages:  # and a bad stage
            stage_plan(self)
        if self.train.record_every_episodes and self.collector.envs_per_worker > 1:
            raise ValueError(f"train.record_every_episodes={self.train.record_every_episodes} records one unbatched env "
                             f"per worker: it needs collector.envs_per_worker=1 (got {self.collector.envs_per_worker})")

    def eval_env_params(self) -> EnvParams:
        """``env`` with the ``train.eval_env`` overrides of the periodic evaluation applied."""
        return build(EnvParams, deep_merge(to_dict(self.env), self.train.eval_env or {}), "train.eval_env")


def register() -> None:
    ConfigStore.instance().store(name="train_schema", node=TrainConfig)
